"""Hands on a real robot (JVRC-1) with the arm correction on (``max_arm_correction`` 30 deg; off by
default since the segment-direction tasks make the arms hang like the performer's): resting arms
hang like the robot's, raised arms as given."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.mapping.calibration import (
    arm_correction,
    arm_correction_weights,
    calibrate,
    heading_rotations,
)
from retarget.mapping.rotations import rotation_angles
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import Motion, load_motion
from retarget.robot import body_dimensions, load_robot

DATA = Path(__file__).resolve().parents[2] / "data"
WALK = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
SIDE = {body.LEFT_HAND: 1.0, body.RIGHT_HAND: -1.0}


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


@pytest.fixture(scope="module")
def walk() -> Motion:
    return load_motion(WALK)


@pytest.fixture(scope="module")
def corrected(walk: Motion, jvrc1: RobotBodyDimensions) -> BodyTargets:
    return compute_targets(
        walk, jvrc1, settings=MappingSettings(max_arm_correction=float(np.radians(30.0)))
    )


def _lateral(targets: BodyTargets, robot: RobotBodyDimensions, hand: str) -> np.ndarray:
    """Hand position relative to the pelvis target, left axis of the torso heading [m]."""
    torso = targets.rotations[body.TORSO] @ robot.rest_transforms[body.TORSO][:3, :3].T
    heading = heading_rotations(torso)
    offset = targets.positions[hand] - targets.positions[body.PELVIS]
    return np.einsum("nji,nj->ni", heading, offset)[:, 1]


def test_walking_hands_hang_under_the_robot_shoulders(
    walk: Motion, jvrc1: RobotBodyDimensions, corrected: BodyTargets
) -> None:
    """Bandai walk: without the correction the hands swing 0.34 m out (shoulder 0.24 m + 1.16 x
    the performer's 0.1 m); with it they stay within a few cm of the shoulders' line."""
    plain = compute_targets(walk, jvrc1, settings=MappingSettings(max_arm_correction=0.0))
    for hand, sign in SIDE.items():
        shoulder = sign * jvrc1.rest_transforms[hand.replace("hand", "shoulder")][1, 3]
        assert sign * np.mean(_lateral(plain, jvrc1, hand)) > shoulder + 0.08
        lateral = sign * _lateral(corrected, jvrc1, hand)
        assert abs(np.mean(lateral) - shoulder) < 0.03
        assert lateral.max() < shoulder + 0.06


def test_reference_frame_gives_the_robot_rest_arm(
    walk: Motion, jvrc1: RobotBodyDimensions, corrected: BodyTargets
) -> None:
    calibration = calibrate(walk, jvrc1, max_arm_correction=float(np.radians(30.0)))
    frame = calibration.reference_frame
    torso = corrected.rotations[body.TORSO][frame] @ jvrc1.rest_transforms[body.TORSO][:3, :3].T
    for hand in SIDE:
        shoulder = hand.replace("hand", "shoulder")
        rest_reach = jvrc1.rest_transforms[hand][:3, 3] - jvrc1.rest_transforms[shoulder][:3, 3]
        robot_shoulder = corrected.positions[body.PELVIS][frame] + torso @ (
            jvrc1.rest_transforms[shoulder][:3, 3] - jvrc1.rest_transforms[body.PELVIS][:3, 3]
        )
        reach = torso.T @ (corrected.positions[hand][frame] - robot_shoulder)
        # same direction as the robot's rest arm (the correction is not capped on this clip)
        cosine = reach @ rest_reach / np.linalg.norm(reach) / np.linalg.norm(rest_reach)
        assert cosine > np.cos(np.radians(1.0))
        rest = jvrc1.rest_transforms[hand][:3, :3]
        assert rotation_angles(torso.T @ corrected.rotations[hand][frame] @ rest.T) < 1e-6


def test_correction_is_capped_and_fades_away_from_rest() -> None:
    down = np.array([0.0, 0.0, -1.0])
    out = np.array([0.0, np.sin(np.radians(50.0)), -np.cos(np.radians(50.0))])
    assert rotation_angles(arm_correction(out, down, np.radians(30.0))) == pytest.approx(
        np.radians(30.0)
    )
    assert rotation_angles(arm_correction(out, down, np.radians(60.0))) == pytest.approx(
        np.radians(50.0)
    )
    directions = np.array([down, [0.0, 1.0, 0.0], [1.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(
        arm_correction_weights(directions, down), [1.0, 0.0, np.sqrt(0.5), 0.0], atol=1e-12
    )


def test_hand_positions_keep_the_scaled_reach(
    walk: Motion, jvrc1: RobotBodyDimensions, corrected: BodyTargets
) -> None:
    """The correction turns the arm, it does not stretch it: reach = arm scale x performer's."""
    torso = corrected.rotations[body.TORSO] @ jvrc1.rest_transforms[body.TORSO][:3, :3].T
    for hand in SIDE:
        shoulder = hand.replace("hand", "shoulder")
        offset = jvrc1.rest_transforms[shoulder][:3, 3] - jvrc1.rest_transforms[body.PELVIS][:3, 3]
        robot_shoulder = corrected.positions[body.PELVIS] + np.einsum("nij,j->ni", torso, offset)
        reach = np.linalg.norm(corrected.positions[hand] - robot_shoulder, axis=1)
        performer = np.linalg.norm(walk.positions(hand) - walk.positions(shoulder), axis=1)
        np.testing.assert_allclose(reach, corrected.arm_scale * performer, rtol=1e-9)
