"""Hand-built robot dimensions for calibration tests (the real URDF loader lives elsewhere)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from retarget import body
from retarget.body import RobotBodyDimensions


def _pose(position: list[float], rotation: np.ndarray | None = None) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, 3] = position
    if rotation is not None:
        transform[:3, :3] = rotation
    return transform


def make_robot(leg_length: float, *, with_head: bool = True) -> RobotBodyDimensions:
    """A humanoid of the given leg length, proportions of an adult, straight legs and arms down.

    Frames carry non-identity rest rotations (as URDF frames often do) so tests see them composed.

    Args:
        leg_length: hip -> ankle distance [m].
        with_head: include torso and head frames.

    Returns:
        The dimensions, in the reference pose (facing +X, pelvis above the origin).
    """
    k = leg_length / 0.8
    ankle = 0.08 * k
    hip_z = ankle + leg_length
    half_hip = 0.09 * k
    arm = 0.55 * k
    shoulder_z = hip_z + 0.45 * k
    half_shoulder = 0.18 * k
    turn_hand = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    turn_foot = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    rest = {
        body.PELVIS: _pose([0.0, 0.0, hip_z + 0.05 * k]),
        body.LEFT_HIP: _pose([0.0, half_hip, hip_z]),
        body.RIGHT_HIP: _pose([0.0, -half_hip, hip_z]),
        body.LEFT_FOOT: _pose([0.0, half_hip, ankle], turn_foot),
        body.RIGHT_FOOT: _pose([0.0, -half_hip, ankle], turn_foot),
        body.LEFT_SHOULDER: _pose([0.0, half_shoulder, shoulder_z]),
        body.RIGHT_SHOULDER: _pose([0.0, -half_shoulder, shoulder_z]),
        body.LEFT_HAND: _pose([0.0, half_shoulder, shoulder_z - arm], turn_hand),
        body.RIGHT_HAND: _pose([0.0, -half_shoulder, shoulder_z - arm], turn_hand.T),
    }
    if with_head:
        rest[body.TORSO] = _pose([0.0, 0.0, hip_z + 0.3 * k])
        rest[body.HEAD] = _pose([0.0, 0.0, shoulder_z + 0.2 * k])
    return RobotBodyDimensions(
        rest_transforms=rest,
        leg_length=leg_length,
        arm_length=arm,
        pelvis_height=hip_z + 0.05 * k,
        ankle_height={body.LEFT_FOOT: ankle, body.RIGHT_FOOT: ankle},
        foot_length=0.22 * k,
    )
