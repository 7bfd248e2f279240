"""A part of a clip (``--start``/``--end``) maps like the same frames of the whole clip."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget import body
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, whole_clip
from retarget.robot import body_dimensions, load_robot

CMU_01_01 = Path(__file__).resolve().parents[2] / "data" / "cmu" / "fairmotion" / "01_01.bvh"


def test_a_part_is_calibrated_on_thewhole_clip() -> None:
    dims = body_dimensions(load_robot("jvrc1"))
    whole = load_motion(CMU_01_01)
    part = load_motion(CMU_01_01, end=600)
    found = whole_clip(part, RunOptions())
    assert found is not None and found.frame_count == whole.frame_count
    assert whole_clip(whole, RunOptions()) is None  # a whole clip is its own
    own = compute_targets(part, dims)
    shared = compute_targets(part, dims, calibration_motion=found)
    reference = compute_targets(whole, dims)
    # the torso target is the performer's torso with the calibration's offset: the same frames,
    # the same targets when the calibration is the whole clip's
    assert np.allclose(
        shared.rotations[body.TORSO], reference.rotations[body.TORSO][: part.frame_count], atol=1e-9
    )
    # calibrated on itself, frames 0-600 use their only standing moment, the torso leaning ~9°
    cos = (
        np.einsum(
            "nij,nij->n",
            own.rotations[body.TORSO],
            reference.rotations[body.TORSO][: part.frame_count],
        )
        - 1
    ) / 2
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() > 5.0
