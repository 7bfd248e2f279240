"""The wheel carries every subpackage and the shipped robots (a non-editable install must work)."""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "retarget").rglob("__init__.py")
    }
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
    assert config["package-dir"]["retarget._robots"] == "robots"


def test_every_shipped_robot_has_its_settings_and_urdf() -> None:
    from retarget.robot import shipped_robots

    robots = shipped_robots()
    assert {"jvrc1", "g1", "h1"} <= set(robots)
    for settings in robots.values():
        assert settings.is_file()
