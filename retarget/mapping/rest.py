"""The robot's rest frames and the legs' sides, as every body part's targets read them."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.errors import ConfigurationError
from retarget.mocap.conventions import LEFT_TOE, RIGHT_TOE

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Foot body -> (its hip body, its toe joint, +1 on the left, -1 on the right).
LEG_SIDES: dict[str, tuple[str, str, float]] = {
    body.LEFT_FOOT: (body.LEFT_HIP, LEFT_TOE, 1.0),
    body.RIGHT_FOOT: (body.RIGHT_HIP, RIGHT_TOE, -1.0),
}


def rest_pose(robot: RobotBodyDimensions, name: str) -> tuple[FloatArray, FloatArray]:
    """``name``'s (3,) position [m] and (3, 3) rotation in the robot's reference pose.

    Raises:
        ConfigurationError: the robot's dimensions have no rest pose for ``name``.
    """
    if name not in robot.rest_transforms:
        raise ConfigurationError(
            f"the robot's dimensions have no rest pose for '{name}'; "
            f"they have: {', '.join(sorted(robot.rest_transforms))}"
        )
    transform = np.asarray(robot.rest_transforms[name], dtype=float)
    return transform[:3, 3], transform[:3, :3]


def rotate(rotations: FloatArray, vector: FloatArray) -> FloatArray:
    """(N, 3) ``vector`` turned by each of the (N, 3, 3) ``rotations``."""
    return np.asarray(np.einsum("nij,j->ni", rotations, vector))


def hip_rest(robot: RobotBodyDimensions) -> tuple[dict[str, FloatArray], FloatArray]:
    """The hips' rest positions (hip body -> (3,) [m]) and their mid-point, the rest hip centre."""
    rest_hip = {side: rest_pose(robot, side)[0] for side in (body.LEFT_HIP, body.RIGHT_HIP)}
    rest_centre = 0.5 * (rest_hip[body.LEFT_HIP] + rest_hip[body.RIGHT_HIP])
    return rest_hip, rest_centre
