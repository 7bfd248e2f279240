"""Feet stay where a flat foot can stand: the ankle roll range bounds how far a leg leans sideways."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


@pytest.mark.parametrize("robot, degrees", [("jvrc1", 35.0), ("g1", 15.0), ("h1", 0.0)])
def test_ankle_roll_range_is_measured_from_the_urdf(robot: str, degrees: float) -> None:
    dims = body_dimensions(load_robot(robot))
    assert dims.ankle_roll_range is not None
    assert np.degrees(dims.ankle_roll_range) == pytest.approx(degrees, abs=0.01)


@pytest.mark.parametrize("robot", ["g1", "h1"])
def test_feet_are_kept_within_the_lateral_reach(robot: str) -> None:
    # LAFAN1 frames 1100-1200 hold a stance wider than G1's ankles (±15°) allow
    motion = load_motion(LAFAN, start=1100, end=1200)
    dims = body_dimensions(load_robot(robot))
    targets = compute_targets(motion, dims)
    hips = dims.rest_transforms
    hip_half = 0.5 * np.linalg.norm(hips["left_hip"][:2, 3] - hips["right_hip"][:2, 3])
    assert dims.ankle_roll_range is not None
    reach = hip_half + dims.leg_length * np.sin(dims.ankle_roll_range)
    spread = np.linalg.norm(
        targets.positions["left_foot"][:, :2] - targets.positions["right_foot"][:, :2], axis=1
    )
    performer = np.linalg.norm(
        motion.positions("left_foot")[:, :2] - motion.positions("right_foot")[:, :2], axis=1
    )
    assert performer.max() * targets.leg_scale > 2 * reach  # the performer's stance is wider
    # sideways the feet are within twice the reach; fore-aft spread is not bounded by the ankle roll
    heading = targets.rotations["pelvis"][:, :2, 1]
    heading /= np.linalg.norm(heading, axis=1, keepdims=True)
    lateral = np.einsum(
        "ij,ij->i",
        targets.positions["left_foot"][:, :2] - targets.positions["right_foot"][:, :2],
        heading,
    )
    # (locked feet keep their place while the pelvis turns: a few cm of slack)
    assert np.abs(lateral).max() <= 2 * reach + 0.08
    assert spread.max() > 0.0
