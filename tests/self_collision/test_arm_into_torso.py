"""Issue 17 item 2: the self-collision dampers stop an arm driven into the torso.

G1 (the shipped robot, its capsules fitted to the measure's geometry) stands on both feet (level
1); its right hand's soft target travels from the hand straight into the middle of the torso.
The hand follows until the arm's capsules reach the damper's security distance from the body,
then stays there, while every joint stays within its limits and the feet stay where they are.
"""

from __future__ import annotations

import numpy as np
import pytest

from retarget.capsules import leg_joints, leg_pair, robot_capsules, self_collision_dampers
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PositionTask, PostureTask
from retarget.pipeline import RunOptions
from retarget.pipeline.solve import solver_settings
from retarget.robot import load_robot

#: steps of the run, and the source frame period (ε) [s]
STEPS, EPSILON = 120, 1.0 / 30.0
#: how far below the security distance a capsule pair may come: the linearisation error of one
#: step (the arm sliding over the torso turns joints by up to 0.3 rad a step) and the steps on
#: which the dampers give way to level 1; measured: 10.0 mm (capsules 5 mm into each other) [m]
TOLERANCE = 0.011


@pytest.fixture(scope="module")
def g1_run() -> dict[str, object]:
    robot = load_robot("g1")
    model = robot.model
    q = robot.reference_configuration.copy()
    model.update(q)
    feet = []
    for foot in ("left_foot", "right_foot"):
        task = FrameTask(foot, model, robot.frames[foot])
        task.set_target(model.frame_pose(task.frame_id).homogeneous)
        feet.append(task)
    hand = PositionTask("right_hand", model, robot.frames["right_hand"], weight=1.0)
    start = np.asarray(model.frame_pose(hand.frame_id).translation).copy()
    # the goal: the middle of the torso's capsule (inside the body)
    middle = robot_capsules(robot).capsules["torso_link"].segment.mean(axis=0)
    at = model.frame_pose(model.frame_id("torso_link"))
    goal = np.asarray(at.translation + at.rotation @ middle)
    # pelvis and torso held (soft), as the retargeting problem holds them to their targets
    pelvis = FrameTask("pelvis", model, robot.frames["pelvis"], weight=10.0)
    pelvis.set_target(model.frame_pose(pelvis.frame_id).homogeneous)
    torso = FrameTask("torso", model, "torso_link", mask=(False,) * 3 + (True,) * 3, weight=10.0)
    torso.set_target(model.frame_pose(torso.frame_id).homogeneous)
    posture = PostureTask("posture", model, model.joint_positions(q), weight=1e-4)
    legs = leg_joints(robot)
    dampers = [d for d in self_collision_dampers(robot) if not leg_pair(robot, d, legs)]
    settings = solver_settings(RunOptions(robot="g1"), frame_period=EPSILON, output_period=0.02)
    solver = PrioritizedIK(
        model, feet, [hand, pelvis, torso, posture], inequalities=dampers, settings=settings
    )
    clearance, fallbacks, feet_error = [], 0, 0.0
    limits = model.limits
    theta = []
    travel = float(np.linalg.norm(goal - start))
    path = np.linspace(start, goal, STEPS + 1)
    for k in range(STEPS):
        hand.set_target(path[k], path[k + 1])
        res = solver.step(q, EPSILON)
        fallbacks += bool(res.fallback)
        q = model.integrate(q, res.increment)
        model.update(q)
        clearance.append([d.distance(model) - d.security_distance for d in dampers])
        theta.append(model.joint_positions(q))
        for task in feet:
            feet_error = max(
                feet_error,
                float(
                    np.linalg.norm(model.frame_pose(task.frame_id).translation - task.targets()[0])
                ),
            )
    model.update(q)
    return {
        "robot": robot,
        "dampers": dampers,
        "clearance": np.asarray(clearance),
        "fallbacks": fallbacks,
        "feet_error": feet_error,
        "theta": np.asarray(theta),
        "lower": limits.lower,
        "upper": limits.upper,
        "hand_miss": float(np.linalg.norm(model.frame_pose(hand.frame_id).translation - goal)),
        "travel": travel,
    }


def test_arm_stops_at_the_security_distance(g1_run: dict[str, object]) -> None:
    clearance = g1_run["clearance"]
    assert isinstance(clearance, np.ndarray)
    dampers = g1_run["dampers"]
    assert isinstance(dampers, list)
    assert clearance.min() >= -TOLERANCE  # no pair ever closer than d_s (less the tolerance)
    # the arm is stopped by the body: some right-arm pair ends at its security distance ...
    final = clearance[-1]
    stopped = [
        d.name for d, c in zip(dampers, final, strict=True) if c < 0.005 and "right" in d.name
    ]
    assert stopped, "no right-arm pair reached its security distance"
    assert any("torso" in n or "pelvis" in n or "waist" in n for n in stopped), stopped
    # ... and the hand stays well short of its target beyond the torso
    hand_miss, travel = g1_run["hand_miss"], g1_run["travel"]
    assert isinstance(hand_miss, float) and isinstance(travel, float)
    assert hand_miss > 0.3 * travel


def test_run_stays_within_limits_with_level_1_met(g1_run: dict[str, object]) -> None:
    theta, lower, upper = g1_run["theta"], g1_run["lower"], g1_run["upper"]
    assert isinstance(theta, np.ndarray)
    assert (theta >= np.asarray(lower) - 1e-9).all() and (theta <= np.asarray(upper) + 1e-9).all()
    assert g1_run["fallbacks"] == 0
    feet_error = g1_run["feet_error"]
    assert isinstance(feet_error, float) and feet_error < 1e-5  # 0.01 mm


def test_stored_capsules_match_a_fresh_fit() -> None:
    """robots/<name>/capsules.json is what the measure's geometry gives today."""
    from retarget.capsules import fitted_capsules

    robot = load_robot("jvrc1")
    stored, fresh = robot_capsules(robot), fitted_capsules(robot)
    assert stored.pairs == fresh.pairs
    for name, capsule in fresh.capsules.items():
        np.testing.assert_allclose(stored.capsules[name].segment, capsule.segment, atol=2e-6)
        assert stored.capsules[name].radius == pytest.approx(capsule.radius, abs=2e-6)
    assert stored.reference_gaps.keys() == fresh.reference_gaps.keys()
    for pair, gap in fresh.reference_gaps.items():
        assert stored.reference_gaps[pair] == pytest.approx(gap, abs=2e-6)
