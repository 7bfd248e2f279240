"""The body segments pose fidelity compares: their end points on a robot and on a performer.

A segment is a straight line between two joints: thigh (hip -> knee), shin (knee -> ankle), upper
arm (shoulder -> elbow), forearm (elbow -> wrist) on each side, and the trunk (mid-hips ->
mid-shoulders). On a robot the joints are found from geometry, not names, so any URDF compares:

* the limb's chain is the joints from the root to the foot (hand) frame that the other foot's
  (hand's) chain does not share;
* the knee (elbow) is the chain joint after the first whose rotation over its range most changes
  the distance from the chain's first joint to the foot (hand) frame;
* the hip (shoulder) is the origin of the last joint before the knee (elbow) that bends the segment
  (its axis more than 45 deg from the line to the knee (elbow): a twist joint part-way down the
  thigh or upper arm is skipped), else of the chain's first joint;
* the ankle (wrist) is the origin of the first joint after the knee (elbow) that bends the segment
  (its axis more than 45 deg from the segment) and is not at the knee (elbow) itself; without one
  (H1's arm ends at the elbow link) the foot (hand) frame.

On a performer the hip, ankle, shoulder, elbow and wrist are the skeleton convention's joints
(``Motion.body_joints``); the knee is the joint between hip and ankle that splits the bone
chain most evenly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget import body
from retarget.errors import ConfigurationError
from retarget.mocap.motion import Motion
from retarget.robot.loading import Robot

FloatArray = npt.NDArray[np.float64]

SIDES: Final = ("left", "right")
#: Limb segment -> (upper joint, lower joint), per side (``left_thigh`` = left hip -> left knee).
LIMB_SEGMENTS: Final = {
    "thigh": ("hip", "knee"),
    "shin": ("knee", "ankle"),
    "upper_arm": ("shoulder", "elbow"),
    "forearm": ("elbow", "wrist"),
}
TRUNK: Final = "trunk"
#: Every compared segment, in report order.
SEGMENTS: Final = (
    *(f"{side}_{limb}" for limb in LIMB_SEGMENTS for side in SIDES),
    TRUNK,
)
#: Joint points of one side.
POINTS: Final = ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")
#: A joint after the knee (elbow) bends the segment when its axis is further than this from it [rad].
BENDING_AXIS_ANGLE: Final = np.deg2rad(45.0)
#: A joint nearer to the knee (elbow) than this share of the segment belongs to the knee (elbow).
AT_JOINT_SHARE: Final = 0.25
#: Angles at which a joint's range is swept to see how it changes the limb's length.
SWEEP_SAMPLES: Final = 9


@dataclass(frozen=True)
class RobotPoint:
    """A robot point: a pinocchio frame's origin.

    Attributes:
        frame: the frame name (a joint's frame, or the foot / hand frame).
        joint: the URDF joint whose origin it is ("" for a foot or hand frame).
    """

    frame: str
    joint: str = ""


def robot_points(robot: Robot) -> dict[str, RobotPoint]:
    """``"<side>_<point>"`` -> robot point, for every point of :data:`POINTS` (module docstring);
    the arm's (leg's) points only where the robot maps both hands (feet).

    Raises:
        ConfigurationError: a limb chain has fewer than two joints.
    """
    model = robot.model.model
    data = model.createData()
    q_ref = np.asarray(robot.reference_configuration, dtype=float)
    pin.forwardKinematics(model, data, q_ref)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q_ref)
    points: dict[str, RobotPoint] = {}
    for upper, middle, lower, ends in (
        ("hip", "knee", "ankle", body.FEET),
        ("shoulder", "elbow", "wrist", body.HANDS),
    ):
        if any(end not in robot.frames for end in ends):
            continue  # a robot without hands (or feet): that limb pair has no points
        chains = [_chain(robot, robot.frames[end]) for end in ends]
        shared = 0
        while shared < min(len(c) for c in chains) and chains[0][shared] == chains[1][shared]:
            shared += 1
        for side, end, chain in zip(SIDES, ends, chains, strict=True):
            limb = chain[shared:]
            if len(limb) < 2:
                raise ConfigurationError(
                    f"{robot.name}: the {side} {upper}-{lower} chain has {len(limb)} joint(s); "
                    f"pose fidelity needs at least two (a {upper} and a {middle})"
                )
            end_frame = robot.frames[end]
            end_id = model.getFrameId(end_frame)
            bend = _bending_joint(model, data, q_ref, limb[1:], limb[0], end_id)
            before = limb[: limb.index(bend)]
            top = _proximal_joint(model, data, before, bend)
            distal = _distal_point(model, data, limb[limb.index(bend) + 1 :], bend, end_id)
            points[f"{side}_{upper}"] = _joint_point(model, top)
            points[f"{side}_{middle}"] = _joint_point(model, bend)
            points[f"{side}_{lower}"] = (
                RobotPoint(end_frame) if distal is None else _joint_point(model, distal)
            )
    return points


def _chain(robot: Robot, frame: str) -> list[int]:
    """Joint ids from the root (excluded, with the free-flyer) down to a frame's parent joint."""
    model = robot.model.model
    joint = int(model.frames[robot.model.frame_id(frame)].parentJoint)
    first = 2 if robot.model.floating_base else 1
    chain = []
    while joint >= first:
        chain.append(joint)
        joint = int(model.parents[joint])
    return chain[::-1]


def _joint_point(model: pin.Model, joint: int) -> RobotPoint:
    name = str(model.names[joint])
    if not model.existFrame(name, pin.FrameType.JOINT):
        raise ConfigurationError(f"{model.name}: joint '{name}' has no joint frame")
    return RobotPoint(name, name)


def _end_position(model: pin.Model, data: pin.Data, q: FloatArray, end_id: int) -> FloatArray:
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return np.array(data.oMf[end_id].translation)


def _bending_joint(
    model: pin.Model,
    data: pin.Data,
    q_ref: FloatArray,
    candidates: list[int],
    top: int,
    end_id: int,
) -> int:
    """The candidate joint whose sweep over its range most changes the top-to-end distance."""
    spans = []
    for joint in candidates:
        jm = model.joints[joint]
        if jm.nq != 1:
            spans.append(0.0)
            continue
        iq = jm.idx_q
        low = max(float(model.lowerPositionLimit[iq]), -np.pi)
        high = min(float(model.upperPositionLimit[iq]), np.pi)
        lengths = []
        for angle in np.linspace(low, high, SWEEP_SAMPLES):
            q = np.array(q_ref)
            q[iq] = angle
            end = _end_position(model, data, q, end_id)
            lengths.append(float(np.linalg.norm(end - data.oMi[top].translation)))
        spans.append(max(lengths) - min(lengths))
    # leave data at the reference pose
    _end_position(model, data, q_ref, end_id)
    pin.computeJointJacobians(model, data, q_ref)
    return candidates[int(np.argmax(spans))]


def _bends(data: pin.Data, jm: pin.JointModel, direction: FloatArray) -> bool:
    """Whether a 1-DoF revolute joint's axis is further than ``BENDING_AXIS_ANGLE`` from a line."""
    axis = np.array(data.J[3:6, jm.idx_v])
    norm = float(np.linalg.norm(axis))
    if jm.nv != 1 or norm < 1e-9:  # not 1-DoF, or prismatic
        return False
    angle = float(np.arccos(min(abs(float(axis @ direction)) / norm, 1.0)))
    return angle > BENDING_AXIS_ANGLE


def _proximal_joint(model: pin.Model, data: pin.Data, before: list[int], bend: int) -> int:
    """The last joint before ``bend`` that bends the segment (a twist joint, G1's hip yaw half-way
    down the thigh, is skipped; H1's shoulder roll, 15 cm out of the torso, is kept), or the
    chain's first joint."""
    origin = np.array(data.oMi[bend].translation)
    top = np.array(data.oMi[before[0]].translation)
    reach = float(np.linalg.norm(origin - top))
    for joint in reversed(before):
        vector = origin - np.array(data.oMi[joint].translation)
        distance = float(np.linalg.norm(vector))
        if distance < AT_JOINT_SHARE * reach or distance <= 0.0:
            continue
        if _bends(data, model.joints[joint], vector / distance):
            return joint
    return before[0]


def _distal_point(
    model: pin.Model, data: pin.Data, after: list[int], bend: int, end_id: int
) -> int | None:
    """The first joint after ``bend`` that bends the segment away from ``bend``, or None."""
    origin = np.array(data.oMi[bend].translation)
    end = np.array(data.oMf[end_id].translation)
    length = float(np.linalg.norm(end - origin))
    if length <= 0.0:
        return None
    direction = (end - origin) / length
    for joint in after:
        jm = model.joints[joint]
        if jm.nv != 1:
            continue
        position = np.array(data.oMi[joint].translation)
        if np.linalg.norm(position - origin) < AT_JOINT_SHARE * length:
            continue
        if _bends(data, jm, direction):
            return joint
    return None


def performer_points(motion: Motion) -> dict[str, int]:
    """``"<side>_<point>"`` -> the performer's joint index, for every point of :data:`POINTS`."""
    semantic = {
        "hip": "hip",
        "ankle": "foot",
        "shoulder": "shoulder",
        "elbow": "elbow",
        "wrist": "hand",
    }
    points: dict[str, int] = {}
    for side in SIDES:
        for point, name in semantic.items():
            points[f"{side}_{point}"] = motion.joint_index(motion.body_joints[f"{side}_{name}"])
        points[f"{side}_knee"] = _performer_knee(
            motion, points[f"{side}_hip"], points[f"{side}_ankle"]
        )
    return points


def _performer_knee(motion: Motion, hip: int, ankle: int) -> int:
    """The joint between hip and ankle that splits the bone chain most evenly."""
    positions = motion.world_positions[0]
    chain = []
    joint = motion.parents[ankle]
    while joint >= 0 and joint != hip:
        chain.append(joint)
        joint = motion.parents[joint]
    if joint != hip or not chain:
        raise ConfigurationError(
            f"{motion.source}: no knee joint between '{motion.joint_names[hip]}' and "
            f"'{motion.joint_names[ankle]}' in the skeleton (a leg needs hip -> knee -> ankle)"
        )

    def length(bottom: int, top: int) -> float:
        total, j = 0.0, bottom
        while j != top:
            parent = motion.parents[j]
            total += float(np.linalg.norm(positions[j] - positions[parent]))
            j = parent
        return total

    return max(chain, key=lambda j: min(length(j, hip), length(ankle, j)))
