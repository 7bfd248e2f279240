"""The robot's standing reference configuration and the body dimensions measured on it.

The reference configuration is the settings' ``reference_pose`` (joints not named at 0, clipped into
their limits) with the free-flyer root placed so that both soles are level and on the ground plane
``z = 0``, the pelvis frame is above ``x = y = 0`` and the pelvis faces ``+X`` (its x axis,
projected on the ground). A pose whose joint angles already make the soles level leaves the root
upright; otherwise the root is tilted by the smallest rotation that levels the mean sole normal.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import (
    FEET,
    LEFT_FOOT,
    LEFT_HAND,
    LEFT_HIP,
    LEFT_SHOULDER,
    PELVIS,
    RIGHT_FOOT,
    RIGHT_HAND,
    RIGHT_HIP,
    RIGHT_SHOULDER,
    LegPlane,
    RobotBodyDimensions,
)
from retarget.ik.model import KinematicModel
from retarget.robot.detection import joint_axis_local
from retarget.robot.geometry import Sole
from retarget.robot.stance import StanceCheck

FloatArray = npt.NDArray[np.float64]

#: Leg joints of legs without an ankle roll are kept this far inside their ranges in a stance
#: [rad]. Measured on H1 (Bandai walk 2): with 0.05 and 0.1 rad the walking stances the check
#: passes are ones the retargeting IK reaches only with hip yaw and ankle pitch at their stops,
#: and level 1 fell back at 8-10 touch-downs; with 0.2 rad at none.
NO_ANKLE_ROLL_STANCE_MARGIN = 0.2
#: A leg's folded length is measured with its knee this far inside the upper limit [rad].
KNEE_FOLD_MARGIN = 0.1


def joint_configuration(model: KinematicModel, pose: Mapping[str, float]) -> FloatArray:
    """``q`` with the root at the origin and the named joints at the given angles [rad].

    Joints not named keep the neutral value clipped into their limits; named angles are clipped too.

    Raises:
        UnknownNameError: a named joint is not an actuated joint of the model.
    """
    q = model.neutral_configuration()
    for name, angle in pose.items():
        i = model.joint_index(name)
        q[model.joint_q_index[i]] = np.clip(angle, model.limits.lower[i], model.limits.upper[i])
    return q


def _rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    axis = np.cross(a, b)
    s, c = float(np.linalg.norm(axis)), float(np.dot(a, b))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return np.asarray(pin.exp3(axis / s * np.arctan2(s, c)))


def place_on_ground(
    model: KinematicModel,
    q: FloatArray,
    frames: Mapping[str, str],
    soles: Mapping[str, Sole],
    *,
    forward: FloatArray | None = None,
) -> FloatArray:
    """Move the free-flyer root of ``q`` so the robot stands on ``z = 0`` (see module docstring).

    Args:
        model: the robot model (floating base).
        q: configuration whose joint angles are kept (its root pose is replaced).
        frames: semantic body -> frame; needs ``pelvis``, ``left_foot``, ``right_foot``.
        soles: foot body -> sole.
        forward: (3,) the robot's forward in the pelvis frame (None: the pelvis frame's x axis).

    Returns:
        The new configuration.
    """
    q = np.array(q, dtype=float)
    if not model.floating_base:
        return q
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    model.update_placements(q)
    feet = [model.frame_pose(model.frame_id(frames[f])) for f in FEET]
    normal = sum(foot.rotation[:, 2] for foot in feet)
    tilt = _rotation_between(normal / np.linalg.norm(normal), np.array([0.0, 0.0, 1.0]))
    pelvis_rotation = model.frame_pose(model.frame_id(frames[PELVIS])).rotation
    if forward is None:
        heading = tilt @ pelvis_rotation[:, 0]
    else:
        heading = tilt @ pelvis_rotation @ np.asarray(forward, dtype=float)
    yaw = np.arctan2(heading[1], heading[0])
    rotation = pin.rpy.rpyToMatrix(0.0, 0.0, -yaw) @ tilt
    sole_centres = [
        rotation @ foot.act(soles[f].offset) for foot, f in zip(feet, FEET, strict=True)
    ]
    pelvis = rotation @ model.frame_pose(model.frame_id(frames[PELVIS])).translation
    translation = -np.array([pelvis[0], pelvis[1], np.mean([c[2] for c in sole_centres])])
    q[:3] = translation
    q[3:7] = pin.Quaternion(rotation).coeffs()
    return q


def measure_body_dimensions(
    model: KinematicModel,
    q: FloatArray,
    frames: Mapping[str, str],
    soles: Mapping[str, Sole],
) -> RobotBodyDimensions:
    """Sizes of the robot by forward kinematics at its reference configuration ``q``.

    Args:
        model: the robot model.
        q: the reference configuration (soles on ``z = 0``).
        frames: semantic body or landmark -> frame (every mapped one becomes a rest transform).
        soles: foot body -> sole (its length gives ``foot_length``, its corners ``sole_corners``).
    """
    model.update_placements(q)
    rest = {
        body: np.array(model.frame_pose(model.frame_id(frame)).homogeneous, dtype=float)
        for body, frame in frames.items()
    }

    def distance(a: str, b: str) -> float:
        return float(np.linalg.norm(rest[a][:3, 3] - rest[b][:3, 3]))

    leg = (distance(LEFT_HIP, LEFT_FOOT) + distance(RIGHT_HIP, RIGHT_FOOT)) / 2.0
    arms = [
        distance(shoulder, hand)
        for shoulder, hand in ((LEFT_SHOULDER, LEFT_HAND), (RIGHT_SHOULDER, RIGHT_HAND))
        if shoulder in rest and hand in rest
    ]
    arm = float(np.mean(arms)) if arms else 0.0  # a legs-only robot
    return RobotBodyDimensions(
        rest_transforms=rest,
        leg_length=leg,
        arm_length=arm,
        pelvis_height=float(rest[PELVIS][2, 3]),
        ankle_height={foot: -float(rest[foot][2, :3] @ soles[foot].offset) for foot in FEET},
        foot_length=float(np.mean([soles[f].length for f in FEET])),
        sole_corners={foot: soles[foot].corners() for foot in FEET},
        ankle_roll_range=min(_ankle_roll_range(model, frames[foot]) for foot in FEET),
        foot_yaw_range=_foot_yaw_range(model, frames),
        leg_yaw_ranges={
            foot: r for foot in FEET if (r := _leg_yaw_range(model, frames[foot])) is not None
        },
        stance_check=_stance_check(model, q, frames) if model.floating_base else None,
        leg_planes={
            foot: plane for foot in FEET if (plane := _leg_plane(model, frames[foot])) is not None
        },
        folded_leg_length=_folded_leg_length(model, q, frames),
    )


def _folded_leg_length(
    model: KinematicModel, q: FloatArray, frames: Mapping[str, str]
) -> float | None:
    """Shorter hip-to-ankle distance [m] of the two legs with the knee (the second joint up from
    the foot whose world axis is within ~25° of y, after ``update_placements`` at ``q``) folded
    ``KNEE_FOLD_MARGIN`` inside the stop it bends towards, the other joints as in ``q``; None
    when a leg has fewer than two such joints.

    The knee folds towards whichever stop brings the foot nearer the hip: the upper one for
    most robots, the lower one where the knee's axis points the other way (IIT's iCub and
    ergoCub: ranges [-1.92, 0.09] and [-1.22, 0.09] rad; measured at the upper stop their legs
    came out longer folded than straight, 0.474 against 0.469 m and 0.773 against 0.765 m, and
    every swing foot was pushed out to a straight leg)."""
    first_actuated = 2 if model.floating_base else 1
    names = model.joint_names
    knees = []
    for foot in FEET:
        joint = int(model.model.frames[model.frame_id(frames[foot])].parentJoint)
        pitches = []
        while joint >= first_actuated:
            name = model.model.names[joint]
            axis = _joint_axis_world(model, joint)
            if axis is not None and abs(float(axis[1])) > 0.9 and name in names:
                pitches.append(names.index(name))
            joint = int(model.model.parents[joint])
        if len(pitches) < 2:
            model.update_placements(q)
            return None
        knees.append(pitches[1])

    def leg_length(foot: str, hip: str, knee: int, angle: float) -> float:
        folded = np.array(q, dtype=float)
        folded[model.joint_q_index[knee]] = angle
        model.update_placements(folded)
        return float(
            np.linalg.norm(
                model.frame_pose(model.frame_id(frames[foot])).translation
                - model.frame_pose(model.frame_id(frames[hip])).translation
            )
        )

    lengths = []
    for (foot, hip), knee in zip(
        ((LEFT_FOOT, LEFT_HIP), (RIGHT_FOOT, RIGHT_HIP)), knees, strict=True
    ):
        low, high = float(model.limits.lower[knee]), float(model.limits.upper[knee])
        ends = (max(low, high - KNEE_FOLD_MARGIN), min(high, low + KNEE_FOLD_MARGIN))
        lengths.append(min(leg_length(foot, hip, knee, angle) for angle in ends))
    model.update_placements(q)
    return min(lengths)


def _leg_plane(model: KinematicModel, foot_frame: str) -> LegPlane | None:
    """The ``LegPlane`` of a foot's leg (after ``update_placements`` at the reference pose, robot
    facing +X), or None when the leg is not built so: from the foot up, parallel pitch joints
    (axis within 0.1° of the world y), then one forward-axis joint (x), then one vertical (z),
    then no other actuated joint."""
    fid = model.frame_id(foot_frame)
    joint = int(model.model.frames[fid].parentJoint)
    first_actuated = 2 if model.floating_base else 1
    names = model.joint_names
    axes: list[tuple[FloatArray, FloatArray, int]] = []  # world axis, world origin, joint index
    while joint >= first_actuated:
        name = model.model.names[joint]
        if name in names:
            direction = _joint_axis_world(model, joint)
            if direction is None:
                return None
            origin = np.array(model.data.oMi[joint].translation, dtype=float)
            axes.append((direction, origin, names.index(name)))
        joint = int(model.model.parents[joint])
    aligned = [
        int(np.argmax(np.abs(a))) if np.max(np.abs(a)) > 1.0 - 1e-6 else -1 for a, _, _ in axes
    ]
    pitches = len(aligned) - 2
    if pitches < 1 or aligned != [1] * pitches + [0, 2]:
        return None
    pitch_axis = axes[0][0] / np.linalg.norm(axes[0][0])
    (roll_axis, roll_origin, roll), (_, yaw_origin, _) = axes[-2], axes[-1]
    ends = sorted(
        float(np.sign(roll_axis[0]))
        * np.array([model.limits.lower[roll], model.limits.upper[roll]])
    )
    foot = np.array(model.frame_pose(fid).translation, dtype=float)
    return LegPlane(
        yaw_origin=yaw_origin,
        roll_origin=roll_origin,
        pitch_axis=pitch_axis,
        offset=float(pitch_axis @ (foot - roll_origin)),
        roll_range=(float(ends[0]), float(ends[1])),
    )


def _stance_check(model: KinematicModel, q: FloatArray, frames: Mapping[str, str]) -> StanceCheck:
    """The robot's stance check; legs without an ankle roll stand with the pelvis level and their
    joints ``NO_ANKLE_ROLL_STANCE_MARGIN`` inside their ranges (``retarget.robot.stance``)."""
    if all(_ankle_roll_range(model, frames[foot]) > 0.0 for foot in FEET):
        return StanceCheck(model, q, frames)
    return StanceCheck(model, q, frames, margin=NO_ANKLE_ROLL_STANCE_MARGIN, level_pelvis=True)


def _leg_yaw_range(model: KinematicModel, foot_frame: str) -> tuple[float, float] | None:
    """Range [rad] of a foot's yaw relative to the pelvis from the vertical-axis joints of its leg.

    Sums the ranges of the leg's joints whose world axis is within ~25° of the vertical (after
    ``update_placements`` at the reference pose), signed by the axis direction; None when a leg
    has none (its yaw is then not bounded by this measure).
    """
    joint = int(model.model.frames[model.frame_id(foot_frame)].parentJoint)
    first_actuated = 2 if model.floating_base else 1
    names = model.joint_names
    low = high = 0.0
    found = False
    while joint >= first_actuated:
        name = model.model.names[joint]
        axis = _joint_axis_world(model, joint)
        if axis is not None and abs(float(axis[2])) > 0.9 and name in names:
            i = names.index(name)
            ends = sorted(
                float(np.sign(axis[2])) * np.array([model.limits.lower[i], model.limits.upper[i]])
            )
            low, high, found = low + ends[0], high + ends[1], True
        joint = int(model.model.parents[joint])
    return (low, high) if found else None


def _foot_yaw_range(model: KinematicModel, frames: Mapping[str, str]) -> tuple[float, float] | None:
    """Range [rad] of the left foot's yaw minus the right foot's that the hip yaw joints allow."""
    left = _leg_yaw_range(model, frames[LEFT_FOOT])
    right = _leg_yaw_range(model, frames[RIGHT_FOOT])
    if left is None or right is None:
        return None
    return (left[0] - right[1], left[1] - right[0])


def _ankle_roll_range(model: KinematicModel, foot_frame: str, depth: int = 3) -> float:
    """Smaller end of the range of the joint that rolls the foot about its forward axis [rad].

    Looks at the ``depth`` joints above the foot frame (after ``update_placements`` at the reference
    pose, robot facing +X): the first whose world axis is within ~25° of +X. 0 when there is none.
    """
    joint = int(model.model.frames[model.frame_id(foot_frame)].parentJoint)
    first_actuated = 2 if model.floating_base else 1
    names = model.joint_names
    for _ in range(depth):
        if joint < first_actuated:
            break
        name = model.model.names[joint]
        axis = _joint_axis_world(model, joint)
        if axis is not None and abs(float(axis[0])) > 0.9 and name in names:
            i = names.index(name)
            return float(min(abs(model.limits.lower[i]), abs(model.limits.upper[i])))
        joint = int(model.model.parents[joint])
    return 0.0


def _joint_axis_world(model: KinematicModel, joint: int) -> FloatArray | None:
    """World direction of a 1-DoF revolute joint's axis (None for other joints)."""
    shortname = model.model.joints[joint].shortname()
    local: tuple[float, ...] | None = {
        "JointModelRX": (1.0, 0.0, 0.0),
        "JointModelRY": (0.0, 1.0, 0.0),
    }.get(shortname)
    local = local or {"JointModelRZ": (0.0, 0.0, 1.0)}.get(shortname)
    if local is None:
        local = joint_axis_local(model.model.joints[joint])
        if local is None:
            return None
    return np.asarray(model.data.oMi[joint].rotation @ np.asarray(local, dtype=float))
