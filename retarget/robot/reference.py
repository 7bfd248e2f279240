"""A standing reference pose found, not assumed: arms down, elbows and knees as straight as the
joint limits allow.

A URDF's zero configuration is often no natural stance: G1-23's elbows are bent 90° (forearms
forward), T1's arms stretch out sideways, some legs are crouched. Calibration measures the arm and
leg lengths in the reference pose and the posture task pulls towards it, so such a zero pose makes
the arms short and bent. :func:`find_reference_pose` checks each limb in the neutral configuration
(root at the origin) and, where it is not natural, solves the limb's inverse kinematics for it:

* an **arm**'s elbow is pulled straight down below the shoulder (tilted ``ARM_OUTWARD`` outwards)
  and its hand to where the forearm, bent ``ELBOW_BEND`` forwards, puts it (the shipped robots'
  reference arms): the upper arm's twist is then the one that bends the elbow forwards, as a
  performer's does (with the hand alone pulled down, a straight arm leaves the twist free, and
  H1-2's reference came out twisted 141 deg, its elbow bending backwards). Without both
  hands' upper arms found, the hand is pulled straight down to twice the arm's chain length;
* a **leg**'s foot is pulled straight down the same way, its orientation kept (flat, as in the
  neutral pose).

Each solve is a damped Gauss-Newton on the limb's joints alone, every joint kept ``LIMIT_MARGIN``
inside its range. The limb takes the pose found only when it reaches ``LONGER`` farther than in the
neutral pose, or (an arm) hangs ``LOWER`` nearer to straight down, or (an arm) its elbow is bent
more than ``BENT`` but not forwards (``FORWARD_SHARE``): a limb already natural keeps its neutral
angles.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import (
    LEFT_FOOT,
    LEFT_HAND,
    LEFT_HIP,
    LEFT_SHOULDER,
    RIGHT_FOOT,
    RIGHT_HAND,
    RIGHT_HIP,
    RIGHT_SHOULDER,
)
from retarget.ik.model import KinematicModel
from retarget.robot.detection import joint_axis_local, knee_joint
from retarget.robot.shoulder_branches import upper_arm_joints

FloatArray = npt.NDArray[np.float64]

#: A found arm pose hangs this far outwards from the vertical [rad].
ARM_OUTWARD: Final = np.radians(6.0)
#: A found arm's elbow is bent this much forwards [rad] (the shipped robots' reference arms).
ELBOW_BEND: Final = 0.3
#: A neutral arm whose elbow is bent more than this [deg] ...
BENT: Final = 10.0
#: ... is natural only where its forearm bends forwards: this share of the bend's direction [-]
#: along the robot's forward (HighTorque Hi's neutral forearms bend inwards, across the body).
FORWARD_SHARE: Final = 0.5
#: A chain joint after the elbow nearer it than this share of the elbow -> hand distance is no
#: wrist [-].
AT_ELBOW: Final = 0.25
#: A limb is not natural when the found pose reaches this fraction farther [-] ...
LONGER: Final = 0.03
#: ... or (an arm) hangs this much nearer to straight down [deg].
LOWER: Final = 15.0
#: Joints of a found pose stay this far inside their ranges [rad].
LIMIT_MARGIN: Final = 0.02
#: The reference's knees are bent this much into their range [rad] (as the shipped robots').
KNEE_BEND: Final = 0.4
#: A knee the reference bends is kept this far bent from straight while retargeting [rad]: a
#: straight knee is a singularity of the leg (the shipped H1's [position_limits]: 0.2 rad; the
#: bare H1 on a Bandai walk: 7 level-1 fallbacks without, none with).
KNEE_STRAIGHT_MARGIN: Final = 0.2
#: An elbow is kept this far bent from straight, on the reference's side, while retargeting [rad]:
#: at a straight elbow the upper arm's twist moves neither hand nor forearm, and drifts (bare iCub
#: on CMU 01_01: its right shoulder yaw spun to its stop within 0.2 s while the elbow was straight,
#: and the elbow then could only bend sideways: forearm 20 deg mean off, 13 % unlike); and a
#: human elbow never bends the other way (H1-2's range reaches 90 deg past straight).
ELBOW_STRAIGHT_MARGIN: Final = 0.2
#: Samples of an elbow's range when finding its straight angle [-].
ELBOW_SAMPLES: Final = 181
#: The reference's arm joints stay this far inside their ranges [rad] (``_arms_off_their_stops``).
STOP_MARGIN: Final = 0.2
#: Seeded random starts of an arm solve (besides the neutral pose).
RANDOM_STARTS: Final = 12
#: A joint goes back to its neutral angle where that moves the hand less than this [m].
KEEP_TOLERANCE: Final = 0.005
#: Gauss-Newton iterations of a limb solve.
ITERATIONS: Final = 200
#: Damping of the limb solves [m²].
DAMPING: Final = 1e-4
#: Largest joint change of one iteration [rad].
MAX_STEP: Final = 0.2


@dataclass(frozen=True)
class ReferencePose:
    """A found reference pose.

    Attributes:
        pose: actuated joint name -> angle [rad] of every joint a solve moved.
        notes: one line per limb, saying whether it was natural and what was found.
        knee_ranges: knee joint -> ``(lower, upper)`` operating range [rad] that keeps it
            ``KNEE_STRAIGHT_MARGIN`` bent (as the shipped H1's settings do by hand).
        elbow_ranges: elbow joint -> ``(lower, upper)`` operating range [rad] that keeps it
            ``ELBOW_STRAIGHT_MARGIN`` bent on the reference's side of straight.
    """

    pose: dict[str, float]
    notes: tuple[str, ...]
    knee_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    elbow_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)


def _chain(model: KinematicModel, top: str, bottom: str) -> list[int]:
    """Pinocchio joint ids from the joint carrying frame ``top`` down to the one carrying
    ``bottom`` (both included, root side first); empty when ``top`` is not above ``bottom``."""
    first = int(model.model.frames[model.frame_id(top)].parentJoint)
    joint = int(model.model.frames[model.frame_id(bottom)].parentJoint)
    chain = []
    while joint > 0:
        chain.append(joint)
        if joint == first:
            return chain[::-1]
        joint = int(model.model.parents[joint])
    return []


def _chain_length(model: KinematicModel, data: pin.Data, chain: list[int], end: int) -> float:
    """Sum of the distances between consecutive joint origins of ``chain`` and on to frame
    ``end`` (the limb's length when straight) [m]."""
    points = [np.asarray(data.oMi[j].translation) for j in chain]
    points.append(np.asarray(data.oMf[end].translation))
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _actuated(model: KinematicModel, chain: list[int]) -> list[int]:
    """Indices in ``model.joint_names`` of the actuated joints of ``chain`` (pinocchio joint ids),
    in chain order (locked ones are not in the model's joints)."""
    names = model.joint_names
    return [names.index(model.model.names[j]) for j in chain if model.model.names[j] in names]


@dataclass(frozen=True)
class _Goal:
    """Where a limb is solved to: the joints of ``chain`` (pinocchio joint ids) take frame
    ``frame`` to ``target`` (world, [m]; None: the frame is free) and, when given, to
    ``rotation`` (world), the origin of each joint of ``via`` to its point (world, [m]), and the
    axis of each revolute joint of ``axes`` to its direction (world, unit; 1 m per unit of
    difference).
    """

    chain: list[int]
    frame: int
    target: FloatArray | None
    rotation: FloatArray | None
    via: tuple[tuple[int, FloatArray], ...] = ()
    axes: tuple[tuple[int, FloatArray], ...] = ()


def _solve(
    model: KinematicModel, q: FloatArray, goal: _Goal, *, free_height: bool = False
) -> FloatArray:
    """Damped Gauss-Newton of the ``goal.chain`` joints taking ``goal.frame`` to ``goal.target``
    (and to ``goal.rotation``, when given; with ``free_height`` the height is free), joints
    ``LIMIT_MARGIN`` inside their ranges."""
    chain, frame, target, rotation = goal.chain, goal.frame, goal.target, goal.rotation
    pm = model.model
    data = pm.createData()
    actuated = _actuated(model, chain)
    if not actuated:
        return q
    columns = [int(model.joint_v_index[i]) for i in actuated]
    rows = [int(model.joint_q_index[i]) for i in actuated]
    lower = np.array([model.limits.lower[i] for i in actuated]) + LIMIT_MARGIN
    upper = np.array([model.limits.upper[i] for i in actuated]) - LIMIT_MARGIN
    q = np.array(q, dtype=float)
    q[rows] = np.clip(q[rows], np.minimum(lower, upper), np.maximum(lower, upper))
    for _ in range(ITERATIONS):
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        pose = data.oMf[frame]
        error, rows_J = [], []
        J = pin.getFrameJacobian(pm, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        if target is not None:
            error.append(target - pose.translation)
            rows_J.append(J[:3])
        if rotation is not None:
            error.append(pin.log3(rotation @ pose.rotation.T))  # 1 m per rad
            rows_J.append(J[3:])
        for joint, point in goal.via:
            error.append(point - data.oMi[joint].translation)
            Jv = pin.getJointJacobian(pm, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            rows_J.append(Jv[:3])
        for joint, direction in goal.axes:
            axis = _world_axis(model, data, joint)
            if axis is None:
                continue
            Jw = pin.getJointJacobian(pm, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            error.append(direction - axis)
            rows_J.append(-pin.skew(axis) @ Jw[3:])  # d(axis)/dt = w x axis
        e, J = np.concatenate(error), np.vstack(rows_J)
        if free_height:
            e, J = np.delete(e, 2), np.delete(J, 2, axis=0)
        if float(np.linalg.norm(e)) < 1e-6:
            break
        Jc = J[:, columns]
        step = Jc.T @ np.linalg.solve(Jc @ Jc.T + DAMPING * np.eye(Jc.shape[0]), e)
        step = np.clip(step, -MAX_STEP, MAX_STEP)
        q[rows] = np.clip(q[rows] + step, np.minimum(lower, upper), np.maximum(lower, upper))
    return q


def _error(model: KinematicModel, q: FloatArray, goal: _Goal) -> float:
    """Distance [m] of ``goal.frame`` from ``goal.target`` at ``q``, plus each ``goal.via``
    joint's from its point."""
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, q)
    error = sum(float(np.linalg.norm(p - data.oMi[j].translation)) for j, p in goal.via)
    for joint, direction in goal.axes:
        axis = _world_axis(model, data, joint)
        error += 0.0 if axis is None else float(np.linalg.norm(direction - axis))
    if goal.target is not None:
        error += float(np.linalg.norm(goal.target - data.oMf[goal.frame].translation))
    return error


def _forearm_end(
    pm: pin.Model, data: pin.Data, chain: list[int], elbow: int, hand: int
) -> tuple[int | None, FloatArray]:
    """The wrist: the origin of the chain joint after ``elbow`` farthest from it (None and the
    ``hand`` frame's origin where every such joint sits within ``AT_ELBOW`` of the elbow -> hand
    distance: H1's arm ends at the elbow link), and its position at the configuration ``data``
    holds."""
    at_elbow = np.asarray(data.oMi[elbow].translation)
    end = np.asarray(data.oMf[hand].translation)
    after = chain[chain.index(elbow) + 1 :] if elbow in chain else []
    reach = float(np.linalg.norm(end - at_elbow))
    far = max(
        after,
        key=lambda j: float(np.linalg.norm(data.oMi[j].translation - at_elbow)),
        default=None,
    )
    if far is None or np.linalg.norm(data.oMi[far].translation - at_elbow) < AT_ELBOW * reach:
        return None, end
    return far, np.asarray(data.oMi[far].translation)


def _forearm_bend(
    pm: pin.Model,
    data: pin.Data,
    chain: list[int],
    upper_arm: tuple[int, int],
    hand: int,
    ahead: FloatArray,
) -> tuple[float, float]:
    """The elbow's bend [deg] (the angle between the upper arm and the forearm, elbow -> wrist)
    and the share [-] of the bend's direction (the forearm's part across the upper arm) along
    ``ahead``, at the configuration ``data`` holds."""
    shoulder, elbow = (np.asarray(data.oMi[j].translation) for j in upper_arm)
    u = elbow - shoulder
    u = u / max(float(np.linalg.norm(u)), 1e-12)
    f = _forearm_end(pm, data, chain, upper_arm[1], hand)[1] - elbow
    f = f / max(float(np.linalg.norm(f)), 1e-12)
    across = f - float(f @ u) * u
    size = float(np.linalg.norm(across))
    bend = float(np.degrees(np.arccos(np.clip(float(f @ u), -1.0, 1.0))))
    return bend, (float(across @ ahead) / size if size > 1e-9 else 1.0)


def _bent_arm_goal(
    pm: pin.Model,
    data: pin.Data,
    chain: list[int],
    hand: int,
    upper_arm: tuple[int, int],
    down: FloatArray,
    ahead: FloatArray,
    side: float,
) -> _Goal:
    """The elbow ``upper_arm[1]`` below the shoulder ``upper_arm[0]`` along ``down``, the wrist
    (:func:`_forearm_end`) where the forearm bent ``ELBOW_BEND`` towards ``ahead`` puts it
    (lengths at the configuration ``data`` holds), the elbow's axis across the body (``side``:
    +1 along the robot's left, -1 its right) so that it bends the forearm forwards, not sideways;
    the hand frame free where the wrist is a joint."""
    shoulder, elbow = (np.asarray(data.oMi[j].translation) for j in upper_arm)
    wrist, at_wrist = _forearm_end(pm, data, chain, upper_arm[1], hand)
    upper = float(np.linalg.norm(elbow - shoulder))
    fore = float(np.linalg.norm(at_wrist - elbow))
    at_elbow = shoulder + upper * down
    goal_wrist = at_elbow + fore * (np.cos(ELBOW_BEND) * down + np.sin(ELBOW_BEND) * ahead)
    via = ((upper_arm[1], at_elbow),)
    # the joints below the elbow keep their angles (a forearm twist moves an off-axis wrist a
    # little: solved, it turned H1-2's hands 105 deg)
    chain = chain[: chain.index(upper_arm[1]) + 1] if upper_arm[1] in chain else chain
    across = ((upper_arm[1], side * np.cross(down, ahead) / np.linalg.norm(np.cross(down, ahead))),)
    if wrist is None:
        return _Goal(chain, hand, goal_wrist, None, via=via, axes=across)
    return _Goal(chain, hand, None, None, via=(*via, (wrist, goal_wrist)), axes=across)


def _random_starts(model: KinematicModel, chain: list[int]) -> list[FloatArray]:
    """``RANDOM_STARTS`` seeded angle vectors of ``chain``'s actuated joints, within the limits."""
    actuated = _actuated(model, chain)
    low = np.array([model.limits.lower[i] for i in actuated])
    high = np.array([model.limits.upper[i] for i in actuated])
    generator = np.random.default_rng(0)
    return [generator.uniform(low, high) for _ in range(RANDOM_STARTS)]


def _world_axis(model: KinematicModel, data: pin.Data, joint: int) -> FloatArray | None:
    """World direction of a revolute joint's axis at the configuration ``data`` holds."""
    local: tuple[float, ...] | None = {
        "JointModelRX": (1.0, 0.0, 0.0),
        "JointModelRY": (0.0, 1.0, 0.0),
        "JointModelRZ": (0.0, 0.0, 1.0),
    }.get(model.model.joints[joint].shortname())
    if local is None:
        local = joint_axis_local(model.model.joints[joint])
    if local is None:
        return None
    return np.asarray(data.oMi[joint].rotation @ np.asarray(local, dtype=float))


def _mirrored_starts(
    model: KinematicModel,
    chains: tuple[list[int], list[int]],
    starts: list[FloatArray],
    normal: FloatArray,
) -> list[FloatArray] | None:
    """The mirror images (in the plane through the root with normal ``normal``, the robot's
    left) of ``starts`` of the first chain's actuated joints, as angles of the second chain's,
    within its limits: a joint turning about ``a`` by ``θ`` mirrors to one about ``M a`` by
    ``-θ``. None when the chains are no mirror pair (other joint counts or axes)."""
    first, second = (_actuated(model, c) for c in chains)
    ids = [[j for j in c if model.model.names[j] in model.joint_names] for c in chains]
    if len(first) != len(second):
        return None
    data = model.model.createData()
    pin.forwardKinematics(model.model, data, model.neutral_configuration())
    mirror = np.eye(3) - 2.0 * np.outer(normal, normal)
    signs = []
    for a, b in zip(*ids, strict=True):
        axis_a, axis_b = _world_axis(model, data, a), _world_axis(model, data, b)
        if axis_a is None or axis_b is None:
            return None
        cosine = float(axis_b @ mirror @ axis_a)
        if abs(cosine) < 0.9:
            return None
        signs.append(-1.0 if cosine > 0.0 else 1.0)
    low = np.array([model.limits.lower[i] for i in second])
    high = np.array([model.limits.upper[i] for i in second])
    return [np.clip(np.asarray(signs) * start, low, high) for start in starts]


def _best_solve(
    model: KinematicModel, q: FloatArray, goal: _Goal, starts: list[FloatArray]
) -> FloatArray:
    """:func:`_solve` from ``q`` and from each of ``starts`` (angles of the chain's actuated
    joints), the best kept; then each joint put back to its value in ``q`` where that costs less
    than ``KEEP_TOLERANCE`` (a wrist left twisted by a start is untwisted)."""
    actuated = _actuated(model, goal.chain)
    rows = [int(model.joint_q_index[i]) for i in actuated]
    candidates = [_solve(model, q, goal)]
    for angles in starts:
        start = np.array(q, dtype=float)
        start[rows] = angles[: len(rows)]  # a goal's chain may be the first part of the limb's
        candidates.append(_solve(model, start, goal))
    errors = [_error(model, c, goal) for c in candidates]
    best = candidates[int(np.argmin(errors))]
    best_error = min(errors)
    for row in reversed(rows):
        trial = best.copy()
        trial[row] = q[row]
        trial = _solve(model, trial, goal)
        if _error(model, trial, goal) < best_error + KEEP_TOLERANCE:
            best = trial
    return best


def _bend_knees(
    model: KinematicModel,
    frames: Mapping[str, str],
    q: FloatArray,
    ahead: FloatArray,
    notes: list[str],
    moved: set[int],
    knee_ranges: dict[str, tuple[float, float]],
) -> FloatArray:
    """Each leg's knee bent ``KNEE_BEND`` the way that swings the foot backwards (``ahead``: the
    robot's forward, world), within its range, the leg's other joints solved so that
    the foot stays flat and under the hip (its height free): a stance with room to stretch and
    to crouch, away from the straight knee's singularity (and its stop, where the range starts
    at straight). Each knee bent gets, in ``knee_ranges``, the operating range that keeps it
    ``KNEE_STRAIGHT_MARGIN`` bent from straight (its angle before the bend)."""
    pm = model.model
    data = pm.createData()
    names = model.joint_names
    for hip, foot in ((LEFT_HIP, LEFT_FOOT), (RIGHT_HIP, RIGHT_FOOT)):
        chain = _chain(model, frames[hip], frames[foot])
        knee = knee_joint(model, chain) if chain else None
        # every leg joint: those below the pelvis's own joint
        chain = _chain(model, frames["pelvis"], frames[foot])[1:] or chain
        if knee is None or pm.names[knee] not in names:
            continue
        i = names.index(pm.names[knee])
        low, high = float(model.limits.lower[i]), float(model.limits.upper[i])
        pin.framesForwardKinematics(pm, data, q)
        fid = model.frame_id(frames[foot])
        target = np.array(data.oMf[fid].translation)
        rotation = np.array(data.oMf[fid].rotation)
        # the way that swings the foot backwards (a knee's way)
        trial = np.array(q, dtype=float)
        trial[model.joint_q_index[i]] += KNEE_BEND
        pin.framesForwardKinematics(pm, data, trial)
        back = float((data.oMf[fid].translation - target) @ ahead) < 0.0
        bend = q[model.joint_q_index[i]] + (KNEE_BEND if back else -KNEE_BEND)
        angle = float(np.clip(bend, low + LIMIT_MARGIN, high - LIMIT_MARGIN))
        bent = np.array(q, dtype=float)
        bent[model.joint_q_index[i]] = angle
        rest = [j for j in chain if j != knee]
        bent = _solve(model, bent, _Goal(rest, fid, target, rotation), free_height=True)
        pin.framesForwardKinematics(pm, data, bent)
        tilt = float(np.linalg.norm(pin.log3(rotation @ data.oMf[fid].rotation.T)))
        shift = float(np.linalg.norm((data.oMf[fid].translation - target)[:2]))
        if tilt > 1e-3 or shift > 1e-3:
            notes.append(
                f"{foot.replace('_foot', ' leg')}: knee {pm.names[knee]} left as it was (bent, "
                f"the foot would tilt {tilt:.3f} rad and move {shift * 1e3:.1f} mm)"
            )
            continue
        straight = float(q[model.joint_q_index[i]])
        q = bent
        moved.update(chain)
        notes.append(
            f"{foot.replace('_foot', ' leg')}: knee {pm.names[knee]} bent {angle:+.2f} rad, the "
            "foot kept flat under the hip"
        )
        if back and straight + KNEE_STRAIGHT_MARGIN < min(angle, high):
            knee_ranges[str(pm.names[knee])] = (max(low, straight + KNEE_STRAIGHT_MARGIN), high)
        elif not back and straight - KNEE_STRAIGHT_MARGIN > max(angle, low):
            knee_ranges[str(pm.names[knee])] = (low, min(high, straight - KNEE_STRAIGHT_MARGIN))
    return q


def _arms_off_their_stops(
    model: KinematicModel,
    frames: Mapping[str, str],
    q: FloatArray,
    notes: list[str],
    moved: set[int],
) -> FloatArray:
    """Each arm joint closer than ``STOP_MARGIN`` to a stop in ``q`` moved that far inside its
    range (to its middle where the range is narrower): the posture task pulls towards the
    reference, and a reference at a stop (iCub's straight elbows, at their lower limit) holds the
    arm there, against the hand task, at the straight elbow's singularity."""
    q = np.array(q, dtype=float)
    for top, end in ((LEFT_SHOULDER, LEFT_HAND), (RIGHT_SHOULDER, RIGHT_HAND)):
        if top not in frames or end not in frames:
            continue
        chain = _chain(model, frames[top], frames[end])
        shifted = []
        for i in _actuated(model, chain):
            low, high = float(model.limits.lower[i]), float(model.limits.upper[i])
            row = int(model.joint_q_index[i])
            inside = (
                float(np.clip(q[row], low + STOP_MARGIN, high - STOP_MARGIN))
                if high - low > 2.0 * STOP_MARGIN
                else 0.5 * (low + high)
            )
            if abs(inside - q[row]) > 1e-9:
                q[row] = inside
                shifted.append(f"{model.joint_names[i]} {inside:+.2f}")
        if shifted:
            moved.update(chain)
            notes.append(
                f"{end.replace('_hand', ' arm')}: joints at a stop moved {STOP_MARGIN:.2f} rad "
                f"inside their ranges ({', '.join(shifted)})"
            )
    return q


def _bend_elbows(
    model: KinematicModel,
    frames: Mapping[str, str],
    q: FloatArray,
    upper_arms: Mapping[str, tuple[int, int]],
    notes: list[str],
    moved: set[int],
) -> tuple[FloatArray, dict[str, tuple[float, float]]]:
    """Each elbow bent at least ``ELBOW_BEND`` from straight on the reference's side (straight:
    the elbow angle, others as in ``q``, at which the forearm, elbow -> wrist, is most nearly in
    line with the upper arm), and its operating range on that side, ``ELBOW_STRAIGHT_MARGIN``
    short of straight. An elbow whose straight angle lies further outside its range than the
    margin is left as it is. Returns the configuration and the ranges."""
    pm = model.model
    data = pm.createData()
    names = model.joint_names
    q = np.array(q, dtype=float)
    out: dict[str, tuple[float, float]] = {}
    for hand, (shoulder, elbow) in upper_arms.items():
        name = str(pm.names[elbow])
        if hand not in frames or name not in names:
            continue
        i = names.index(name)
        low, high = float(model.limits.lower[i]), float(model.limits.upper[i])
        row = int(model.joint_q_index[i])
        hand_id = model.frame_id(frames[hand])
        chain = [int(j) for j in pm.supports[int(pm.frames[hand_id].parentJoint)]]
        angles = np.linspace(
            low - ELBOW_STRAIGHT_MARGIN, high + ELBOW_STRAIGHT_MARGIN, ELBOW_SAMPLES
        )
        bends = []
        for angle in angles:
            trial = np.array(q, dtype=float)
            trial[row] = angle
            pin.framesForwardKinematics(pm, data, trial)
            at_elbow = np.asarray(data.oMi[elbow].translation)
            upper = at_elbow - np.asarray(data.oMi[shoulder].translation)
            fore = _forearm_end(pm, data, chain, elbow, hand_id)[1] - at_elbow
            cosine = float(upper @ fore) / max(
                float(np.linalg.norm(upper) * np.linalg.norm(fore)), 1e-12
            )
            bends.append(np.arccos(np.clip(cosine, -1.0, 1.0)))
        best = int(np.argmin(bends))
        if best in (0, ELBOW_SAMPLES - 1):  # straight is further outside the range
            continue
        straight = float(angles[best])
        side = 1.0 if float(q[row]) >= straight else -1.0
        if side * (float(q[row]) - straight) < ELBOW_BEND:
            bent = float(
                np.clip(straight + side * ELBOW_BEND, low + LIMIT_MARGIN, high - LIMIT_MARGIN)
            )
            if abs(bent - float(q[row])) > 1e-3:
                q[row] = bent
                moved.add(elbow)
                notes.append(
                    f"{hand.replace('_hand', ' arm')}: elbow {name} bent to {bent:+.2f} rad"
                )
        kept = (
            (max(low, straight + ELBOW_STRAIGHT_MARGIN), high)
            if side > 0.0
            else (low, min(high, straight - ELBOW_STRAIGHT_MARGIN))
        )
        if kept != (low, high) and kept[0] < float(q[row]) < kept[1]:
            out[name] = kept
    return q, out


def _reach(data: pin.Data, frame: int, start: FloatArray) -> tuple[float, float]:
    """Distance [m] from ``start`` to ``frame`` and its angle from straight down [deg]."""
    reach = np.asarray(data.oMf[frame].translation) - start
    distance = float(np.linalg.norm(reach))
    cosine = float(np.clip(-reach[2] / max(distance, 1e-9), -1.0, 1.0))
    return distance, float(np.degrees(np.arccos(cosine)))


def find_reference_pose(
    model: KinematicModel, frames: Mapping[str, str], forward: FloatArray | None = None
) -> ReferencePose:
    """The joint angles of a natural stance where the neutral one is not (module docstring).

    Args:
        model: the robot model (neutral configuration: root at the origin, upright).
        frames: semantic body -> frame (feet, hips; hands and shoulders where the robot has arms).
        forward: (3,) the robot's forward in the pelvis frame (None: the pelvis frame's x axis).

    Returns:
        The angles of the joints moved (empty when every limb was natural) and a note per limb.
    """
    pm = model.model
    q = model.neutral_configuration()
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, q)
    pelvis_rotation = np.asarray(data.oMf[model.frame_id(frames["pelvis"])].rotation)
    ahead = pelvis_rotation @ (np.array([1.0, 0.0, 0.0]) if forward is None else forward)
    ahead[2] = 0.0
    ahead = ahead / np.linalg.norm(ahead)
    left = np.cross([0.0, 0.0, 1.0], ahead)
    notes = []
    moved: set[int] = set()
    upper_arms = (
        upper_arm_joints(model, dict(frames), q)
        if all(h in frames for h in (LEFT_HAND, RIGHT_HAND))
        else {}
    )
    arm_starts: tuple[list[int], list[FloatArray]] | None = None  # the left arm's chain, starts
    limbs = [
        (LEFT_SHOULDER, LEFT_HAND, 1.0, "arm"),
        (RIGHT_SHOULDER, RIGHT_HAND, -1.0, "arm"),
        (LEFT_HIP, LEFT_FOOT, 1.0, "leg"),
        (RIGHT_HIP, RIGHT_FOOT, -1.0, "leg"),
    ]
    for top, end, side, kind in limbs:
        if top not in frames or end not in frames:
            continue
        chain = _chain(model, frames[top], frames[end])
        if not chain:
            continue
        pin.framesForwardKinematics(pm, data, q)
        fid = model.frame_id(frames[end])
        start = np.asarray(data.oMi[chain[0]].translation)
        length = _chain_length(model, data, chain, fid)
        before = _reach(data, fid, start)
        upper_arm = upper_arms.get(end) if kind == "arm" else None
        backwards = False  # a neutral elbow bent, but not forwards
        if kind == "arm":
            direction = np.cos(ARM_OUTWARD) * np.array([0.0, 0.0, -1.0])
            direction = direction + side * np.sin(ARM_OUTWARD) * left
            goals = [_Goal(chain, fid, start + 2.0 * length * direction, None)]
            if upper_arm is not None:
                goals = [
                    _bent_arm_goal(pm, data, chain, fid, upper_arm, direction, ahead, sign)
                    for sign in (1.0, -1.0)
                ]
                bend, forwards = _forearm_bend(pm, data, chain, upper_arm, fid, ahead)
                backwards = bend > BENT and forwards < FORWARD_SHARE
        else:
            offset = np.asarray(data.oMf[fid].translation) - start
            target = start + np.array([offset[0], offset[1], -2.0 * length])
            goals = [_Goal(chain, fid, target, np.asarray(data.oMf[fid].rotation).copy())]
        starts: list[FloatArray] = []
        if kind == "arm":  # the right arm from the mirror images of the left's starts
            mirrored = None
            if arm_starts is not None:
                mirrored = _mirrored_starts(model, (arm_starts[0], chain), arm_starts[1], left)
            starts = mirrored if mirrored is not None else _random_starts(model, chain)
            arm_starts = (chain, starts)
        solved = [(_best_solve(model, q, goal, starts), goal) for goal in goals]
        found = min(solved, key=lambda pair: _error(model, *pair))[0]
        pin.framesForwardKinematics(pm, data, found)
        after = _reach(data, fid, start)
        label = f"{end.replace('_hand', ' arm').replace('_foot', ' leg')}"
        longer = after[0] > (1.0 + LONGER) * before[0]
        lower = kind == "arm" and after[1] < before[1] - LOWER
        shown = f"{before[0]:.3f} m, {before[1]:.0f}° from straight down"
        if backwards:
            shown += ", the elbow bent but not forwards"
        if not (longer or lower or backwards):
            notes.append(f"{label}: natural in the neutral pose ({shown})")
            pin.framesForwardKinematics(pm, data, q)
            continue
        q = found
        moved.update(chain)
        notes.append(
            f"{label}: not natural in the neutral pose ({shown}); found "
            f"{after[0]:.3f} m, {after[1]:.0f}° from straight down, within the limits"
        )
    q = _arms_off_their_stops(model, frames, q, notes, moved)
    q, elbow_ranges = _bend_elbows(model, frames, q, upper_arms, notes, moved)
    knee_ranges: dict[str, tuple[float, float]] = {}
    q = _bend_knees(model, frames, q, ahead, notes, moved, knee_ranges)
    names = model.joint_names
    pose = {
        str(pm.names[j]): float(q[model.joint_q_index[names.index(pm.names[j])]])
        for j in sorted(moved)
        if pm.names[j] in names
    }
    return ReferencePose(
        pose=pose, notes=tuple(notes), knee_ranges=knee_ranges, elbow_ranges=elbow_ranges
    )
