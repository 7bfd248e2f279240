"""Shoulders kept on one side of their gimbal singularity, where the other side adds little reach.

A shoulder of two bending joints (G1, H1, JVRC-1: pitch, then roll) points the upper arm the
same way from two configurations, ``(q1, q2)`` and ``(q1 ± π, 2 q2* − q2)``, mirrored about the
middle joint's *singular angle* ``q2*``, where the upper arm lies along the first joint's axis
(arm straight out sideways: there the first joint only twists it). A velocity IK that passes
near ``q2*`` may cross it and follow the arm on the far side; if the arm then comes down in front,
the far side cannot follow (its middle joint is stopped by its limit before ``π − q2``) and the
arm stays out, stuck in a local minimum: measured on LAFAN1 -> G1, the left upper arm 45-68 deg
off the performer's for 1.5 s at a time (source 23.8-25.2 s, 68.9 s, 107.7 s; the shoulder at
pitch 1.88, roll 2.20 against its 2.25 stop, the shoulder roll link against the head), 5 % of
the samples; with the roll kept below ``q2*`` (1.81 rad), pose unlike 7 % -> 2 %.

So where the far side of ``q2*`` (within the joints' ranges) reaches no upper-arm direction
that the reference pose's side misses by more than :data:`MAX_REACH_LOSS`, the middle joint's
operating range stops :data:`SINGULAR_MARGIN` short of ``q2*`` on the reference pose's side: the
arm then passes the sideways direction by turning about it (directions within the margin of the
first joint's axis are the only ones given up). Where the far side is needed (a roll that lifts
the arm overhead because the pitch cannot turn it past its limit), the range is kept whole.
Found from the kinematic tree, not names; a joint the settings' ``[position_limits]`` name is
left as they say.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import HANDS
from retarget.ik.model import JointLimits, KinematicModel

FloatArray = npt.NDArray[np.float64]

#: How far short of the singular angle the middle joint stops [rad].
SINGULAR_MARGIN: Final = 0.1
#: The far side is given up only where it reaches no direction the near side misses by more [rad]:
#: G1 5.8 deg, G1-23 7.1, JVRC-1 8.4, H1 12.8 are (H1, LAFAN1: pose 21.4 -> 19.0 deg mean, unlike
#: 49 -> 36 %; its wave-right-hand, where the raised arm needs the far side, 2.2 -> 5.5 deg, the right
#: hand 30 -> 85 mm off); H1-2 43 and Booster T1 48 deg are not (their
#: arms rise overhead by the roll).
MAX_REACH_LOSS: Final = float(np.radians(20.0))
#: The upper arm passes within this of the first joint's axis somewhere in the middle joint's
#: range for the shoulder to have a singular angle there (G1's axes are not quite orthogonal: its
#: upper arm passes 4.9 deg from the pitch axis) [rad].
SINGULAR_TOLERANCE: Final = float(np.radians(15.0))
#: Two joint axes within this angle are taken as one axis [rad].
PARALLEL: Final = float(np.radians(20.0))
#: The shoulder joint bends the upper arm: its axis further than this from the line to the elbow
#: [rad] (``retarget.quality.segments.BENDING_AXIS_ANGLE``).
BENDING_AXIS: Final = float(np.radians(45.0))
#: A joint nearer the elbow than this share of the upper arm is not the shoulder [-].
AT_JOINT_SHARE: Final = 0.25
#: Angles at which a joint's range is swept to find the elbow [-].
ELBOW_SWEEP: Final = 9
#: Samples of the middle joint's range when finding its singular angle [-].
SWEEP: Final = 721
#: Grid of (first, middle) joint angles on which the reach of each side is compared [-].
GRID: Final = 60


@dataclass(frozen=True)
class ShoulderBranch:
    """The middle joint of one shoulder narrowed to the reference pose's side of its singularity.

    Attributes:
        arm: ``left_hand`` or ``right_hand``.
        first: the first bending joint's name (its axis the one the arm aligns with).
        middle: the middle joint's name.
        singular: the middle joint's singular angle [rad].
        lower, upper: the middle joint's operating range kept [rad].
        reach_loss: the largest angle by which the kept side misses a direction of the far
            side [rad].
    """

    arm: str
    first: str
    middle: str
    singular: float
    lower: float
    upper: float
    reach_loss: float

    def note(self) -> str:
        """One line for ``retarget inspect``."""
        return (
            f"{self.arm}: '{self.middle}' kept within [{self.lower:.3f}, {self.upper:.3f}] rad, "
            f"the reference pose's side of its singular angle {self.singular:.3f} rad (upper arm "
            f"along '{self.first}''s axis; the other side adds at most "
            f"{np.degrees(self.reach_loss):.1f} deg of reach)"
        )


def shoulder_branches(
    model: KinematicModel,
    frames: dict[str, str],
    reference: FloatArray,
    points: dict[str, tuple[int, int]],
    fixed: set[str] | frozenset[str] = frozenset(),
) -> list[ShoulderBranch]:
    """The shoulders to keep on their reference pose's side (module docstring).

    Args:
        model: the robot's kinematic model (its operating limits).
        frames: semantic body -> frame name (the hands').
        reference: (nq,) the standing reference configuration.
        points: ``left_hand`` / ``right_hand`` -> (shoulder joint id, elbow joint id) of that arm's
            upper arm (pinocchio joint ids: the upper arm runs between their origins).
        fixed: joints whose operating range the settings give (left as they are).

    Returns:
        One entry per shoulder narrowed, in ``points`` order.
    """
    pmodel = model.model
    data = pmodel.createData()
    chains = {hand: _support(pmodel, elbow) for hand, (_, elbow) in points.items()}
    out = []
    for hand, (shoulder, elbow) in points.items():
        if hand not in frames:
            continue
        others = set().union(*(set(c) for h, c in chains.items() if h != hand))
        arm = [j for j in chains[hand] if j not in others and j != elbow]
        found = _first_and_middle(pmodel, data, reference, arm, shoulder, elbow)
        if found is None:
            continue
        first, middle = found
        names = str(pmodel.names[first]), str(pmodel.names[middle])
        if names[1] in fixed or names[1] not in model.joint_names:
            continue
        branch = _branch(model, data, reference, hand, first, middle, shoulder, elbow)
        if branch is not None and branch.reach_loss <= MAX_REACH_LOSS:
            out.append(branch)
    return out


def keep_shoulders_on_reference_side(
    model: KinematicModel,
    frames: dict[str, str],
    reference: FloatArray,
    fixed: set[str] | frozenset[str] = frozenset(),
) -> list[ShoulderBranch]:
    """Narrow the operating range of the robot's shoulders' middle joints (module docstring), in
    place on ``model``; the shoulders narrowed.

    Args:
        model: the robot's kinematic model (its operating limits are replaced).
        frames: semantic body -> frame name; a robot without both hands is left as it is.
        reference: (nq,) the standing reference configuration.
        fixed: joints whose operating range the settings give (left as they are).
    """
    if any(hand not in frames for hand in HANDS):
        return []
    points = upper_arm_joints(model, frames, reference)
    branches = shoulder_branches(model, frames, reference, points, fixed=fixed)
    if branches:
        model.with_limits(narrowed_limits(model, branches))
    return branches


def upper_arm_joints(
    model: KinematicModel, frames: dict[str, str], reference: FloatArray
) -> dict[str, tuple[int, int]]:
    """``left_hand`` / ``right_hand`` -> (shoulder joint id, elbow joint id): the upper arm as the
    pose measure finds it (``retarget.quality.segments``, which this package cannot import: it
    imports the robot loader). The arm's chain is the joints to the hand frame the other hand's
    chain does not share; the elbow the chain joint after the first whose sweep over its range most
    changes the distance from the chain's first joint to the hand frame; the shoulder the last
    joint before the elbow that bends the upper arm (its axis further than :data:`PARALLEL` from
    the line to the elbow, at least :data:`AT_JOINT_SHARE` of the way from it), else the first.
    """
    pmodel = model.model
    data = pmodel.createData()
    ends = {hand: model.frame_id(frames[hand]) for hand in HANDS}
    chains = {
        hand: _support(pmodel, int(pmodel.frames[end].parentJoint)) for hand, end in ends.items()
    }
    out: dict[str, tuple[int, int]] = {}
    for hand, chain in chains.items():
        others = set().union(*(set(c) for h, c in chains.items() if h != hand))
        arm = [j for j in chain if j not in others]
        if len(arm) < 2:
            continue
        elbow = max(
            arm[1:], key=lambda j: _reach_span(model, data, reference, arm[0], j, ends[hand])
        )
        pin.computeJointJacobians(pmodel, data, reference)
        origin = np.asarray(data.oMi[elbow].translation)
        before = arm[: arm.index(elbow)]
        reach = float(np.linalg.norm(origin - data.oMi[before[0]].translation))
        shoulder = before[0]
        for joint in reversed(before):
            vector = origin - np.asarray(data.oMi[joint].translation)
            distance = float(np.linalg.norm(vector))
            axis = _axis(data, pmodel, joint)
            if distance < AT_JOINT_SHARE * reach or np.linalg.norm(axis) < 0.5:
                continue
            if np.arccos(min(abs(float(axis @ vector)) / distance, 1.0)) > BENDING_AXIS:
                shoulder = joint
                break
        out[hand] = (shoulder, elbow)
    return out


def _reach_span(
    model: KinematicModel, data: pin.Data, reference: FloatArray, top: int, joint: int, end: int
) -> float:
    """How much sweeping ``joint`` over its range changes the ``top`` joint -> ``end`` frame
    distance [m] (others at ``reference``)."""
    pmodel = model.model
    jm = pmodel.joints[joint]
    if jm.nq != 1:
        return 0.0
    low = max(float(pmodel.lowerPositionLimit[jm.idx_q]), -np.pi)
    high = min(float(pmodel.upperPositionLimit[jm.idx_q]), np.pi)
    lengths = []
    for angle in np.linspace(low, high, ELBOW_SWEEP):
        q = np.array(reference)
        q[jm.idx_q] = angle
        pin.forwardKinematics(pmodel, data, q)
        pin.updateFramePlacements(pmodel, data)
        lengths.append(float(np.linalg.norm(data.oMf[end].translation - data.oMi[top].translation)))
    return max(lengths) - min(lengths)


def narrowed_limits(model: KinematicModel, branches: list[ShoulderBranch]) -> JointLimits:
    """``model``'s operating limits with each branch's middle joint narrowed."""
    lower, upper = model.limits.lower.copy(), model.limits.upper.copy()
    for branch in branches:
        i = model.joint_index(branch.middle)
        lower[i], upper[i] = max(lower[i], branch.lower), min(upper[i], branch.upper)
    return JointLimits(lower=lower, upper=upper, velocity=model.limits.velocity.copy())


def _support(model: pin.Model, joint: int) -> list[int]:
    """Joint ids from the root's child down to ``joint`` (1-DoF joints only)."""
    return [int(j) for j in model.supports[joint] if model.joints[int(j)].nv == 1]


def _axis(data: pin.Data, model: pin.Model, joint: int) -> FloatArray:
    """The world axis of a revolute joint (after ``pin.computeJointJacobians``; zero for a
    prismatic one)."""
    return np.asarray(data.J[3:6, model.joints[joint].idx_v], dtype=float)


def _upper_arm(
    model: pin.Model, data: pin.Data, q: FloatArray, shoulder: int, elbow: int
) -> FloatArray:
    pin.forwardKinematics(model, data, q)
    vector = np.asarray(data.oMi[elbow].translation - data.oMi[shoulder].translation)
    return vector / max(float(np.linalg.norm(vector)), 1e-12)


def _first_and_middle(
    model: pin.Model,
    data: pin.Data,
    reference: FloatArray,
    arm: list[int],
    shoulder: int,
    elbow: int,
) -> tuple[int, int] | None:
    """The arm's first joint that turns the upper arm, and the next one about another axis."""
    u = _upper_arm(model, data, reference, shoulder, elbow)
    pin.computeJointJacobians(model, data, reference)
    bending = []
    for joint in arm:
        axis = _axis(data, model, joint)
        if np.linalg.norm(axis) < 0.5:
            continue
        if np.arccos(min(abs(float(axis @ u)), 1.0)) > PARALLEL:  # not a twist of the upper arm
            bending.append((joint, axis))
    if len(bending) < 2:
        return None
    first, a1 = bending[0]
    for joint, axis in bending[1:]:
        if np.arccos(min(abs(float(axis @ a1)), 1.0)) > PARALLEL:
            return first, joint
    return None


def _branch(
    model: KinematicModel,
    data: pin.Data,
    reference: FloatArray,
    hand: str,
    first: int,
    middle: int,
    shoulder: int,
    elbow: int,
) -> ShoulderBranch | None:
    """The middle joint's range on the reference side of its singular angle, and the reach given
    up there; None where the range holds no singular angle or the whole range is on one side."""
    pmodel = model.model
    i1 = model.joint_index(str(pmodel.names[first]))
    i2 = model.joint_index(str(pmodel.names[middle]))
    q1_index, q2_index = int(model.joint_q_index[i1]), int(model.joint_q_index[i2])
    low1, high1 = float(model.limits.lower[i1]), float(model.limits.upper[i1])
    low2, high2 = float(model.limits.lower[i2]), float(model.limits.upper[i2])
    pin.computeJointJacobians(pmodel, data, reference)
    a1 = _axis(data, pmodel, first)
    angles = np.linspace(low2, high2, SWEEP)
    off = np.empty(SWEEP)
    for k, angle in enumerate(angles):
        q = np.array(reference)
        q[q2_index] = angle
        u = _upper_arm(pmodel, data, q, shoulder, elbow)
        off[k] = np.arccos(min(abs(float(u @ a1)), 1.0))
    # singular angles: local minima of the angle to the first axis within the range, within the
    # tolerance (one at an end of the range leaves no far side)
    minima = [
        k
        for k in range(1, SWEEP - 1)
        if off[k] < SINGULAR_TOLERANCE and off[k] <= off[k - 1] and off[k] <= off[k + 1]
    ]
    rest = float(reference[q2_index])
    below = [float(angles[k]) for k in minima if angles[k] < rest]
    above = [float(angles[k]) for k in minima if angles[k] > rest]
    lower = max(below) + SINGULAR_MARGIN if below else low2
    upper = min(above) - SINGULAR_MARGIN if above else high2
    if not (lower < rest < upper) or (lower <= low2 and upper >= high2):
        return None
    singular = min(above) if above else max(below)
    kept = _directions(
        pmodel,
        data,
        reference,
        q1_index,
        q2_index,
        (low1, high1),
        (lower, upper),
        (shoulder, elbow),
    )
    far_ranges = [(low2, lower)] if lower > low2 else []
    far_ranges += [(upper, high2)] if upper < high2 else []
    loss = 0.0
    for far in far_ranges:
        directions = _directions(
            pmodel, data, reference, q1_index, q2_index, (low1, high1), far, (shoulder, elbow)
        )
        # in blocks of GRID rows: the whole (GRID², GRID²) product would take 100 MB
        nearest = min(
            float((block @ kept.T).max(axis=1).min()) for block in np.array_split(directions, GRID)
        )
        loss = max(loss, float(np.arccos(np.clip(nearest, -1.0, 1.0))))
    return ShoulderBranch(
        arm=hand,
        first=str(pmodel.names[first]),
        middle=str(pmodel.names[middle]),
        singular=singular,
        lower=max(lower, low2),
        upper=min(upper, high2),
        reach_loss=loss,
    )


def _directions(
    model: pin.Model,
    data: pin.Data,
    reference: FloatArray,
    q1_index: int,
    q2_index: int,
    range1: tuple[float, float],
    range2: tuple[float, float],
    arm: tuple[int, int],
) -> FloatArray:
    """(GRID², 3) upper-arm directions over a grid of the two joints' ranges (others at rest)."""
    out = []
    for q1 in np.linspace(*range1, GRID):
        for q2 in np.linspace(*range2, GRID):
            q = np.array(reference)
            q[q1_index], q[q2_index] = q1, q2
            out.append(_upper_arm(model, data, q, *arm))
    return np.asarray(out)


__all__ = [
    "ShoulderBranch",
    "keep_shoulders_on_reference_side",
    "narrowed_limits",
    "shoulder_branches",
    "upper_arm_joints",
]
