"""Issue 4's quality bar, measured by FK on the output rows (retarget.quality), per robot."""

from __future__ import annotations

import numpy as np
import pytest
from pipeline_cases import BYE_BYE, CMU_131, LAFAN, RUN, TURN_RIGHT, WALK, retargeted

ALL_ROBOTS = ("jvrc1", "g1", "h1")


def _feet_error(report: dict) -> float:
    errors = report["quality"]["task_errors"]
    return max(v["max"] for k, v in errors.items() if v["level"] == 1 and k.endswith("position"))


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_walk_is_admissible_and_tracks_the_feet(walk_results, robot: str) -> None:
    report = walk_results[robot].report
    q = report["quality"]
    assert q["position_violations"] == 0
    assert q["velocity_violations"] == 0
    assert report["level1_fallback_steps"] == 0
    assert _feet_error(report) <= 1e-4  # ≤ 0.1 mm


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_walk_feet_do_not_skate_or_sink(walk_results, robot: str) -> None:
    q = walk_results[robot].report["quality"]
    assert q["foot_skating_mean"] < 2.0  # mm/s
    assert q["ground_penetration"] < 1e-3  # m


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_derated_limits_slow_the_run_down_without_violations(robot: str) -> None:
    fast = retargeted(RUN, robot, 1.0, end=60)
    slow = retargeted(RUN, robot, 0.2, end=60)
    for result in (fast, slow):
        assert result.report["quality"]["velocity_violations"] == 0
        assert result.report["quality"]["position_violations"] == 0
    assert slow.report["time_dilation"] > 1.0
    assert slow.report["time_dilation"] > 1.5 * fast.report["time_dilation"]


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_derated_walk_is_slowed_where_needed_and_stays_on_the_path(robot: str) -> None:
    slow = retargeted(WALK, robot, 0.2, end=150)
    assert slow.report["quality"]["velocity_violations"] == 0
    assert slow.report["time_dilation"] > 1.0
    assert slow.report["level1_fallback_steps"] == 0
    assert _feet_error(slow.report) <= 1e-4


def test_lafan_turning_and_crouching_section_is_admissible() -> None:
    result = retargeted(LAFAN, "jvrc1", end=300)
    q = result.report["quality"]
    assert q["position_violations"] == 0
    assert q["velocity_violations"] == 0


def test_the_robot_walks_where_the_performer_walks(walk_results) -> None:
    result = walk_results["jvrc1"]
    traj = result.trajectory
    pelvis = result.targets.positions["pelvis"]
    # the base travels the scaled performer's distance, in the same direction
    robot_path = traj.base_positions[-1, :2] - traj.base_positions[0, :2]
    target_path = pelvis[-1, :2] - pelvis[0, :2]
    assert np.linalg.norm(robot_path) > 1.0
    assert np.linalg.norm(robot_path - target_path) < 0.1 * np.linalg.norm(target_path)
    assert WALK.exists()


@pytest.mark.parametrize("robot", ALL_ROBOTS)
def test_run_keeps_level_1_feasible_and_the_feet_exact(robot: str) -> None:
    # Bandai run (flight phases, no standing frame): the feet were once calibrated in the air,
    # the left foot locked ~130° off the running direction (7-8 fallbacks, cm foot errors)
    report = retargeted(RUN, robot, 1.0, end=60).report
    assert report["level1_fallback_steps"] == 0
    assert _feet_error(report) <= 1e-4
    assert report["quality"]["ground_penetration"] < 1e-3


@pytest.mark.parametrize(
    "clip, robot, start, end",
    [
        # turning on the spot: the landing foot 110-150° from the standing one (2 fallbacks)
        (CMU_131, "jvrc1", 300, 420),
        (LAFAN, "jvrc1", 700, 900),
        # a stance wider and more crossed than G1's legs reach (5 fallbacks)
        (LAFAN, "g1", 2000, 2200),
        # a stance leg driven onto its stops needs one move beyond the trust region (1 fallback
        # before level 1 came before the trust region)
        (LAFAN, "g1", 1400, 1560),
    ],
)
def test_feet_standing_together_stand_where_the_robot_can(
    clip, robot: str, start: int, end: int
) -> None:
    report = retargeted(clip, robot, 1.0, end=end, start=start).report
    assert report["level1_fallback_steps"] == 0
    assert _feet_error(report) <= 1e-4
    assert report["quality"]["position_violations"] == 0
    assert report["quality"]["velocity_violations"] == 0


def test_g1_shuffles_in_cmu_131_lift_the_feet_clear_of_the_ground() -> None:
    """CMU 131_01 on G1 shuffles its left foot a few mm above the floor: with the swing foot kept
    only 10 mm up, the robot's soft swing orientation (ankle at its limits, 3-6° off) dragged the
    toe through SPEC §5's 5 mm band at 0.4 m/s mean (7.0 mm/s mean skating). The swing floor now
    rises to ``MappingSettings.swing_lift_clearance`` away from lift-off and touch-down."""
    result = retargeted(CMU_131, "g1", end=None)
    quality = result.quality
    assert result.report["level1_fallback_steps"] == 0
    assert quality.limit_violations == 0
    assert quality.foot_skating_mean < 2.0  # mm/s (was 7.0)
    assert quality.ground_penetration < 1e-3


@pytest.mark.parametrize("velocity_scale", [1.0, 0.2])
def test_h1_turning_walk_swings_its_toes_clear_of_the_floor(velocity_scale: float) -> None:
    """On the Bandai walk-turn-right H1's ankle sits on its −0.87 rad stop through the swings: the
    soft swing orientation gave way and the toe dragged along the floor at up to 3.9 m/s inside
    SPEC §5's 5 mm band (27.7 mm/s mean skating at scale 1, 10.6 at 0.2). The soft swing clearance
    (``retarget.problem.SWING_CLEARANCE``) keeps the corners up."""
    result = retargeted(TURN_RIGHT, "h1", velocity_scale=velocity_scale, end=None)
    quality = result.quality
    assert result.report["level1_fallback_steps"] == 0
    assert _feet_error(result.report) <= 1e-4
    assert quality.limit_violations == 0
    assert quality.foot_skating_mean < 2.0  # mm/s
    assert quality.ground_penetration < 1e-3


def test_h1_waves_with_its_forearms() -> None:
    """Bandai bye-bye on H1: with the hand tasks at the elbow joints the performer's wrists were
    asked of H1's elbows (hands 97.5 mm mean error, 204 mm worst); on the forearm ends
    (``[frame_offsets]``) the wave is followed. The segment-direction tasks (the forearm's
    direction traded against the hand's position on H1's wristless arm) leave the hands 27-32 mm
    mean, 51-57 mm worst (they were 5 and 30 mm before them)."""
    result = retargeted(BYE_BYE, "h1", end=None)
    errors = result.report["quality"]["task_errors"]
    for hand in ("left_hand", "right_hand"):
        assert errors[f"{hand}.position"]["mean"] < 0.04  # m
        assert errors[f"{hand}.position"]["max"] < 0.07
    assert result.report["level1_fallback_steps"] == 0
