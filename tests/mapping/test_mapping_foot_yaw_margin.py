"""Feet standing together keep their relative yaw ``foot_yaw_margin`` inside the hip yaw range.

With the margin the robot stands turned away from a performer who turns further than its hip yaw
joints allow, the largest class of unlike samples on JVRC-1 and H1 (``benchmarks/unlike_classes.py``);
at 0 the feet use the whole range.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from retarget import body
from retarget.mapping.settings import MappingSettings, robot_mapping_settings
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot
from retarget.robot.loading import body_dimensions

LAFAN1 = Path(__file__).resolve().parents[2] / "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"


def _relative_yaws(settings: MappingSettings) -> tuple[np.ndarray, tuple[float, float]]:
    """Left foot yaw minus right [rad] on the double-support frames of LAFAN1's first 1200
    frames on JVRC-1, and the robot's range for it."""
    dims = body_dimensions(load_run_robot(RunOptions(robot="jvrc1")))
    assert dims.foot_yaw_range is not None
    targets = compute_targets(load_motion(LAFAN1, end=1200), dims, settings=settings)
    both = targets.contacts[body.LEFT_FOOT] & targets.contacts[body.RIGHT_FOOT]
    yaws = []
    for foot in (body.LEFT_FOOT, body.RIGHT_FOOT):
        turn = targets.rotations[foot][both] @ dims.rest_transforms[foot][:3, :3].T
        yaws.append(np.arctan2(turn[:, 1, 0], turn[:, 0, 0]))
    return np.angle(np.exp(1j * (yaws[0] - yaws[1]))), dims.foot_yaw_range


def test_standing_feet_turn_as_far_as_the_margin_lets_them() -> None:
    default = MappingSettings()
    relative, (low, high) = _relative_yaws(dataclasses.replace(default, foot_yaw_margin=0.0))
    assert relative.min() >= low - 1e-9 and relative.max() <= high + 1e-9
    # the performer turns further: the feet reach an end of the range, not 10 deg inside it
    margin = float(np.radians(10.0))
    held, _ = _relative_yaws(dataclasses.replace(default, foot_yaw_margin=margin))
    assert held.min() >= low + margin - 1e-9 and held.max() <= high - margin + 1e-9
    assert relative.min() < low + margin - 0.05 or relative.max() > high - margin + 0.05


def test_a_robots_weights_set_its_foot_yaw_margin() -> None:
    # [weights] foot_yaw_margin [rad] overrides the default (JVRC-1 ships 5 deg)
    assert robot_mapping_settings({"foot_yaw_margin": 0.05}).foot_yaw_margin == 0.05
    default = MappingSettings().foot_yaw_margin
    assert robot_mapping_settings({"pelvis": 1.0}).foot_yaw_margin == default
    robot = load_run_robot(RunOptions(robot="jvrc1"))
    shipped = robot_mapping_settings(robot.settings.weights).foot_yaw_margin
    assert shipped < default - 0.05
    held, (low, high) = _relative_yaws(
        dataclasses.replace(MappingSettings(), foot_yaw_margin=shipped)
    )
    assert held.min() >= low + shipped - 1e-9 and held.max() <= high - shipped + 1e-9
