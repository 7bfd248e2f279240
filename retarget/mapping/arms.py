"""Arms and hands: hand targets at the robot's shoulders, reaching as the performer's arms do.

Hands: the robot's shoulder (hip centre + rest offset turned by the torso) plus ``a`` (the arm
scale) times the performer's shoulder -> wrist vector, turned in the torso frame by the arm's
correction (``calibration``: resting arms hang like the robot's, raised arms point like the
performer's). Hands are turned by their arm's correction too, so hand position and orientation
stay consistent; hand orientations are smoothed over ``hand_smoothing_time``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.calibration import SHOULDER_OF, Calibration, arm_correction_weights
from retarget.mapping.rest import rest_pose, rotate
from retarget.mapping.rotations import exp_rotations, log_rotations, smooth_rotations, transposed
from retarget.mapping.settings import MappingSettings
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]


def hand_targets(
    motion: Motion,
    robot: RobotBodyDimensions,
    calibration: Calibration,
    rotations: dict[str, FloatArray],
    centre: FloatArray,
    rest_centre: FloatArray,
    settings: MappingSettings,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Hand targets: the robot's shoulder plus the scaled, corrected performer reach.

    With ``T`` the performer's torso rotation, ``r`` the shoulder -> wrist vector in the torso
    frame and ``K(w) = exp(w log K)`` the arm's correction applied with the weight ``w`` of
    ``calibration.arm_correction_weights``: position ``shoulder + a T K(w) r``, orientation
    ``T K(w) Tᵀ R_hand R_rest`` (the correction turns the hand with the arm).

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        calibration: the calibration (scales, offsets, arm corrections).
        rotations: body -> (N, 3, 3) performer body rotations (``body_rotations``).
        centre: (N, 3) hip centre targets [m].
        rest_centre: (3,) the robot's hip centre in its reference pose [m].
        settings: mapping settings.

    Returns:
        hand -> ((N, 3) positions [m], (N, 3, 3) rotations), for the hands the robot maps.
    """
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    torso = rotations[body.TORSO]
    smoothing = int(round(settings.hand_smoothing_time / motion.frame_period)) | 1
    for hand, shoulder in SHOULDER_OF.items():
        if hand not in robot.rest_transforms:
            continue
        rest_shoulder, _ = rest_pose(robot, shoulder)
        _, rest_rotation = rest_pose(robot, hand)
        robot_shoulder = centre + rotate(torso, rest_shoulder - rest_centre)
        reach = np.einsum("nji,nj->ni", torso, motion.positions(hand) - motion.positions(shoulder))
        weight = arm_correction_weights(reach, calibration.arm_reference_directions[hand])
        correction = exp_rotations(
            weight[:, None] * log_rotations(calibration.arm_corrections[hand])[None, :]
        )
        turn = torso @ correction
        position = robot_shoulder + calibration.arm_scale * np.einsum("nij,nj->ni", turn, reach)
        rotation = turn @ transposed(torso) @ rotations[hand] @ rest_rotation
        out[hand] = (position, smooth_rotations(rotation, smoothing))
    return out
