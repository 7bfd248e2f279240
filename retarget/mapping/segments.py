"""Segment directions: the performer's limb directions as targets of the robot's same segments.

A segment (``retarget.quality.segments``: thigh hip -> knee, shin knee -> ankle, upper arm
shoulder -> elbow, forearm elbow -> wrist, per side) has a unit direction in the world; the robot's
same segment follows it (``retarget.ik.tasks.SegmentDirectionTask``). Directions are scale-free,
so no robot-specific offset is needed; the targets live in the performer's world like every other
target (the pelvis target carries the performer's heading).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.mocap.motion import Motion
from retarget.quality.segments import LIMB_SEGMENTS, SIDES, performer_points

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
