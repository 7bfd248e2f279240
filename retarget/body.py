"""Semantic bodies: the vocabulary shared by the mocap side and the robot side.

The mocap side (``retarget.mocap``, ``retarget.mapping``) produces, for every source frame, a world
pose per semantic body; the robot side (``retarget.robot``) says which robot frame is which body and
how big the robot is. Neither side imports the other: they meet in the types below.

World frame everywhere: metres, Z up, right-handed, the ground is the plane ``z = 0``, and a person or
robot standing in its reference pose faces ``+X`` with its left side towards ``+Y``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

PELVIS: Final = "pelvis"
LEFT_FOOT: Final = "left_foot"
RIGHT_FOOT: Final = "right_foot"
LEFT_HAND: Final = "left_hand"
RIGHT_HAND: Final = "right_hand"
TORSO: Final = "torso"
HEAD: Final = "head"

#: Bodies that become IK tasks.
TASK_BODIES: Final = (PELVIS, LEFT_FOOT, RIGHT_FOOT, LEFT_HAND, RIGHT_HAND, TORSO, HEAD)
FEET: Final = (LEFT_FOOT, RIGHT_FOOT)
HANDS: Final = (LEFT_HAND, RIGHT_HAND)

#: Landmarks used for calibration only (positions), in addition to the task bodies.
LEFT_HIP: Final = "left_hip"
RIGHT_HIP: Final = "right_hip"
LEFT_SHOULDER: Final = "left_shoulder"
RIGHT_SHOULDER: Final = "right_shoulder"
LANDMARKS: Final = (LEFT_HIP, RIGHT_HIP, LEFT_SHOULDER, RIGHT_SHOULDER)


@dataclass(frozen=True)
class LegPlane:
    """A leg without an ankle roll: a vertical-axis joint, below it a forward-axis joint, below
    that only parallel pitch joints down to the foot (Unitree H1: hip yaw, hip roll, hip, knee and
    ankle pitch). Turned by the pelvis's turn ``P`` (world, from the reference pose), the hip yaw
    ``ψ`` and the hip roll ``φ``, the foot frame stays on the plane through the roll joint normal to
    ``P Rz(ψ) Rx(φ) pitch_axis``, ``offset`` from it: the one constraint such a leg puts on a flat
    foot and the pelvis above it. All in the world, in the reference pose.

    Attributes:
        yaw_origin: (3,) a point on the vertical joint axis [m].
        roll_origin: (3,) a point on the forward joint axis [m].
        pitch_axis: (3,) unit direction of the pitch joint axes.
        offset: ``pitch_axis · (foot - roll_origin)`` [m], the same for every pitch angle.
        roll_range: ``(low, high)`` [rad] of ``φ``, the forward-axis joint's range (signed by
            its axis, ``+X`` positive).
    """

    yaw_origin: FloatArray
    roll_origin: FloatArray
    pitch_axis: FloatArray
    offset: float
    roll_range: tuple[float, float] = (-np.pi, np.pi)


@dataclass(frozen=True)
class RobotBodyDimensions:
    """What calibration needs to know of a robot, measured on its URDF in its reference pose.

    The reference pose is the robot standing upright, feet flat on the ground (soles at ``z = 0``),
    facing ``+X``, arms hanging down, with its pelvis above the world origin (x = y = 0).

    Attributes:
        rest_transforms: semantic body or landmark name -> 4x4 homogeneous pose of the robot frame
            mapped to that body, in the world, in the reference pose [m]. Contains every body of
            ``TASK_BODIES`` the robot maps (torso/head may be missing) and every ``LANDMARKS`` entry.
        leg_length: mean hip-to-ankle distance of the two legs [m] (left_hip -> left_foot frame).
        arm_length: mean shoulder-to-hand distance of the two arms [m].
        pelvis_height: height of the pelvis frame above the ground in the reference pose [m].
        ankle_height: height of each foot frame above its sole when the foot is flat [m]
            (body name -> height); a locked foot target is placed at this height.
        foot_length: sole length along the foot's forward axis [m], for contact and display.
        sole_corners: foot body -> (4, 3) corners of the sole rectangle in the foot frame [m]
            (front-left, front-right, back-right, back-left); swing targets keep the lowest corner
            above the ground. Empty when unknown: then a point ``ankle_height`` under the foot
            frame and the two ends of a ``foot_length`` sole stand in.
        foot_footprints: foot body -> (4, 3) corners of the rectangle bounding the foot's links
            and sole seen from above, at the sole's height, in the foot frame [m]
            (``retarget.capsules.foot_footprints``): what the swing clearance keeps apart
            (JVRC-1's ankle links are wider than its soles). Empty when unknown: the sole
            corners stand in.
        ankle_roll_range: how far [rad] each leg can lean sideways with its foot flat: the smaller
            end of the ankle roll joint's range (0 without an ankle roll, e.g. H1; None: unknown, no
            limit). A flat foot then stands at most ``hip offset + leg · sin(range)`` sideways from
            the hip centre, and foot targets are kept there.
        foot_yaw_range: ``(low, high)`` [rad] of the left foot's yaw minus the right foot's that the
            legs' vertical-axis (hip yaw) joints allow, from their URDF ranges (JVRC-1: -90°..60°,
            toe-in..toe-out); None: unknown, no limit. Feet standing together on the ground are kept
            within it.
        leg_yaw_ranges: foot -> ``(low, high)`` [rad] of that foot's yaw minus the pelvis's that its
            leg's vertical-axis joints allow (JVRC-1 left: -45°..30°); empty: unknown. The pelvis
            target's yaw is kept within them from the feet on the ground.
        leg_planes: foot -> its leg's ``LegPlane``, for legs without an ankle roll built as it
            describes (H1); empty otherwise. A pelvis target above a standing foot is moved onto
            that leg's plane (``retarget.mapping.trunk``).
        folded_leg_length: hip-to-ankle distance [m] with the knee (the second pitch joint up from
            the foot) ``KNEE_FOLD_MARGIN`` inside its upper limit (H1: 0.43 m, its knee stops at
            2.05 rad): targets keep each leg at least this long; None: unknown.
        stance_check: ``stance_check(left, right)``: whether the robot's legs reach the two (4, 4)
            foot frame poses together (``retarget.robot.stance.StanceCheck``); None: unknown. Feet
            standing together are kept where it says the robot can stand.
    """

    rest_transforms: dict[str, FloatArray]
    leg_length: float
    arm_length: float
    pelvis_height: float
    ankle_height: dict[str, float]
    foot_length: float = 0.2
    sole_corners: dict[str, FloatArray] = field(default_factory=dict)
    foot_footprints: dict[str, FloatArray] = field(default_factory=dict)
    ankle_roll_range: float | None = None
    foot_yaw_range: tuple[float, float] | None = None
    leg_yaw_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    leg_planes: dict[str, LegPlane] = field(default_factory=dict)
    folded_leg_length: float | None = None
    stance_check: Callable[[FloatArray, FloatArray], bool] | None = field(
        default=None, compare=False, repr=False
    )


@dataclass(frozen=True)
class BodyTargets:
    """Per-frame world poses of the robot frames that the IK must follow (the task targets).

    Produced by ``retarget.mapping`` from a performer's motion and a ``RobotBodyDimensions``:
    positions are already scaled to the robot, rotations are already the *robot frame's* world
    orientation (the performer's body orientation composed with the robot frame's rest offset).

    Attributes:
        frame_period: time between source frames [s].
        positions: body name -> (N, 3) positions [m].
        rotations: body name -> (N, 3, 3) rotation matrices (world from robot frame).
        contacts: foot body name -> (N,) bool, True while the foot is in contact (target locked).
        leg_scale: robot leg length / performer leg length [-].
        arm_scale: robot arm length / performer arm length [-].
        source_positions: joint name -> (N, 3) performer joint positions [m] before scaling, for display
            (may be empty).
        directions: segment name (``left_forearm``, ...) -> (N, 3) unit world direction of the
            performer's segment, the target of the robot's same segment (may be empty).
    """

    frame_period: float
    positions: dict[str, FloatArray]
    rotations: dict[str, FloatArray]
    contacts: dict[str, BoolArray]
    leg_scale: float
    arm_scale: float
    source_positions: dict[str, FloatArray] = field(default_factory=dict)
    directions: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def frame_count(self) -> int:
        """Number of source frames N."""
        return int(next(iter(self.positions.values())).shape[0])

    @property
    def bodies(self) -> tuple[str, ...]:
        """Names of the bodies that have targets, in ``TASK_BODIES`` order."""
        return tuple(b for b in TASK_BODIES if b in self.positions)
