"""The ``[self_collision]`` settings of the dampers, and where the dampers sit in the problem."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from retarget.capsules import leg_joints, leg_pair, self_collision_dampers
from retarget.errors import RobotModelError
from retarget.ik.constraints import CapsulePairDamper
from retarget.robot import load_robot
from retarget.robot.settings import parse_settings


def _settings(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "retarget.toml"
    path.write_text(f'urdf = "robot.urdf"\n[self_collision]\n{body}\n', "utf-8")
    return path


def test_settings_read_the_damper_keys(tmp_path: Path) -> None:
    settings = parse_settings(
        _settings(tmp_path, "dampers = false\ninfluence = 0.08\nsecurity = 0.01")
    )
    assert settings.self_collision_dampers is False
    assert settings.self_collision_influence == 0.08
    assert settings.self_collision_security == 0.01


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("security = 0.06", "0 <= security < influence"),
        ("dampers = 1", "true or false"),
        ("margin = 1", "unknown key 'margin'"),
    ],
)
def test_settings_reject_bad_damper_keys(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(RobotModelError, match=message):
        parse_settings(_settings(tmp_path, body))


def test_dampers_switch_off_and_every_mode_has_them() -> None:
    """On by default for a robot with geometry, hard in every foot-contact mode (leg pairs soft);
    ``dampers = false`` leaves none."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions
    from retarget.pipeline.solve import robot_problem
    from retarget.pipeline.targets import body_targets

    robot = load_robot("g1")
    dampers = self_collision_dampers(robot)
    assert len(dampers) > 100
    clip = next(Path(__file__).resolve().parents[2].joinpath("data").rglob("dataset-1_bow*.bvh"))
    targets = body_targets(load_motion(clip), robot, RunOptions(robot="g1"))
    problem = robot_problem(robot, targets)
    legs = leg_joints(robot)
    for mode in problem.modes:
        hard = [c for c in mode.inequalities if isinstance(c, CapsulePairDamper)]
        soft = [c for c in mode.soft_inequalities if isinstance(c, CapsulePairDamper)]
        assert len(hard) + len(soft) == len(dampers) and hard and soft
        assert not any(leg_pair(robot, c, legs) for c in hard)
        assert all(leg_pair(robot, c, legs) for c in soft)
    off = replace(robot, settings=replace(robot.settings, self_collision_dampers=False))
    assert self_collision_dampers(off) == []
    assert not any(
        isinstance(c, CapsulePairDamper)
        for m in robot_problem(off, targets).modes
        for c in m.inequalities + m.soft_inequalities
    )
