"""Segment directions: the performer's limb directions as targets of the robot's same segments.

A segment (``retarget.quality.segments``: thigh hip -> knee, shin knee -> ankle, upper arm
shoulder -> elbow, forearm elbow -> wrist, per side) has a unit direction in the world; the robot's
same segment follows it (``retarget.ik.tasks.SegmentDirectionTask``). Directions are scale-free,
so no robot-specific offset is needed; the targets live in the performer's world like every other
target (the pelvis target carries the performer's heading). The legs' targets may be turned
towards the directions that join the robot's own hip and ankle targets
(:func:`reachable_leg_directions`, ``[weights] leg_reach``): with the feet on their level-1
targets the performer's directions, at the robot's proportions, pull the pelvis off its target.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.body import FEET, PELVIS, BodyTargets
from retarget.mocap.motion import Motion
from retarget.quality.segments import LIMB_SEGMENTS, SIDES, performer_points, robot_points
from retarget.robot.loading import Robot

FloatArray = npt.NDArray[np.float64]

#: Weight of an arm segment's direction task (upper arm, forearm; ``[weights] segments``): 1 rad
#: of a limb's direction weighs like ``sqrt(weight)`` metres of hand error. Chosen by
#: benchmarks/fidelity_sweep.py over the shipped clips (benchmarks/results/fidelity_sweep.md);
#: LAFAN1 -> G1 / JVRC-1 pose mean, p95, unlike, worse hand's mean error: 0.03: 7.8 / 18.1 / 18 %,
#: 21 mm and 9.0 / 22.7 / 8 %, 23 mm; 0.1: 8.6 / 18.9 / 14 %, 32 mm and 7.4 / 18.0 / 6 %, 36 mm;
#: 0.3: 5.9 / 13.1 / 3 %, 33 mm and 6.1 / 15.3 / 3 %, 47 mm (every run 0 violations, 0
#: fallbacks). H1 takes 0.1 (its settings).
DEFAULT_SEGMENT_WEIGHT: Final = 0.3
#: Weight of a leg segment's direction task (thigh, shin; ``[weights] leg_segments``). The legs'
#: directions do not trade against the hands, and they hold the pelvis near its target: with the
#: feet on their level-1 targets, thigh and shin directions fix the knee's bend and swivel, which
#: the pelvis and posture tasks leave to the IK (LAFAN1 -> G1 with every segment at 0: pelvis
#: 119 mm mean off its target, pose 30.9 deg mean). LAFAN1 -> G1 / JVRC-1 pose mean / p95 /
#: unlike, worse hand [mm] (``benchmarks/fidelity_sweep.py --key leg_segments``,
#: benchmarks/results/fidelity_sweep_leg_segments.md): 0.3 (the arms' weight, as before):
#: 6.1 / 12.4 / 2.6 %, 33 and 6.4 / 16.1 / 4.5 %, 47; 1: 5.4 / 11.2 / 1.4 %, 34 and
#: 6.0 / 15.7 / 3.9 %, 50; 3: 5.3 / 11.8 / 2.5 %, 41 (a level-1 fallback) and 5.7 / 14.6 / 3.0 %,
#: 53. Over the 51 runs of benchmarks/quality.py, 1 against 0.3: 46 instead of 44 runs within
#: mean 12 deg and unlike 5 %, no violation or fallback: the shipped robots set 1 in their
#: settings. The default stays 0.3: at 1, with the two-leg dampers that part a pair at a bounded
#: pace, Unitree H1-2 given as a bare URDF fell back on the Bandai walk's first two frames (its
#: right foot 2.2 rad off, 770 mm; benchmarks/robots.py: 17 -> 15 of 20 runs), which 0.3 does not.
DEFAULT_LEG_SEGMENT_WEIGHT: Final = 0.3
#: Limbs whose segment directions weigh ``leg_segments``.
LEG_LIMBS: Final = frozenset({"thigh", "shin"})
#: Share of the reachable leg directions in the legs' direction targets (``[weights] leg_reach``,
#: :func:`target_directions`) [-]. 0 (the performer's alone) for a bare URDF: G1 sets 0.5
#: (benchmarks/fidelity_sweep.py --key leg_reach: LAFAN1 hip path 1.36 -> 1.29x, pelvis 49 -> 40
#: mm, unlike 1.5 -> 1.8 %; benchmarks/results/fid.md) and JVRC-1 0.5 (LAFAN1 1.36 -> 1.28x,
#: pelvis 58 -> 43 mm, unlike 2.6 %; benchmarks/results/fid8.md; in session 6, at 0.5 with
#: leg_segments 3, it skated 0.97 -> 1.34 mm/s on LAFAN1, over its 1 mm/s);
#: H1 at 0.5 took its pelvis closer (CMU 131_01 107 -> 87 mm) but its pose further (unlike 17.7
#: -> 19.9 %). Not measured on bare URDFs.
DEFAULT_LEG_REACH: Final = 0.0
#: Where the performer's leg is straight, the robot's knee bends forward: the performer's knee
#: offset from its hip-ankle line gets this share of the thigh's length along the pelvis's forward
#: axis before it picks the bend plane [-].
STRAIGHT_KNEE_BIAS: Final = 0.02


def segment_weight(weights: Mapping[str, float], name: str) -> float:
    """Weight of the direction task of segment ``name`` (``"<side>_<limb>"``) from a robot's
    ``[weights]``: ``leg_segments`` for thighs and shins, ``segments`` for the arms [-]."""
    limb = name.split("_", 1)[1] if "_" in name else name
    if limb in LEG_LIMBS:
        return float(weights.get("leg_segments", DEFAULT_LEG_SEGMENT_WEIGHT))
    return float(weights.get("segments", DEFAULT_SEGMENT_WEIGHT))


def segment_directions(
    motion: Motion, limbs: tuple[str, ...] = tuple(LIMB_SEGMENTS)
) -> dict[str, FloatArray]:
    """``"<side>_<limb>"`` -> (N, 3) unit world direction of the performer's segment per frame.

    Args:
        motion: the performer's motion (world joint positions [m]).
        limbs: which limb segments (keys of ``LIMB_SEGMENTS``).
    """
    points = performer_points(motion)
    positions = motion.world_positions
    out: dict[str, FloatArray] = {}
    for limb in limbs:
        upper, lower = LIMB_SEGMENTS[limb]
        for side in SIDES:
            vector = (
                positions[:, points[f"{side}_{lower}"]] - positions[:, points[f"{side}_{upper}"]]
            )
            length = np.linalg.norm(vector, axis=1, keepdims=True)
            out[f"{side}_{limb}"] = vector / np.maximum(length, 1e-9)
    return out


@dataclass(frozen=True)
class LegGeometry:
    """One robot leg as two straight segments, measured in its reference pose.

    Attributes:
        hip: (3,) the hip point (``retarget.quality.segments.robot_points``) in the pelvis frame [m].
        ankle: (3,) the ankle point in the foot frame [m].
        forward: (3,) unit forward direction (world +X in the reference pose) in the pelvis frame:
            where the knee bends when the performer's leg is straight.
        thigh: hip -> knee distance [m].
        shin: knee -> ankle distance [m].
    """

    hip: FloatArray
    ankle: FloatArray
    forward: FloatArray
    thigh: float
    shin: float


def leg_geometry(robot: Robot) -> dict[str, LegGeometry]:
    """``side`` -> the robot's ``LegGeometry`` for each side whose leg points and frames it has."""
    points = robot_points(robot)
    model = robot.model
    model.update_placements(np.asarray(robot.reference_configuration, dtype=float))
    if PELVIS not in robot.frames:
        return {}
    pelvis = model.frame_pose(model.frame_id(robot.frames[PELVIS]))
    out: dict[str, LegGeometry] = {}
    for side, foot_name in zip(SIDES, FEET, strict=True):
        names = [f"{side}_{p}" for p in ("hip", "knee", "ankle")]
        if foot_name not in robot.frames or any(n not in points for n in names):
            continue
        hip, knee, ankle = (
            np.array(model.frame_pose(model.frame_id(points[n].frame)).translation) for n in names
        )
        foot = model.frame_pose(model.frame_id(robot.frames[foot_name]))
        out[side] = LegGeometry(
            hip=pelvis.rotation.T @ (hip - pelvis.translation),
            ankle=foot.rotation.T @ (ankle - foot.translation),
            forward=pelvis.rotation.T @ np.array([1.0, 0.0, 0.0]),
            thigh=float(np.linalg.norm(knee - hip)),
            shin=float(np.linalg.norm(ankle - knee)),
        )
    return out


def reachable_leg_directions(
    targets: BodyTargets, legs: Mapping[str, LegGeometry], motion: Motion
) -> dict[str, FloatArray]:
    """Thigh and shin directions of the robot's leg between its hip and ankle targets.

    The performer's own directions (:func:`segment_directions`) put the robot's knee and ankle
    where the robot's thigh and shin lengths take them, not on the foot target: with the feet on
    their level-1 targets the two disagree by the proportions (and a locked foot against the
    performer's sliding one), and the pelvis, at level 2 with the directions, gives way to them.
    Here the hip point follows the pelvis target, the ankle point the foot target, and the knee is
    placed where the robot's two segment lengths meet, on the side of the hip-ankle line where the
    performer's knee is (its bend plane, so the swivel follows the performer); a leg the targets
    stretch beyond its length points straight at the ankle target.

    Args:
        targets: the robot's body targets (pelvis and foot positions and rotations per frame).
        legs: side -> the robot's ``LegGeometry`` (:func:`leg_geometry`).
        motion: the performer's motion (its knee's side of the hip-ankle line).

    Returns:
        ``"<side>_thigh"`` / ``"<side>_shin"`` -> (N, 3) unit world directions, for each side in
        ``legs`` whose foot and the pelvis have targets.
    """
    if PELVIS not in targets.positions:
        return {}
    points = performer_points(motion)
    positions = motion.world_positions
    pelvis_p = targets.positions[PELVIS]
    pelvis_r = targets.rotations[PELVIS]
    out: dict[str, FloatArray] = {}
    for side, foot_name in zip(SIDES, FEET, strict=True):
        leg = legs.get(side)
        if leg is None or foot_name not in targets.positions:
            continue
        hip = pelvis_p + pelvis_r @ leg.hip
        ankle = targets.positions[foot_name] + targets.rotations[foot_name] @ leg.ankle
        span = ankle - hip
        distance = np.maximum(np.linalg.norm(span, axis=1), 1e-9)
        axis = span / distance[:, None]
        # the performer's knee off its own hip-ankle line, and a little forward for a straight leg
        p_hip, p_knee, p_ankle = (
            positions[:, points[f"{side}_{p}"]] for p in ("hip", "knee", "ankle")
        )
        p_axis = p_ankle - p_hip
        p_axis /= np.maximum(np.linalg.norm(p_axis, axis=1, keepdims=True), 1e-9)
        offset = p_knee - p_hip
        bend = offset - np.sum(offset * p_axis, axis=1, keepdims=True) * p_axis
        scale = np.linalg.norm(offset, axis=1, keepdims=True)
        bend = bend + STRAIGHT_KNEE_BIAS * scale * (pelvis_r @ leg.forward)
        bend -= np.sum(bend * axis, axis=1, keepdims=True) * axis
        bend /= np.maximum(np.linalg.norm(bend, axis=1, keepdims=True), 1e-9)
        # the knee where the two lengths meet (law of cosines), clamped to a straight leg
        reach = np.clip(distance, abs(leg.thigh - leg.shin) + 1e-9, leg.thigh + leg.shin)
        along = (reach**2 + leg.thigh**2 - leg.shin**2) / (2.0 * reach)
        across = np.sqrt(np.maximum(leg.thigh**2 - along**2, 0.0))
        knee = hip + along[:, None] * axis + across[:, None] * bend
        thigh = knee - hip
        shin = ankle - knee
        out[f"{side}_thigh"] = thigh / np.maximum(
            np.linalg.norm(thigh, axis=1, keepdims=True), 1e-9
        )
        out[f"{side}_shin"] = shin / np.maximum(np.linalg.norm(shin, axis=1, keepdims=True), 1e-9)
    return out


def target_directions(motion: Motion, targets: BodyTargets, robot: Robot) -> dict[str, FloatArray]:
    """Every segment's direction target: the arms' the performer's (:func:`segment_directions`);
    the legs' the performer's turned towards those between the robot's hip and ankle targets
    (:func:`reachable_leg_directions`) by the share ``[weights] leg_reach`` (default
    :data:`DEFAULT_LEG_REACH`; 0: the performer's, 1: the reachable ones)."""
    directions = segment_directions(motion)
    share = float(robot.settings.weights.get("leg_reach", DEFAULT_LEG_REACH))
    if share <= 0.0:
        return directions
    for name, reach in reachable_leg_directions(targets, leg_geometry(robot), motion).items():
        mixed = (1.0 - share) * directions[name] + share * reach
        directions[name] = mixed / np.maximum(np.linalg.norm(mixed, axis=1, keepdims=True), 1e-9)
    return directions
