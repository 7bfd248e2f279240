"""Calibrated targets on the real clips: reference pose, locked feet, scaling with robot size."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from mapping_robot_dimensions import make_robot

from retarget import body
from retarget.body import BodyTargets
from retarget.mapping.calibration import calibrate, choose_reference_frame
from retarget.mapping.contacts import intervals
from retarget.mapping.feet import lowest_corner_heights, sole_corners_of
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import Motion, load_motion

DATA = Path(__file__).resolve().parents[2] / "data"
LAFAN1 = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
WALK = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
CMU = DATA / "cmu" / "fairmotion" / "01_01.bvh"
TALL, SMALL = make_robot(0.7), make_robot(0.45)


@cache
def motion_of(path: Path) -> Motion:
    return load_motion(path)


@cache
def targets_of(path: Path, leg: float, clearance: float | None = None) -> BodyTargets:
    settings = (
        MappingSettings()
        if clearance is None
        else MappingSettings(
            swing_clearance=clearance, swing_lift_clearance=clearance, swing_foot_gap=None
        )
    )
    return compute_targets(motion_of(path), TALL if leg == 0.7 else SMALL, settings=settings)


def _yaw_of(rotation: np.ndarray) -> float:
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def _yaw(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("path", [LAFAN1, WALK, CMU], ids=lambda p: p.name)
def test_all_bodies_and_shapes(path: Path) -> None:
    targets = targets_of(path, 0.7)
    motion = motion_of(path)
    assert targets.bodies == body.TASK_BODIES
    for name in targets.bodies:
        assert targets.positions[name].shape == (motion.frame_count, 3)
        rotations = targets.rotations[name]
        assert rotations.shape == (motion.frame_count, 3, 3)
        np.testing.assert_allclose(
            rotations @ np.transpose(rotations, (0, 2, 1)),
            np.broadcast_to(np.eye(3), rotations.shape),
            atol=1e-9,
        )
        np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-9)
    # every joint that moves is drawn (a container root that stays at the origin is not)
    moving = {
        n for i, n in enumerate(motion.joint_names) if motion.world_positions[:, i].std(0).max() > 0
    }
    assert moving <= set(targets.source_positions) <= set(motion.joint_names)
    assert targets.frame_period == motion.frame_period


@pytest.mark.parametrize("path", [LAFAN1, WALK, CMU], ids=lambda p: p.name)
def test_reference_frame_gives_the_robot_reference_pose(path: Path) -> None:
    """At the standing reference, pelvis, torso, head, feet targets are rest rotations yawed."""
    motion = motion_of(path)
    frame = choose_reference_frame(motion)
    targets = targets_of(path, 0.7)
    for name in (body.PELVIS, body.TORSO, body.HEAD, body.LEFT_FOOT, body.RIGHT_FOOT):
        rest = TALL.rest_transforms[name][:3, :3]
        body_rotation = targets.rotations[name][frame] @ rest.T
        np.testing.assert_allclose(body_rotation, _yaw(_yaw_of(body_rotation)), atol=1e-9)
    # pelvis height at the reference: the robot's, within the performer's stance (knees, width)
    pelvis_z = targets.positions[body.PELVIS][frame, 2]
    assert pelvis_z == pytest.approx(TALL.pelvis_height, abs=0.05)


def test_zero_rotations_are_not_assumed_a_t_pose() -> None:
    """LAFAN1: the orientation offsets are far from identity (its zero pose is not a T-pose)."""
    calibration = calibrate(motion_of(LAFAN1), TALL)
    angles = {
        name: np.degrees(np.arccos(np.clip((np.trace(c) - 1.0) / 2.0, -1.0, 1.0)))
        for name, c in calibration.orientation_offsets.items()
    }
    assert min(angles.values()) > 30.0, angles


@pytest.mark.parametrize("path", [LAFAN1, WALK], ids=lambda p: p.name)
def test_locked_feet_do_not_move_and_stay_on_the_ground(path: Path) -> None:
    targets = targets_of(path, 0.7)
    for foot in body.FEET:
        positions, rotations = targets.positions[foot], targets.rotations[foot]
        ankle = TALL.ankle_height[foot]
        rest = TALL.rest_transforms[foot][:3, :3]
        runs = intervals(targets.contacts[foot])
        assert len(runs) >= 3
        for start, stop in runs:
            np.testing.assert_array_equal(
                positions[start:stop], np.broadcast_to(positions[start], (stop - start, 3))
            )
            np.testing.assert_array_equal(
                rotations[start:stop], np.broadcast_to(rotations[start], (stop - start, 3, 3))
            )
            assert positions[start, 2] == pytest.approx(ankle)
            flat = rotations[start] @ rest.T
            np.testing.assert_allclose(flat[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
        corners = sole_corners_of(None, rest, ankle, TALL.foot_length)
        lowest = lowest_corner_heights(positions, rotations, corners)
        swing = ~targets.contacts[foot]
        np.testing.assert_allclose(lowest[~swing], 0.0, atol=1e-12)
        assert lowest[swing].min() >= MappingSettings().swing_clearance - 1e-12


def test_no_jumps_at_contact_transitions() -> None:
    """Per-frame steps of a foot target at contact boundaries are no larger than in swing."""
    targets = targets_of(WALK, 0.7)
    period = targets.frame_period
    for foot in body.FEET:
        step = np.linalg.norm(np.diff(targets.positions[foot], axis=0), axis=1) / period
        boundaries = [
            i
            for a, b in intervals(targets.contacts[foot])
            for i in (a - 1, b - 1)
            if 0 < i < len(step)
        ]
        swing = ~targets.contacts[foot][:-1]
        assert np.max(step[boundaries]) <= np.percentile(step[swing], 95)
        performer = (
            np.linalg.norm(np.diff(motion_of(WALK).positions(foot), axis=0), axis=1) / period
        )
        # lift-off and landing are vertical (the foot is pinned above its lock for ``lift_time``),
        # so the swing covers its distance in less time: up to 35 % faster than the performer
        assert np.max(step) <= 1.35 * targets.leg_scale * np.max(performer)


@pytest.mark.parametrize("path", [LAFAN1, WALK, CMU], ids=lambda p: p.name)
def test_targets_scale_with_the_legs(path: Path) -> None:
    """Everything scales with the legs, but for the swing clearances (absolute: 0 here) and the
    feet's sideways gap (absolute: not kept here)."""
    tall, small = targets_of(path, 0.7, 0.0), targets_of(path, 0.45, 0.0)
    ratio = 0.45 / 0.7
    assert small.leg_scale / tall.leg_scale == pytest.approx(ratio)
    assert small.arm_scale / tall.arm_scale == pytest.approx(ratio)
    for name in (body.PELVIS, body.LEFT_FOOT, body.RIGHT_FOOT):
        # horizontal: the whole trajectory scales with the legs
        np.testing.assert_allclose(
            small.positions[name][:, :2], ratio * tall.positions[name][:, :2], atol=1e-9
        )
        # vertical: heights scale too (robots built with proportional ankle heights)
        np.testing.assert_allclose(
            small.positions[name][:, 2], ratio * tall.positions[name][:, 2], atol=1e-9
        )
    for hand in body.HANDS:
        np.testing.assert_allclose(small.positions[hand], ratio * tall.positions[hand], atol=1e-9)
    for name in body.TASK_BODIES:
        np.testing.assert_allclose(small.rotations[name], tall.rotations[name], atol=1e-12)
    for foot in body.FEET:
        np.testing.assert_array_equal(small.contacts[foot], tall.contacts[foot])


def test_trajectory_starts_where_the_performer_starts() -> None:
    motion, targets = motion_of(LAFAN1), targets_of(LAFAN1, 0.7)
    hips = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    np.testing.assert_allclose(
        targets.positions[body.PELVIS][:, :2], targets.leg_scale * hips[:, :2], atol=0.03
    )
    heading = targets.rotations[body.PELVIS][0] @ TALL.rest_transforms[body.PELVIS][:3, :3].T
    left = motion.positions(body.LEFT_HIP)[0] - motion.positions(body.RIGHT_HIP)[0]
    assert float(np.dot(heading[:2, 1], left[:2] / np.linalg.norm(left[:2]))) > 0.9


def test_hands_follow_the_performer_relative_to_the_shoulders() -> None:
    motion, targets = motion_of(WALK), targets_of(WALK, 0.7)
    for hand, shoulder in (
        (body.LEFT_HAND, body.LEFT_SHOULDER),
        (body.RIGHT_HAND, body.RIGHT_SHOULDER),
    ):
        reach = np.linalg.norm(motion.positions(hand) - motion.positions(shoulder), axis=1)
        target_reach_ratio = targets.arm_scale * reach / TALL.arm_length
        assert np.all(target_reach_ratio <= 1.0 + 1e-9)


def test_robot_without_torso_and_head() -> None:
    targets = compute_targets(motion_of(WALK), make_robot(0.7, with_head=False))
    assert targets.bodies == (
        body.PELVIS,
        body.LEFT_FOOT,
        body.RIGHT_FOOT,
        body.LEFT_HAND,
        body.RIGHT_HAND,
    )


def test_leg_never_overstretched() -> None:
    targets = targets_of(LAFAN1, 0.7)
    for foot, hip in ((body.LEFT_FOOT, body.LEFT_HIP), (body.RIGHT_FOOT, body.RIGHT_HIP)):
        offset = TALL.rest_transforms[hip][:3, 3] - TALL.rest_transforms[body.PELVIS][:3, 3]
        rest_pelvis = TALL.rest_transforms[body.PELVIS][:3, :3]
        pelvis_body = targets.rotations[body.PELVIS] @ rest_pelvis.T
        hip_position = targets.positions[body.PELVIS] + np.einsum("nij,j->ni", pelvis_body, offset)
        leg = hip_position - targets.positions[foot]
        reach = 0.98 * TALL.leg_length
        fixable = np.linalg.norm(leg[:, :2], axis=1) <= 0.9 * reach
        assert fixable.mean() > 0.99
        assert np.linalg.norm(leg[fixable], axis=1).max() <= reach + 1e-9
        assert np.all(leg[:, 2] > 0.0)  # hips stay above the feet
