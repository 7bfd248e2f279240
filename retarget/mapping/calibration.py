"""Automatic calibration of a performer to a robot: scales and orientation offsets.

Scale: ``leg_scale = robot leg / performer leg`` (hip -> ankle) for the pelvis and the feet,
``arm_scale = robot arm / performer arm`` (shoulder -> wrist) for the hands.

Orientation: each semantic body's frame is the mapped joint's world rotation composed with a
constant offset, ``R_body(t) = R_joint(t) @ C``. ``C`` is measured on a *standing reference frame*
chosen automatically in the clip (legs extended, torso upright, arms down, feet level, little
motion), where the body frame is defined geometrically from joint positions:

- pelvis: level, its left axis along the horizontal hip line (right hip -> left hip);
- torso and head: level, left axis along the horizontal shoulder line;
- feet: level, forward axis along the horizontal ankle -> toe direction;
- hands: up axis along the forearm (wrist -> elbow), forward axis the torso's forward.

So at the reference frame every body frame is the performer's heading (a yaw) and hands follow
the forearm, which is the robot's reference pose. Zero joint rotations are never assumed to be a
T-pose (LAFAN1's are not).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mocap.conventions import LEFT_ELBOW, LEFT_TOE, RIGHT_ELBOW, RIGHT_TOE
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]

#: Bodies whose orientation is calibrated, with the joint (semantic name) that carries each.
ORIENTED_BODIES: Final = (
    body.PELVIS,
    body.TORSO,
    body.HEAD,
    body.LEFT_FOOT,
    body.RIGHT_FOOT,
    body.LEFT_HAND,
    body.RIGHT_HAND,
)
_TOE_OF = {body.LEFT_FOOT: LEFT_TOE, body.RIGHT_FOOT: RIGHT_TOE}
_ELBOW_OF = {body.LEFT_HAND: LEFT_ELBOW, body.RIGHT_HAND: RIGHT_ELBOW}
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Calibration:
    """Performer-to-robot calibration of one clip.

    Attributes:
        reference_frame: index of the standing reference frame in the motion.
        leg_scale: robot leg length / performer leg length [-].
        arm_scale: robot arm length / performer arm length [-].
        performer_leg_length: performer hip -> ankle bone chain [m].
        performer_arm_length: performer shoulder -> wrist bone chain [m].
        orientation_offsets: body -> (3, 3) constant ``C`` with ``R_body = R_joint @ C``.
    """

    reference_frame: int
    leg_scale: float
    arm_scale: float
    performer_leg_length: float
    performer_arm_length: float
    orientation_offsets: dict[str, FloatArray]


def _normalised(vectors: FloatArray) -> FloatArray:
    norms = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(norms, 1e-12)


def level_frame_from_left(left: FloatArray) -> FloatArray:
    """Level frames (z up) whose left axis (y) is the horizontal part of ``left``.

    Args:
        left: (..., 3) a direction pointing to the body's left.

    Returns:
        (..., 3, 3) rotations with columns x (forward), y (left), z (up).
    """
    y = left.copy()
    y[..., 2] = 0.0
    y = _normalised(y)
    z = np.broadcast_to(_UP, y.shape)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def level_frame_from_forward(forward: FloatArray) -> FloatArray:
    """Level frames (z up) whose forward axis (x) is the horizontal part of ``forward``.

    Args:
        forward: (..., 3) a direction pointing forward.

    Returns:
        (..., 3, 3) rotations with columns x (forward), y (left), z (up).
    """
    x = forward.copy()
    x[..., 2] = 0.0
    x = _normalised(x)
    z = np.broadcast_to(_UP, x.shape)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def frame_from_up_and_forward(up: FloatArray, forward: FloatArray) -> FloatArray:
    """Frames whose z axis is ``up`` and whose x axis is ``forward`` made orthogonal to it.

    Args:
        up: (..., 3) the frame's z direction.
        forward: (..., 3) a direction close to the frame's x axis (not parallel to ``up``).

    Returns:
        (..., 3, 3) rotations with columns x, y, z.
    """
    z = _normalised(up)
    x = _normalised(forward - np.sum(forward * z, axis=-1, keepdims=True) * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def standing_scores(motion: Motion) -> FloatArray:
    """How much each frame looks like standing upright, arms down, feet level and still.

    Args:
        motion: the performer's motion.

    Returns:
        (N,) scores, higher is more standing (about 5 for a perfect stance).
    """
    leg = motion.leg_length()
    arm = motion.arm_length()
    score = np.zeros(motion.frame_count)
    for side in ("left", "right"):
        hip = motion.positions(f"{side}_hip")
        foot = motion.positions(f"{side}_foot")
        score += np.linalg.norm(hip - foot, axis=1) / leg
        shoulder = motion.positions(f"{side}_shoulder")
        hand = motion.positions(f"{side}_hand")
        score += 0.5 * (shoulder[:, 2] - hand[:, 2]) / arm
    hips = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    spine = _normalised(motion.positions(body.HEAD) - hips)
    score += spine[:, 2]
    feet_gap = np.abs(
        motion.positions(body.LEFT_FOOT)[:, 2] - motion.positions(body.RIGHT_FOOT)[:, 2]
    )
    score -= 5.0 * feet_gap / leg
    speed = np.linalg.norm(np.gradient(hips, motion.frame_period, axis=0), axis=1)
    score -= 0.5 * speed
    return score


def choose_reference_frame(motion: Motion) -> int:
    """The frame of the clip that is closest to a still, upright, arms-down stance.

    Args:
        motion: the performer's motion.

    Returns:
        Its index.
    """
    return int(np.argmax(standing_scores(motion)))


def reference_body_frames(motion: Motion, frame: int) -> dict[str, FloatArray]:
    """Geometric body frames (see the module docstring) at one frame.

    Args:
        motion: the performer's motion.
        frame: frame index.

    Returns:
        body -> (3, 3) world rotation of the body frame.
    """

    def at(semantic: str) -> FloatArray:
        return np.asarray(motion.positions(semantic)[frame])

    pelvis = level_frame_from_left(at(body.LEFT_HIP) - at(body.RIGHT_HIP))
    torso = level_frame_from_left(at(body.LEFT_SHOULDER) - at(body.RIGHT_SHOULDER))
    frames = {body.PELVIS: pelvis, body.TORSO: torso, body.HEAD: torso}
    for foot, toe in _TOE_OF.items():
        frames[foot] = level_frame_from_forward(at(toe) - at(foot))
    for hand, elbow in _ELBOW_OF.items():
        forearm_up = at(elbow) - at(hand)
        forward = torso[:, 0]
        if abs(float(np.dot(_normalised(forearm_up), forward))) > 0.95:
            forward = -torso[:, 2]
        frames[hand] = frame_from_up_and_forward(forearm_up, forward)
    return frames


def calibrate(
    motion: Motion, robot: RobotBodyDimensions, *, reference_frame: int | None = None
) -> Calibration:
    """Scales and orientation offsets of a performer for a robot.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        reference_frame: standing frame to calibrate on; chosen automatically when None.

    Returns:
        The calibration.
    """
    frame = choose_reference_frame(motion) if reference_frame is None else reference_frame
    ideal = reference_body_frames(motion, frame)
    offsets = {name: motion.rotations(name)[frame].T @ ideal[name] for name in ORIENTED_BODIES}
    leg = motion.leg_length()
    arm = motion.arm_length()
    return Calibration(
        reference_frame=frame,
        leg_scale=robot.leg_length / leg,
        arm_scale=robot.arm_length / arm,
        performer_leg_length=leg,
        performer_arm_length=arm,
        orientation_offsets=offsets,
    )


def body_rotations(motion: Motion, calibration: Calibration) -> dict[str, FloatArray]:
    """World orientation of every calibrated body frame of the performer, every frame.

    Args:
        motion: the performer's motion.
        calibration: its calibration.

    Returns:
        body -> (N, 3, 3) rotations, equal to a pure yaw (hands: forearm-aligned) at the reference.
    """
    return {
        name: motion.rotations(name) @ offset
        for name, offset in calibration.orientation_offsets.items()
    }


def heading_rotations(rotations: FloatArray) -> FloatArray:
    """The yaw part of body rotations (the horizontal heading of their x axis).

    Args:
        rotations: (N, 3, 3) body rotations.

    Returns:
        (N, 3, 3) level rotations about z.
    """
    return level_frame_from_forward(rotations[:, :, 0].copy())
