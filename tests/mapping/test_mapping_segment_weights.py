"""Leg and arm segment directions weigh apart (``[weights] leg_segments`` / ``segments``), and
the legs' targets lie between the robot's hip and ankle targets (``[weights] leg_reach``).

The legs' directions do not trade against the hands, and they hold the pelvis near its target
(``retarget.mapping.segments.DEFAULT_LEG_SEGMENT_WEIGHT``); the arms' trade against hand position.
``retarget.mapping.segments.reachable_leg_directions``: the robot's thigh and shin, laid along
their targets from the hip point under the pelvis target, end on the ankle point of the foot
target (the performer's own directions, with the robot's proportions, do not: the pelvis gave way
to them), and the knee bends on the performer's side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.body import FEET, PELVIS
from retarget.ik.tasks import SegmentDirectionTask
from retarget.mapping.segments import (
    DEFAULT_LEG_SEGMENT_WEIGHT,
    DEFAULT_SEGMENT_WEIGHT,
    leg_geometry,
    reachable_leg_directions,
    segment_directions,
    segment_weight,
)
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot
from retarget.pipeline.solve import robot_problem
from retarget.pipeline.targets import body_targets
from retarget.quality.segments import SIDES, performer_points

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


@pytest.mark.parametrize("robot_name", ["jvrc1", "g1"])
def test_leg_directions_end_on_the_ankle_target(robot_name: str) -> None:
    options = RunOptions(robot=robot_name)
    robot = load_run_robot(options)
    robot.settings.weights["leg_reach"] = 1.0
    motion = load_motion(WALK, end=120)
    targets = body_targets(motion, robot, options)
    legs = leg_geometry(robot)
    assert set(legs) == set(SIDES)
    points = performer_points(motion)
    positions = motion.world_positions
    for side, foot in zip(SIDES, FEET, strict=True):
        leg = legs[side]
        hip = targets.positions[PELVIS] + targets.rotations[PELVIS] @ leg.hip
        ankle = targets.positions[foot] + targets.rotations[foot] @ leg.ankle
        reached = (
            hip
            + leg.thigh * targets.directions[f"{side}_thigh"]
            + leg.shin * targets.directions[f"{side}_shin"]
        )
        within = np.linalg.norm(ankle - hip, axis=1) < leg.thigh + leg.shin - 1e-6
        assert within.mean() > 0.5  # a walk bends its knees
        assert np.abs(reached - ankle)[within].max() < 1e-6
        # the knee bends the performer's way: both legs' bend normals agree where bent
        robot_normal = np.cross(
            targets.directions[f"{side}_thigh"], targets.directions[f"{side}_shin"]
        )
        p_hip, p_knee, p_ankle = (
            positions[:, points[f"{side}_{p}"]] for p in ("hip", "knee", "ankle")
        )
        performer_normal = np.cross(p_knee - p_hip, p_ankle - p_knee)
        bent = within & (
            np.linalg.norm(performer_normal, axis=1)
            > 1e-3 * np.linalg.norm(p_knee - p_hip, axis=1) ** 2
        )
        agree = np.sum(robot_normal * performer_normal, axis=1)[bent] > 0.0
        assert agree.mean() > 0.95


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_leg_reach_shares_the_legs_targets_and_leaves_the_arms(share: float) -> None:
    options = RunOptions(robot="g1")
    robot = load_run_robot(options)
    robot.settings.weights["leg_reach"] = share
    motion = load_motion(WALK, end=30)
    targets = body_targets(motion, robot, options)
    performer = segment_directions(motion)
    for name in ("left_upper_arm", "right_upper_arm", "left_forearm", "right_forearm"):
        np.testing.assert_array_equal(targets.directions[name], performer[name])
    reach = reachable_leg_directions(targets, leg_geometry(robot), motion)
    for name in ("left_thigh", "right_thigh", "left_shin", "right_shin"):
        mixed = (1.0 - share) * performer[name] + share * reach[name]
        mixed /= np.linalg.norm(mixed, axis=1, keepdims=True)
        np.testing.assert_allclose(targets.directions[name], mixed, atol=1e-12)
        if share > 0.0:  # the robot's proportions differ: the two are not the same
            assert np.abs(reach[name] - performer[name]).max() > 0.05
