"""The compiled capsule check (``retarget/ik/native/clearance.cpp``) against the numpy reference
(``check_capsule_contacts(..., compiled=False)``) on real retargeted clip excerpts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from retarget.capsules import checked_pairs
from retarget.ik import _native
from retarget.ik.native_model import native_kinematics
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality.capsule_check import (
    REPORTED_WITHIN,
    CapsuleContacts,
    capsule_axis_distances,
    check_capsule_contacts,
)
from retarget.robot import load_robot
from retarget.trajectory import Trajectory

LAFAN1 = Path(__file__).resolve().parents[2] / "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"
CMU = Path(__file__).resolve().parents[2] / "data/cmu/fairmotion/01_01.bvh"


@pytest.fixture(scope="module", params=[("jvrc1", LAFAN1), ("g1", CMU)], ids=["jvrc1", "g1"])
def excerpt(request: pytest.FixtureRequest) -> tuple[object, Trajectory]:
    """A robot and its retargeted output of the first 40 frames of a shipped clip."""
    name, clip = request.param
    robot = load_robot(name)
    result = retarget_motion(load_motion(clip, end=40), robot, RunOptions(robot=name))
    return robot, result.trajectory


def _assert_same(compiled: CapsuleContacts, reference: CapsuleContacts) -> None:
    assert compiled.pairs_checked == reference.pairs_checked
    np.testing.assert_array_equal(compiled.times, reference.times)
    np.testing.assert_allclose(compiled.min_distance, reference.min_distance, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(compiled.contact_rows, reference.contact_rows)
    np.testing.assert_allclose(compiled.margins, reference.margins, rtol=0, atol=1e-9)
    assert compiled.pairs.keys() == reference.pairs.keys()
    for pair, ours in compiled.pairs.items():
        theirs = reference.pairs[pair]
        assert ours.min_distance == pytest.approx(theirs.min_distance, abs=1e-9), pair
        assert ours.min_time == theirs.min_time, pair
        assert ours.rows_in_contact == theirs.rows_in_contact, pair
        assert ours.margin == pytest.approx(theirs.margin, abs=1e-9), pair
        np.testing.assert_array_equal(ours.intervals, theirs.intervals)


def test_the_compiled_check_is_the_numpy_one(excerpt: tuple[object, Trajectory]) -> None:
    robot, trajectory = excerpt
    compiled = check_capsule_contacts(robot, trajectory)  # type: ignore[arg-type]
    reference = check_capsule_contacts(robot, trajectory, compiled=False)  # type: ignore[arg-type]
    # pairs come within REPORTED_WITHIN on these excerpts: the comparison covers the narrow phase
    assert compiled.pairs and (compiled.min_distance < REPORTED_WITHIN).any()
    _assert_same(compiled, reference)


def test_the_compiled_clearances_of_every_pair_on_every_row(
    excerpt: tuple[object, Trajectory],
) -> None:
    """With no report distance (``within`` = inf) every pair is returned on every row: each is
    the numpy closed form on the numpy placements, to 1e-9 m."""
    robot, trajectory = excerpt
    model = robot.model  # type: ignore[attr-defined]
    checked = checked_pairs(robot)  # type: ignore[arg-type]
    links = sorted({name for pair in checked.pairs for name in pair})
    index = {name: i for i, name in enumerate(links)}
    pairs = np.array([[index[a], index[b]] for a, b in checked.pairs], dtype=np.int64)
    frames = [model.model.getFrameId(name, pin.FrameType.BODY) for name in links]
    q = np.zeros((trajectory.times.size, model.nq))
    q[:, :3], q[:, 3:7] = trajectory.base_positions, trajectory.base_quaternions
    q[:, model.joint_q_index] = trajectory.joint_positions
    ends = np.stack([checked.capsules[n].segment for n in links])
    radii = np.array([checked.capsules[n].radius for n in links])
    offsets, rows, clearances, separations = _native.capsule_clearances(
        native_kinematics(model, frames),
        q,
        np.arange(len(links), dtype=np.int64),
        ends,
        radii,
        pairs,
        np.inf,
    )
    k = q.shape[0]
    assert np.isnan(separations).all()  # no support tables given: no separation evaluated
    np.testing.assert_array_equal(offsets, np.arange(len(pairs) + 1) * k)
    np.testing.assert_array_equal(rows, np.tile(np.arange(k), len(pairs)))
    world = np.empty((len(links), k, 2, 3))  # capsule axis ends placed by pinocchio [m]
    for i in range(k):
        model.update_placements(q[i])
        for c, frame in enumerate(frames):
            pose = model.frame_pose(frame)
            world[c, i] = ends[c] @ pose.rotation.T + pose.translation
    centre, half = world.mean(axis=2), (world[:, :, 1] - world[:, :, 0]) / 2
    expected = [
        capsule_axis_distances(centre[a], half[a], centre[b], half[b]) - (radii[a] + radii[b])
        for a, b in pairs
    ]
    np.testing.assert_allclose(clearances.reshape(len(pairs), k), expected, rtol=0, atol=1e-9)


def test_bad_input_is_refused_in_one_line() -> None:
    robot = load_robot("jvrc1")
    kinematics = native_kinematics(robot.model, [0, 1])
    q = np.tile(robot.reference_configuration, (3, 1))
    ends, radii = np.zeros((2, 2, 3)), np.full(2, 0.05)
    pairs = np.array([[0, 1]], dtype=np.int64)
    frames = np.arange(2, dtype=np.int64)
    with pytest.raises(ValueError, match="q: expected"):
        _native.capsule_clearances(kinematics, q[:, :-1], frames, ends, radii, pairs, 0.01)
    with pytest.raises(ValueError, match="radii"):
        _native.capsule_clearances(kinematics, q, frames, ends, radii[:1], pairs, 0.01)
    with pytest.raises(IndexError, match="capsule index 2"):
        _native.capsule_clearances(kinematics, q, frames, ends, radii, pairs + 1, 0.01)
    with pytest.raises(IndexError, match="frame index 5"):
        _native.capsule_clearances(
            kinematics, q, np.array([0, 5], dtype=np.int64), ends, radii, pairs, 0.01
        )
