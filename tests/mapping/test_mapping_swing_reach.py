"""A swing foot the legs cannot reach with the pelvis near its target gives way, not the pelvis.

The failure class (Booster T1, LAFAN1 frame 1335): while one foot stands, the other's position
is hard (level 1) and the pelvis soft; a swing foot beyond the swing leg's reach pulled the pelvis
0.47 m off its target and made level 1 fall back. Reproduced here on JVRC-1 (shipped) with a swing
foot pushed far sideways across the standing leg, and checked with the legs' own kinematics.
"""

from __future__ import annotations

import numpy as np
import pytest

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.stance import (
    GIVE_WAY_RAMP,
    PELVIS_GIVE_WAY,
    SWING_RAMP_TIME,
    PelvisHold,
    swing_feet_within_reach,
)
from retarget.robot import body_dimensions, load_robot
from retarget.robot.stance import StanceCheck

FRAMES = 40
PERIOD = 1.0 / 30.0


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


def _reference_poses(check: StanceCheck) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4, 4) left foot, right foot and pelvis frame poses in the reference configuration."""
    check.model.update(check.reference)
    left, right = (check.model.frame_pose(f).homogeneous.copy() for f in check.foot_ids)
    assert check.hold_id is not None
    pelvis = check.model.frame_pose(check.hold_id).homogeneous.copy()
    return left, right, pelvis


def _crossing_swing(check: StanceCheck) -> tuple[dict, dict, tuple]:
    """The right foot stands at its reference pose; the left swings (frames 5-34) 10 cm up and,
    in the middle of the swing, 0.8 m across to the right, far past the standing foot: out of the
    left leg's reach with the pelvis at its reference pose (every frame's target)."""
    left, right, pelvis = _reference_poses(check)
    frames = np.arange(FRAMES)
    swing = (frames >= 5) & (frames < 35)
    across = np.clip(1.0 - np.abs(frames - 20) / 8.0, 0.0, 1.0)  # 0 .. 1 .. 0 over frames 12-28
    left_positions = np.repeat(left[None, :3, 3], FRAMES, axis=0)
    left_positions[swing, 2] += 0.10
    left_positions[:, 1] -= 0.8 * across
    feet = {
        body.LEFT_FOOT: (left_positions, np.repeat(left[None, :3, :3], FRAMES, axis=0)),
        body.RIGHT_FOOT: (
            np.repeat(right[None, :3, 3], FRAMES, axis=0),
            np.repeat(right[None, :3, :3], FRAMES, axis=0),
        ),
    }
    contacts = {body.LEFT_FOOT: ~swing, body.RIGHT_FOOT: np.ones(FRAMES, dtype=bool)}
    pelvis_targets = (
        np.repeat(pelvis[None, :3, 3], FRAMES, axis=0),
        np.repeat(pelvis[None, :3, :3], FRAMES, axis=0),
    )
    return feet, contacts, pelvis_targets


def _pelvis_needed(check: StanceCheck, feet: dict, pelvis: tuple) -> np.ndarray:
    """(N,) how far [m] the pelvis must leave its target, frame by frame, for the legs to hold
    both feet where they are (both feet's positions hard, the pelvis pulled with weight 0.01)."""
    count = pelvis[0].shape[0]
    poses = np.repeat(np.eye(4)[None, None], count, axis=0).repeat(2, axis=1)
    for side, name in enumerate(body.FEET):
        poses[:, side, :3, :3] = feet[name][1]
        poses[:, side, :3, 3] = feet[name][0]
    target = np.repeat(np.eye(4)[None], count, axis=0)
    target[:, :3, :3], target[:, :3, 3] = pelvis[1], pelvis[0]
    weights = np.ones((count, 18))
    weights[:, 12:] = 1e-2
    reached, _ = check.hold_pelvis(poses, target, weights)
    return np.asarray(np.linalg.norm(reached[:, :3, 3] - pelvis[0], axis=1))


def test_the_stance_check_holds_the_pelvis(jvrc1: RobotBodyDimensions) -> None:
    check = jvrc1.stance_check
    assert isinstance(check, StanceCheck) and isinstance(check, PelvisHold)
    left, right, pelvis = _reference_poses(check)
    # the pelvis target raised half a metre over 11 frames: beyond straight legs
    targets = np.repeat(pelvis[None], 11, axis=0)
    targets[:, 2, 3] += np.linspace(0.0, 0.5, 11)
    weights = np.ones((11, 18))
    weights[:, 12:] = 0.1
    feet = np.stack([left, right])[None].repeat(11, axis=0)
    reached, reached_feet = check.hold_pelvis(feet, targets, weights)
    # the reference pelvis is held where it is, the raised one only as high as the legs reach,
    # the feet (weight 1 against the pelvis's 0.1) met to a few millimetres
    np.testing.assert_allclose(reached[0], pelvis, atol=1e-6)
    assert 0.0 < reached[-1, 2, 3] - pelvis[2, 3] < 0.2
    np.testing.assert_allclose(reached_feet[:, 0], [left[:3, 3]] * 11, atol=5e-3)
    np.testing.assert_allclose(reached_feet[:, 1], [right[:3, 3]] * 11, atol=5e-3)


def test_a_swing_foot_out_of_reach_gives_way_and_the_pelvis_can_stay(
    jvrc1: RobotBodyDimensions,
) -> None:
    check = jvrc1.stance_check
    assert isinstance(check, StanceCheck)
    feet, contacts, pelvis = _crossing_swing(check)
    before = _pelvis_needed(check, feet, pelvis)[20]
    # the failure class: the pelvis would have to give way by more than the correction's gate
    assert before > PELVIS_GIVE_WAY + GIVE_WAY_RAMP

    moved = swing_feet_within_reach(check, feet, contacts, pelvis, PERIOD)

    left = moved[body.LEFT_FOOT]
    original = feet[body.LEFT_FOOT][0]
    # heights kept (the sole's clearance), standing feet and contacts never moved
    np.testing.assert_array_equal(left[:, 2], original[:, 2])
    np.testing.assert_array_equal(moved[body.RIGHT_FOOT], feet[body.RIGHT_FOOT][0])
    down = contacts[body.LEFT_FOOT]
    np.testing.assert_array_equal(left[down], original[down])
    # next to the contacts the swing is nearly untouched (the pull ramps up to 1 there)
    ramp = int(SWING_RAMP_TIME / PERIOD)
    assert np.linalg.norm(left[5] - original[5]) < 1e-3
    assert np.linalg.norm(left[34] - original[34]) < 1e-3
    assert ramp >= 2
    # mid-swing the foot gave way towards its hip, and the pelvis now stays near its target
    assert left[20, 1] - original[20, 1] > 0.1
    held = {body.LEFT_FOOT: (left, feet[body.LEFT_FOOT][1]), body.RIGHT_FOOT: feet[body.RIGHT_FOOT]}
    after = _pelvis_needed(check, held, pelvis)[20]
    assert after < before - 0.01
    # the correction is smoothed: from frame to frame it changes by less than the swing's own
    # sideways motion (10 cm a frame)
    sideways = np.abs(np.diff(original[:, 1])).max()
    assert np.abs(np.diff(left - original, axis=0)).max() < sideways


def test_reachable_swing_feet_stay_where_they_are(jvrc1: RobotBodyDimensions) -> None:
    check = jvrc1.stance_check
    assert isinstance(check, StanceCheck)
    feet, contacts, pelvis = _crossing_swing(check)
    left, _, _ = _reference_poses(check)
    positions = feet[body.LEFT_FOOT][0].copy()
    positions[:, :2] = left[:2, 3]  # the same swing lifted straight up: within reach
    feet = {**feet, body.LEFT_FOOT: (positions, feet[body.LEFT_FOOT][1])}
    moved = swing_feet_within_reach(check, feet, contacts, pelvis, PERIOD)
    np.testing.assert_allclose(moved[body.LEFT_FOOT], positions, atol=2e-3)
