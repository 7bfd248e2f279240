"""Segment directions: the performer's limb directions as targets of the robot's same segments.

A segment (``retarget.quality.segments``: thigh hip -> knee, shin knee -> ankle, upper arm
shoulder -> elbow, forearm elbow -> wrist, per side) has a unit direction in the world; the robot's
same segment follows it (``retarget.ik.tasks.SegmentDirectionTask``). Directions are scale-free,
so no robot-specific offset is needed; the targets live in the performer's world like every other
target (the pelvis target carries the performer's heading).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget.mocap.motion import Motion
from retarget.quality.segments import LIMB_SEGMENTS, SIDES, performer_points

FloatArray = npt.NDArray[np.float64]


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
