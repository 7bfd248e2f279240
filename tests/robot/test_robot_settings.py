"""Settings files: the shipped ones parse and match the geometry; bad files fail on one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.errors import RobotModelError
from retarget.ik.model import KinematicModel
from retarget.robot import measure_sole, parse_settings, shipped_robots

SHIPPED = ("jvrc1", "g1", "h1")


def test_shipped_robots_are_found_by_scanning_the_robots_folder() -> None:
    robots = shipped_robots()
    assert set(SHIPPED) <= set(robots)
    for name, path in robots.items():
        assert path.name == "retarget.toml"
        assert path.parent.name == name


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_settings_parse_with_every_body_mapped(name: str) -> None:
    settings = parse_settings(shipped_robots()[name])
    assert settings.name == name
    assert settings.urdf.is_file()
    assert settings.description
    assert {"pelvis", "left_foot", "right_foot", "left_hand", "right_hand", "torso"} <= set(
        settings.frames
    )
    assert {"left_hip", "right_hip", "left_shoulder", "right_shoulder"} <= set(settings.frames)
    assert set(settings.soles) == {"left_foot", "right_foot"}
    assert settings.control_period == pytest.approx(0.005)
    assert settings.weights["posture"] > 0.0


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_soles_match_the_foot_geometry(name: str) -> None:
    """The numbers written in the settings are what measuring the meshes gives (0.1 mm)."""
    settings = parse_settings(shipped_robots()[name])
    model = KinematicModel.from_urdf(settings.urdf, locked_joints=settings.locked_joints)
    for foot in ("left_foot", "right_foot"):
        measured = measure_sole(model, settings.frames[foot])
        assert measured is not None
        assert "visual" in measured.source
        sole = settings.soles[foot]
        np.testing.assert_allclose(sole.offset, measured.sole.offset, atol=1e-4)
        assert sole.length == pytest.approx(measured.sole.length, abs=1e-4)
        assert sole.width == pytest.approx(measured.sole.width, abs=1e-4)


def test_jvrc1_locks_its_twelve_finger_joints() -> None:
    settings = parse_settings(shipped_robots()["jvrc1"])
    assert len(settings.locked_joints) == 12
    assert all(v == 0.0 for v in settings.locked_joints.values())


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "retarget.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ('urdf = "r.urdf"\n[frames\npelvis = "x"\n', 2, "not valid TOML"),
        ('urdf = "r.urdf"\ncolour = "red"\n', 2, "unknown key 'colour'"),
        ('urdf = "r.urdf"\ncontrol_period = -0.01\n', 2, "must be > 0"),
        ('urdf = "r.urdf"\ncontrol_period = "fast"\n', 2, "finite number"),
        ('urdf = "r.urdf"\n[frames]\nleft_elbow = "x"\n', 3, "unknown body 'left_elbow'"),
        (
            'urdf = "r.urdf"\n[soles.left_foot]\noffset = [0, 0]\nlength = 0.2\nwidth = 0.1\n',
            2,
            "offset",
        ),
        ('urdf = "r.urdf"\n[soles.left_foot]\nlength = 0.2\n', 2, "exactly the keys"),
        ('urdf = "r.urdf"\n[weights]\nelbows = 1.0\n', 3, "unknown weight 'elbows'"),
        ('urdf = "r.urdf"\n[frame_offsets]\nleft_hip = [0, 0, 0]\n', 3, "unknown body 'left_hip'"),
        ('urdf = "r.urdf"\n[frame_offsets]\nleft_hand = [0.2, 0]\n', 3, "[x, y, z]"),
        ('urdf = "r.urdf"\n[frame_offsets]\nleft_hand = [0.2, 0, "a"]\n', 3, "finite number"),
        ('urdf = "r.urdf"\n[weights]\nhands = -1.0\n', 3, "must be >= 0"),
        ('urdf = "r.urdf"\n[velocity_limits]\nknee = 0.0\n', 3, "must be > 0"),
        ('urdf = "r.urdf"\n[position_limits]\nknee = 0.2\n', 3, "must be [lower, upper]"),
        ('urdf = "r.urdf"\n[position_limits]\nknee = [1.0, 0.2]\n', 3, "lower must be < upper"),
    ],
)
def test_bad_settings_fail_with_file_and_line(
    tmp_path: Path, text: str, line: int, words: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(RobotModelError) as info:
        parse_settings(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}:{line}: ")
    assert words in message


def test_missing_urdf_key_is_reported(tmp_path: Path) -> None:
    path = _write(tmp_path, "[frames]\n")
    with pytest.raises(RobotModelError, match="missing key 'urdf'"):
        parse_settings(path)


def test_a_urdf_given_beside_the_file_replaces_its_urdf_key(tmp_path: Path) -> None:
    path = _write(tmp_path, 'urdf = "elsewhere.urdf"\n')
    settings = parse_settings(path, urdf=tmp_path / "robot.urdf")
    assert settings.urdf == (tmp_path / "robot.urdf").resolve()
    assert settings.name == tmp_path.name
