"""JVRC-1's shipped ``[weights] leg_reach`` holds its pelvis nearer its target than the
performer's leg directions alone.

With the feet on their level-1 targets, the performer's thigh and shin directions at JVRC-1's
proportions put the hip elsewhere than the pelvis target, and the pelvis, at level 2 with them,
gave way (LAFAN1: pelvis 58 mm mean off its target, hip path 1.36x the performer's). Half of each
leg's direction target joining the robot's hip and ankle targets (0.5, as G1) takes it to 43 mm and
1.28x (``benchmarks/fidelity_sweep.py --key leg_reach``, benchmarks/results/fid8.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot, retarget_motion

LAFAN1 = Path(__file__).resolve().parents[2] / "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"


def _pelvis_error(share: float | None) -> float:
    """Mean pelvis position error [m] of LAFAN1's first 600 frames on JVRC-1 (``leg_reach``
    ``share``; None: as shipped)."""
    options = RunOptions(robot="jvrc1")
    robot = load_run_robot(options)
    if share is not None:
        robot.settings.weights["leg_reach"] = share
    result = retarget_motion(load_motion(LAFAN1, end=600), robot, options)
    return float(np.mean(result.trajectory.task_errors["pelvis.position"]))


def test_jvrc1_legs_join_its_hip_and_ankle_targets() -> None:
    assert load_run_robot(RunOptions(robot="jvrc1")).settings.weights["leg_reach"] == 0.5
    assert _pelvis_error(None) < 0.85 * _pelvis_error(0.0)
