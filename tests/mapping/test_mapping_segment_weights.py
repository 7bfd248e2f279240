"""Leg and arm segment directions weigh apart (``[weights] leg_segments`` / ``segments``).

The legs' directions do not trade against the hands, and they hold the pelvis near its target
(``retarget.mapping.segments.DEFAULT_LEG_SEGMENT_WEIGHT``); the arms' trade against hand position.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from retarget.ik.tasks import SegmentDirectionTask
from retarget.mapping.segments import (
    DEFAULT_LEG_SEGMENT_WEIGHT,
    DEFAULT_SEGMENT_WEIGHT,
    segment_weight,
)
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot
from retarget.pipeline.solve import robot_problem
from retarget.pipeline.targets import body_targets

WALK = (
    Path(__file__).resolve().parents[2]
    / "data/bandai_namco/dataset-2/dataset-2_walk_normal_001.bvh"
)


def test_legs_and_arms_take_their_own_weights() -> None:
    weights = {"segments": 0.1, "leg_segments": 2.0}
    assert segment_weight(weights, "left_thigh") == 2.0
    assert segment_weight(weights, "right_shin") == 2.0
    assert segment_weight(weights, "left_upper_arm") == 0.1
    assert segment_weight(weights, "right_forearm") == 0.1
    assert segment_weight({}, "left_shin") == DEFAULT_LEG_SEGMENT_WEIGHT
    assert segment_weight({}, "left_forearm") == DEFAULT_SEGMENT_WEIGHT


@pytest.mark.parametrize("leg_weight", [0.0, 2.5])
def test_the_problem_weighs_leg_directions_by_leg_segments(leg_weight: float) -> None:
    options = RunOptions(robot="g1")
    robot = load_run_robot(options)
    robot.settings.weights["leg_segments"] = leg_weight
    robot.settings.weights["segments"] = 0.2
    targets = body_targets(load_motion(WALK, end=12), robot, options)
    tasks = {t.name: t for t in robot_problem(robot, targets).level2}
    directions = {n: t for n, t in tasks.items() if isinstance(t, SegmentDirectionTask)}
    legs = {n for n in directions if n.endswith(("_thigh", "_shin"))}
    assert len(directions) == (8 if leg_weight > 0.0 else 4)
    assert len(legs) == (4 if leg_weight > 0.0 else 0)
    for name, task in directions.items():
        assert task.weight == pytest.approx(leg_weight if name in legs else 0.2)
