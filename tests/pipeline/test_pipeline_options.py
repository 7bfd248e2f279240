"""Run options: one name and one default for each setting, applied in one place."""

from __future__ import annotations

import pytest
from click.testing import CliRunner
from pipeline_cases import WALK

from retarget.cli import main
from retarget.defaults import DEFAULT_DEVIATION_COST
from retarget.errors import ConfigurationError
from retarget.ik.solver import SolverSettings
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot, retarget_motion, solver_settings
from retarget.robot import load_robot


def test_deviation_cost_has_one_default_from_cli_to_solver() -> None:
    settings = solver_settings(RunOptions(), frame_period=1 / 30, output_period=0.005)
    assert RunOptions().deviation_cost == DEFAULT_DEVIATION_COST
    assert settings.slack_weight / settings.time_weight == DEFAULT_DEVIATION_COST
    assert SolverSettings().slack_weight / SolverSettings().time_weight == DEFAULT_DEVIATION_COST
    help_text = CliRunner().invoke(main, ["run", "--help"]).output
    assert "--deviation-cost" in help_text and "default: 10000.0" in help_text


def test_deviation_cost_sets_the_solver_slack_weight() -> None:
    settings = solver_settings(
        RunOptions(deviation_cost=50.0), frame_period=1 / 30, output_period=0.005
    )
    assert settings.slack_weight == 50.0
    assert settings.level1_slack_weight == 5e4


def test_velocity_scale_is_applied_once_and_checked() -> None:
    options = RunOptions(robot="jvrc1", velocity_scale=0.5)
    derated, rated = load_run_robot(options), load_robot("jvrc1")
    assert derated.velocity_scale == 0.5
    assert derated.model.limits.velocity == pytest.approx(0.5 * rated.model.limits.velocity)
    motion = load_motion(WALK, end=10)
    with pytest.raises(ConfigurationError, match="loaded with velocity scale 1 .* ask for 0.5"):
        retarget_motion(motion, rated, options)


def test_output_period_is_the_grid_and_defaults_to_the_robots_control_period() -> None:
    motion = load_motion(WALK, end=12)
    robot = load_run_robot(RunOptions())
    default = retarget_motion(motion, robot, RunOptions())
    assert default.trajectory.control_period == robot.settings.control_period
    chosen = retarget_motion(motion, robot, RunOptions(output_period=0.01))
    assert chosen.trajectory.control_period == 0.01
    assert chosen.report["control_period"] == 0.01
