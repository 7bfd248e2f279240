"""The self-collision check of every run (``retarget.quality.capsule_check``): its distances are
the dampers' own, on every output row, and it reaches the report, the summary and the recording."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from retarget.capsules import REFERENCE_MARGIN, capsule_dampers, checked_pairs, segment_distances
from retarget.ik.constraints import segment_distance
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.pipeline.report import format_summary
from retarget.quality.capsule_check import (
    CONTACT_TOLERANCE,
    REPORTED_WITHIN,
    capsule_axis_distances,
    check_capsule_contacts,
)
from retarget.robot import load_robot

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "quality"))
from quality_cases import WALK, trajectory_of  # noqa: E402


def test_segment_distances_match_the_dampers_closed_form() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(400, 2, 3)), rng.normal(size=(400, 2, 3))
    a[:20, 1] = a[:20, 0]  # points
    b[10:30, 1] = b[10:30, 0]
    b[40:60] = a[40:60] + rng.normal(size=(20, 1, 3))  # parallel
    expected = np.array([segment_distance(x, y) for x, y in zip(a, b, strict=True)])
    np.testing.assert_allclose(segment_distances(a, b), expected, atol=1e-12)
    centre_a, half_a = a.mean(axis=1), (a[:, 1] - a[:, 0]) / 2
    centre_b, half_b = b.mean(axis=1), (b[:, 1] - b[:, 0]) / 2
    np.testing.assert_allclose(
        capsule_axis_distances(centre_a, half_a, centre_b, half_b), expected, atol=1e-12
    )


@pytest.fixture(scope="module")
def crossing() -> tuple[object, np.ndarray]:
    """JVRC-1 from its reference pose swinging its left leg inwards past the right one."""
    robot = load_robot("jvrc1")
    q0 = robot.reference_configuration
    names = robot.model.joint_names
    hip_roll = robot.model.joint_q_index[names.index("L_HIP_R")]
    rows = np.tile(q0, (120, 1))
    lower = robot.model.limits.lower[names.index("L_HIP_R")]
    rows[:, hip_roll] = np.linspace(q0[hip_roll], lower, rows.shape[0])
    return robot, rows


def test_every_row_equals_the_dampers_distance(crossing: tuple[object, np.ndarray]) -> None:
    robot, rows = crossing
    check = check_capsule_contacts(robot, trajectory_of(robot, rows))  # type: ignore[arg-type]
    dampers = {d.name.split(":", 1)[1]: d for d in capsule_dampers(robot)}  # type: ignore[arg-type]
    model = robot.model  # type: ignore[attr-defined]
    reference = dict(
        zip(
            checked_pairs(robot).pairs,  # type: ignore[arg-type]
            checked_pairs(robot).reference_distance,  # type: ignore[arg-type]
            strict=True,
        )
    )
    least = np.full(rows.shape[0], np.inf)
    in_contact = np.zeros(rows.shape[0], dtype=bool)
    for i, q in enumerate(rows):
        model.update(q)
        for pair, damper in dampers.items():
            a, b = pair.split(":")
            d = damper.distance(model)
            least[i] = min(least[i], d)
            in_contact[i] |= d < min(0.0, reference[(a, b)] - REFERENCE_MARGIN) - CONTACT_TOLERANCE
            if (a, b) in check.pairs and d < REPORTED_WITHIN:
                assert check.pairs[(a, b)].min_distance <= d + 1e-9
    np.testing.assert_allclose(check.min_distance, np.minimum(least, REPORTED_WITHIN), atol=1e-9)
    # in contact: the capsules past the threshold, less the rows where the links' support
    # tables prove them apart (tests/self_collision/test_support_bounds.py)
    assert (in_contact | ~check.contact_rows).all()
    # the leg swung through the other: the check sees the legs' capsules meet, not the first row
    assert in_contact.any() and not check.first_row_in_contact
    legs = [p.links for p in check.in_contact]
    assert any(a.startswith("L_") and b.startswith("R_") for a, b in legs), legs
    first = check.in_contact[0]
    assert first.intervals.shape[1] == 2 and first.intervals[0, 0] == pytest.approx(
        first.first_time
    )


def test_a_run_reports_and_summarises_the_check() -> None:
    robot = load_robot("jvrc1")
    motion = load_motion(WALK, end=40)
    result = retarget_motion(motion, robot, RunOptions(robot="jvrc1"))
    section = result.report["self_collision"]
    assert section["samples"] == result.trajectory.sample_count
    assert section["pairs_checked"] == len(checked_pairs(robot).pairs)
    assert result.self_collision is not None
    assert section["samples_in_contact"] == int(result.self_collision.contact_rows.sum())
    assert "Self-collision:" in format_summary(result.report)
    assert "self_collision" in result.timings


def test_the_first_row_is_free_of_contact_where_frame_0_puts_a_hand_in_a_hip() -> None:
    """CMU 01_01 -> G1: frame 0's right hand target is at the hip; the settle's Newton iterations
    onto the soft targets put the hand 95 mm (capsules) into it before they kept the dampers."""
    robot = load_robot("g1")
    motion = load_motion(
        Path(__file__).resolve().parents[2] / "data/cmu/fairmotion/01_01.bvh", end=15
    )
    result = retarget_motion(motion, robot, RunOptions(robot="g1"))
    check = result.self_collision
    assert check is not None and not check.first_row_in_contact
    dampers = capsule_dampers(robot)
    model = robot.model
    row = np.concatenate(
        [
            result.trajectory.base_positions[0],
            result.trajectory.base_quaternions[0],
            result.trajectory.joint_positions[0],
        ]
    )
    q = np.zeros(model.nq)
    q[:7], q[model.joint_q_index] = row[:7], row[7:]
    model.update(q)
    hand_hip = [d for d in dampers if "hand" in d.name and "hip" in d.name]
    assert hand_hip and min(d.distance(model) - d.security_distance for d in hand_hip) > -1e-3
    assert result.report["hard_tasks"]["met"]


def test_capsules_cover_the_measures_geometry() -> None:
    """Every vertex of every link's geometry (the exact check's shapes) is inside its capsule."""
    from retarget.capsules import robot_capsules
    from retarget.quality.collision_model import collision_model

    robot = load_robot("jvrc1")
    capsules = robot_capsules(robot).capsules
    for name, geometry in collision_model(robot).links.items():
        capsule = capsules[name]
        points = np.vstack([s.points() for s in geometry.shapes])
        ends = np.broadcast_to(capsule.segment, (points.shape[0], 2, 3))
        inside = segment_distances(np.repeat(points[:, None], 2, axis=1), ends)
        assert inside.max() <= capsule.radius + 1e-5, name
