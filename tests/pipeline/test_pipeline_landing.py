"""Swing feet land with the orientation they are locked in (``problem.LANDING_*``)."""

from __future__ import annotations

import numpy as np
from pipeline_cases import LAFAN, RUN, WALK, retargeted

from retarget import body
from retarget.body import BodyTargets
from retarget.ik.tasks import OrientationTask
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.problem import (
    CONTACT,
    LANDING,
    LANDING_ORIENTATION_WEIGHT,
    LANDING_TIME,
    MODE_STATES,
    SWING,
    SWING_ORIENTATION_WEIGHT,
    RetargetingProblem,
    build_problem,
)
from retarget.robot import body_dimensions, load_robot


def _walk_problem() -> tuple[BodyTargets, RetargetingProblem]:
    """JVRC-1's problem on the Bandai walk's first 150 frames (no sole dampers)."""
    robot = load_robot("jvrc1")
    targets = compute_targets(load_motion(WALK, end=150), body_dimensions(robot))
    problem = build_problem(
        robot.model,
        robot.frames,
        targets,
        robot.model.joint_positions(robot.reference_configuration),
        robot.settings.weights,
    )
    return targets, problem


def test_swing_steps_just_before_a_contact_weigh_the_foot_orientation_more() -> None:
    targets, problem = _walk_problem()
    assert [MODE_STATES[i] for i in range(4)] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    landing_frames = int(round(LANDING_TIME / targets.frame_period))
    assert landing_frames >= 2
    end = problem.step_frames
    start = end - 1
    landing_steps = 0
    for side, foot in enumerate(body.FEET):
        contact = targets.contacts[foot]
        states = np.array([MODE_STATES[m][side] for m in problem.step_modes])
        on = contact[start] | contact[end]
        np.testing.assert_array_equal(states == CONTACT, on)
        for s in np.flatnonzero(~on):
            ahead = contact[end[s] + 1 : end[s] + 1 + landing_frames].any()
            assert states[s] == (LANDING if ahead else SWING)
            swing_tasks = [
                t
                for t in problem.modes[problem.step_modes[s]].level2
                if isinstance(t, OrientationTask) and t.name == f"{foot}_swing"
            ]
            assert len(swing_tasks) == 1
            expected = LANDING_ORIENTATION_WEIGHT if ahead else SWING_ORIENTATION_WEIGHT
            assert swing_tasks[0].weight == expected
            landing_steps += int(ahead)
    assert landing_steps >= 4


def test_g1_lafan1_feet_neither_skate_nor_sink() -> None:
    """Issue bars on the whole LAFAN1 clip (3945 frames, a few seconds on G1): before the raised
    swing floor and the landing weight, 4.3 mm/s skating and 1.1 mm penetration (swings arriving
    with their orientation off, caught up on the touch-down step within 10 mm of the floor)."""
    result = retargeted(LAFAN, "g1", end=None)
    assert result.report["level1_fallback_steps"] == 0
    assert result.quality.limit_violations == 0
    assert result.quality.foot_skating_mean < 2.0  # mm/s
    assert result.quality.ground_penetration < 1e-3  # m


def test_jvrc1_lafan1_landings_do_not_sink_the_feet() -> None:
    """JVRC-1 on LAFAN1: 2.5 mm penetration before the landing weight (a standing foot sagging while
    the other landed 6-10° off its lock), 1.4 mm after; not yet the issue's 1 mm bar."""
    result = retargeted(LAFAN, "jvrc1", end=None)
    assert result.report["level1_fallback_steps"] == 0
    assert result.quality.ground_penetration < 2e-3  # m
    assert result.quality.foot_skating_mean < 3.0  # mm/s (was 4.8)


def test_g1_run_standing_feet_do_not_drift_inside_long_steps() -> None:
    """The Bandai run on G1: its skating (2.2 mm/s, issue bar 2) was the standing feet drifting a
    few µm per 5 ms row inside 8 cm steps; 4 cm steps keep them on their locks."""
    result = retargeted(RUN, "g1", end=None)
    assert result.report["level1_fallback_steps"] == 0
    assert result.quality.foot_skating_mean < 1.5  # mm/s


def test_h1_lafan1_touch_downs_do_not_sink_the_feet() -> None:
    """H1 on LAFAN1: swings arrive at their touch-downs up to 0.2 rad off their locks (no ankle
    roll, a narrow ankle pitch range) and the touch-down step's correction (up to 0.86 rad) bent
    the step so far that the output rows left the standing foot 14.7 mm below the floor; solved
    as sub-steps (``retarget.pipeline.solve.SPLIT_BEND``) the feet stay above it. The stance
    check's precision (1e-4) took the kick landing's 6 fallback steps away, the lift-off peel
    (``LIFT_OFF_PEEL``) the lunge's last one. Swing feet kept within the hip roll and the knee's
    fold from the pitch joint (``mapping.legs._swing_foot_within_roll``) and the torso target kept to
    H1's torso yaw (``retarget.pipeline.targets.upper_body_within_joints``) took the high kicks'
    fallbacks away (3 steps, feet 10 mm off, 76 mm penetration after the hand tasks moved to the
    forearm ends). Swing soles
    kept 20 mm up (30 mm away from the transitions, ``MappingSettings.swing_clearance``,
    ``swing_lift_clearance``) and the soft swing clearance active on landing steps too brought
    skating (soles moving inside SPEC §5's 5 mm band: short fast swings 10 mm up, a landing foot
    pitched past its target) from 3.79 to 1.93 mm/s, under the issue's 2 mm/s."""
    result = retargeted(LAFAN, "h1", end=None)
    assert result.quality.foot_skating_mean < 2.0  # mm/s
    assert result.quality.ground_penetration < 1e-3  # m
    assert result.report["level1_fallback_steps"] == 0
    assert result.quality.limit_violations == 0
    level1 = [
        float(np.nanmax(errors))
        for name, errors in result.trajectory.task_errors.items()
        if result.trajectory.task_levels[name] == 1
    ]
    assert max(level1) < 1e-4  # m, rad


def test_a_lift_off_step_may_be_solved_again_with_the_lifting_foot_peeling() -> None:
    targets, problem = _walk_problem()
    assert problem.step_peel_modes is not None
    end = problem.step_frames
    start = end - 1
    lifting = [targets.contacts[foot][start] & ~targets.contacts[foot][end] for foot in body.FEET]
    np.testing.assert_array_equal(problem.step_peel_modes >= 0, lifting[0] | lifting[1])
    assert (problem.step_peel_modes >= 0).sum() >= 4
    for s in np.flatnonzero(problem.step_peel_modes >= 0):
        own, peel = MODE_STATES[problem.step_modes[s]], MODE_STATES[problem.step_peel_modes[s]]
        for side in (0, 1):
            assert own[side] == CONTACT if lifting[side][s] else True
            assert peel[side] == (SWING if lifting[side][s] else own[side])
