"""Start-up: ``retarget --help`` and ``retarget robots`` load neither numpy, pinocchio nor rerun."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from retarget.cli import DEFAULT_ROBOT, shipped_robots_text

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "pinocchio", "rerun", "scipy", "mcap", "tqdm")


def _imported(*arguments: str) -> set[str]:
    """Top-level modules imported by ``python -m retarget.cli ARGUMENTS`` (``-X importtime``)."""
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "retarget.cli", *arguments],
        capture_output=True,
        text=True,
        env=environment,
        check=True,
    )
    names = set()
    for line in done.stderr.splitlines():
        if line.startswith("import time:") and line.count("|") == 2:
            names.add(line.rsplit("|", 1)[1].strip().split(".")[0])
    return names


@pytest.mark.parametrize("arguments", [("--help",), ("robots",), ("--version",)])
def test_light_commands_import_no_heavy_package(arguments: tuple[str, ...]) -> None:
    imported = _imported(*arguments)
    assert "retarget" in imported and "click" in imported
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))


def test_robots_lists_what_the_robot_package_lists() -> None:
    from retarget.robot import DEFAULT_ROBOT as ROBOT_PACKAGE_DEFAULT
    from retarget.robot import list_robots

    assert shipped_robots_text() == list_robots()
    assert DEFAULT_ROBOT == ROBOT_PACKAGE_DEFAULT
