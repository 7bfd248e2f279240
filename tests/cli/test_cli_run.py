"""`retarget run` and friends through the CLI, on the shipped default robot and a real clip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from retarget.cli import main
from retarget.writers.csv import BASE_COLUMNS, read_csv

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"


def test_version_and_help() -> None:
    runner = CliRunner()
    assert runner.invoke(main, ["--version"]).output.startswith("retarget, version")
    out = runner.invoke(main, ["--help"]).output
    for command in ("run", "batch", "inspect", "robots", "paper", "view"):
        assert command in out


def test_run_writes_csv_report_mcap_rrd(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        main, ["run", str(WALK), "--end", "60", "-o", str(tmp_path), "--format", "csv,mcap,rrd"]
    )
    assert result.exit_code == 0, result.output
    stem = WALK.stem
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(f"{stem}.{ext}" for ext in ("csv", "mcap", "rrd", "report.json"))
    header, data = read_csv(tmp_path / f"{stem}.csv")
    assert header[:8] == list(BASE_COLUMNS)  # their names: tests/writers/test_writers_csv.py
    assert np.all(np.diff(data[:, 0]) > 0)
    # rows every 20 ms: 4 of jvrc1's 5 ms control periods (``csv:all`` for every one)
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.02, atol=1e-9)
    report = json.loads((tmp_path / f"{stem}.report.json").read_text())
    assert report["robot"] == "jvrc1"
    assert report["quality"]["position_violations"] == 0
    assert report["quality"]["velocity_violations"] == 0
    assert "time dilation" in result.output  # the summary paragraph


@pytest.mark.parametrize("flag", ["--output-period", "--control-period"])
def test_output_period_sets_the_grid_under_either_name(flag: str, tmp_path: Path) -> None:
    args = ["run", str(WALK), "--end", "20", flag, "0.01", "-o", str(tmp_path), "--format"]
    args.append("csv:all")  # every sample of the solver's grid (the default CSV: every 20 ms)
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    _, data = read_csv(tmp_path / f"{WALK.stem}.csv")
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
    report = json.loads((tmp_path / f"{WALK.stem}.report.json").read_text())
    assert report["options"]["output_period"] == 0.01 and report["control_period"] == 0.01


def test_bad_inputs_are_one_line_errors_with_status_2(tmp_path: Path) -> None:
    runner = CliRunner()
    cases = [
        (["run", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "o1")], "missing.bvh"),
        (["run", str(WALK), "--robot", "nosuchrobot", "-o", str(tmp_path / "o2")], "nosuchrobot"),
        (["run", str(WALK), "--control-period", "0", "-o", str(tmp_path / "o3")], "output-period"),
        (["run", str(WALK), "--velocity-scale", "1.5", "-o", str(tmp_path / "o4")], "velocity"),
        (["run", str(WALK), "--solver", "nosuch", "-o", str(tmp_path / "o5")], "nosuch"),
        (
            ["run", str(WALK), "--robot", str(tmp_path / "none.urdf"), "-o", str(tmp_path / "o6")],
            "none.urdf",
        ),
    ]
    for args, needle in cases:
        result = runner.invoke(main, args)
        assert result.exit_code == 2, (args, result.output)
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:"), result.output
        assert needle in lines[0]
        assert "Traceback" not in result.output
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


def test_robots_and_inspect() -> None:
    runner = CliRunner()
    listed = runner.invoke(main, ["robots"])
    assert listed.exit_code == 0
    for name in ("jvrc1", "g1", "h1"):
        assert name in listed.output
    robot = runner.invoke(main, ["inspect", "h1"])
    assert robot.exit_code == 0 and "left_elbow" in robot.output
    clip = runner.invoke(main, ["inspect", str(WALK)])
    assert clip.exit_code == 0 and "bandai" in clip.output.lower()
