"""Automatic calibration of a performer to a robot: scales and orientation offsets.

Scale: ``leg_scale = robot leg / performer leg`` (hip -> ankle) for the pelvis and the feet,
``arm_scale = robot arm / performer arm`` (shoulder -> wrist) for the hands.

Orientation: each semantic body's frame is the mapped joint's world rotation composed with a
constant offset, ``R_body(t) = R_joint(t) @ C``. ``C`` is measured on a *standing reference frame*
chosen automatically in the clip (legs extended, torso upright, arms down, feet level, little
motion), where the body frame is defined geometrically from joint positions:

- pelvis: level, its left axis along the horizontal hip line (right hip -> left hip);
- torso and head: level, left axis along the horizontal shoulder line;
- feet: level, forward axis along the horizontal ankle -> toe direction. A foot's frame is only
  defined this way while the foot is on the ground (a lifted, pointed foot's ankle -> toe line can
  be near vertical, its horizontal part pointing anywhere), so a foot that is not in contact at the
  reference frame is calibrated at the most standing-like frame where it is (``foot_contacts``):
  a run has no standing frame, and its best one has a foot in the air;
- hands: the torso frame turned by the inverse of the arm's correction (below), so that at the
  reference the corrected hand frame is the performer's heading, like every other body.

So at the reference frame every body frame is the performer's heading (a yaw), which is the
robot's reference pose. Zero joint rotations are never assumed to be a T-pose (LAFAN1's are not).

Arms: a performer standing at rest holds the arms in their own way (hands near the thighs, a little
forward and out), a robot in its reference pose in its own (JVRC-1: straight under wide shoulders).
Each arm gets a *correction* ``K``, the smallest rotation (in the torso frame, at most
``max_arm_correction``) that turns the performer's shoulder -> wrist direction at the reference into
the robot's shoulder -> hand direction in its reference pose; the mapping applies it to the arm
while it is near that rest direction and fades it out as the arm moves away (see
``arm_correction_weights``), so resting arms hang like the robot's and raised arms point where the
performer's do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.rotations import exp_rotations, log_rotations, rotation_between
from retarget.mocap.conventions import LEFT_TOE, RIGHT_TOE
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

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
SHOULDER_OF: Final = {body.LEFT_HAND: body.LEFT_SHOULDER, body.RIGHT_HAND: body.RIGHT_SHOULDER}
#: Largest arm correction [rad]: beyond it the reference stance is not an arms-down one.
MAX_ARM_CORRECTION: Final = float(np.radians(30.0))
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
        arm_corrections: hand -> (3, 3) correction ``K`` of that arm, in the torso frame.
        arm_reference_directions: hand -> (3,) unit shoulder -> wrist direction of the performer
            at the reference frame, in the torso frame.
        foot_reference_frames: foot -> frame its orientation offset was measured at (the
            reference frame unless that foot was off the ground there).
        performer_half_width: half the horizontal hip-to-hip distance at the reference frame [m].
    """

    reference_frame: int
    leg_scale: float
    arm_scale: float
    performer_leg_length: float
    performer_arm_length: float
    orientation_offsets: dict[str, FloatArray]
    arm_corrections: dict[str, FloatArray]
    arm_reference_directions: dict[str, FloatArray]
    foot_reference_frames: dict[str, int] = field(default_factory=dict)
    performer_half_width: float = 0.0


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
    """Geometric body frames (see the module docstring) at one frame, hands excepted.

    Args:
        motion: the performer's motion.
        frame: frame index.

    Returns:
        body -> (3, 3) world rotation of the pelvis, torso, head and feet frames.
    """

    def at(semantic: str) -> FloatArray:
        return np.asarray(motion.positions(semantic)[frame])

    pelvis = level_frame_from_left(at(body.LEFT_HIP) - at(body.RIGHT_HIP))
    torso = level_frame_from_left(at(body.LEFT_SHOULDER) - at(body.RIGHT_SHOULDER))
    frames = {body.PELVIS: pelvis, body.TORSO: torso, body.HEAD: torso}
    for foot, toe in _TOE_OF.items():
        frames[foot] = level_frame_from_forward(at(toe) - at(foot))
    return frames


def arm_correction(
    performer_direction: FloatArray, robot_direction: FloatArray, max_angle: float
) -> FloatArray:
    """The smallest rotation taking the performer's rest arm direction to the robot's, capped.

    Args:
        performer_direction: (3,) shoulder -> wrist at the reference, torso frame.
        robot_direction: (3,) shoulder -> hand in the robot's reference pose, its torso frame.
        max_angle: largest correction [rad]; a larger one is scaled down to it.

    Returns:
        (3, 3) rotation ``K``.
    """
    vector = log_rotations(rotation_between(performer_direction, robot_direction))
    angle = float(np.linalg.norm(vector))
    if angle > max_angle:
        vector = vector * (max_angle / angle)
    return np.asarray(exp_rotations(vector))


def arm_correction_weights(directions: FloatArray, reference_direction: FloatArray) -> FloatArray:
    """How much of an arm's correction applies: ``max(cos θ, 0)`` of the angle θ from rest.

    Args:
        directions: (N, 3) shoulder -> wrist directions in the torso frame (any length).
        reference_direction: (3,) unit direction at the reference frame.

    Returns:
        (N,) weights: 1 at the rest direction, 0 from 90 degrees away.
    """
    unit = _normalised(directions)
    return np.asarray(np.clip(unit @ reference_direction, 0.0, 1.0))


def calibrate(
    motion: Motion,
    robot: RobotBodyDimensions,
    *,
    reference_frame: int | None = None,
    max_arm_correction: float = MAX_ARM_CORRECTION,
    foot_contacts: dict[str, BoolArray] | None = None,
) -> Calibration:
    """Scales, orientation offsets and arm corrections of a performer for a robot.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        reference_frame: standing frame to calibrate on; chosen automatically when None.
        max_arm_correction: largest arm correction [rad] (0 disables them).
        foot_contacts: foot -> (N,) contact flags; a foot off the ground at the reference frame
            is calibrated at the most standing-like frame where it is in contact (None: every
            foot at the reference frame).

    Returns:
        The calibration.
    """
    frame = choose_reference_frame(motion) if reference_frame is None else reference_frame
    ideal = reference_body_frames(motion, frame)
    corrections: dict[str, FloatArray] = {}
    directions: dict[str, FloatArray] = {}
    torso = ideal[body.TORSO]
    for hand, shoulder in SHOULDER_OF.items():
        reach = torso.T @ (motion.positions(hand)[frame] - motion.positions(shoulder)[frame])
        directions[hand] = reach / max(float(np.linalg.norm(reach)), 1e-12)
        rest = robot.rest_transforms
        if hand in rest and shoulder in rest:
            robot_reach = np.asarray(rest[hand])[:3, 3] - np.asarray(rest[shoulder])[:3, 3]
            corrections[hand] = arm_correction(reach, robot_reach, max_arm_correction)
        else:
            corrections[hand] = np.eye(3)
        ideal[hand] = torso @ corrections[hand].T
    offsets = {name: motion.rotations(name)[frame].T @ ideal[name] for name in ORIENTED_BODIES}
    foot_frames = {foot: frame for foot in _TOE_OF}
    if foot_contacts is not None:
        scores = standing_scores(motion)
        for foot, toe in _TOE_OF.items():
            contact = foot_contacts.get(foot)
            if contact is None or contact[frame] or not contact.any():
                continue
            at = int(np.argmax(np.where(contact, scores, -np.inf)))
            flat = level_frame_from_forward(motion.positions(toe)[at] - motion.positions(foot)[at])
            offsets[foot] = motion.rotations(foot)[at].T @ flat
            foot_frames[foot] = at
    leg = motion.leg_length()
    arm = motion.arm_length()
    return Calibration(
        reference_frame=frame,
        leg_scale=robot.leg_length / leg,
        arm_scale=robot.arm_length / arm,
        performer_leg_length=leg,
        performer_arm_length=arm,
        orientation_offsets=offsets,
        arm_corrections=corrections,
        arm_reference_directions=directions,
        foot_reference_frames=foot_frames,
        performer_half_width=0.5
        * float(
            np.linalg.norm(
                (motion.positions(body.LEFT_HIP)[frame] - motion.positions(body.RIGHT_HIP)[frame])[
                    :2
                ]
            )
        ),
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
