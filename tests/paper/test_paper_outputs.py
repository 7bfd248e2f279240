"""``run_scenarios``: the files it writes and the schema of ``scenarios.json``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from retarget.errors import OutputError
from retarget.paper import run_scenarios
from retarget.writers.csv import read_csv

CASES = (
    "scenario1_decoupled",
    "scenario1_conventional",
    "scenario2_set1",
    "scenario2_set2",
    "scenario3_unmodulated",
    "scenario3_modulated",
    "scenario4_obstacle",
)


def test_scenarios_json_has_exactly_the_schema(paper_output: tuple[Path, dict[str, Any]]) -> None:
    directory, figures = paper_output
    written = json.loads((directory / "scenarios.json").read_text(encoding="utf-8"))
    assert written == figures
    case_keys = {"final_time", "max_tracking_error", "max_velocity_ratio"}
    assert set(written) == {"scenario1", "scenario2", "scenario3", "scenario4"}
    assert set(written["scenario1"]) == {"decoupled", "conventional"}
    assert all(set(v) == case_keys for v in written["scenario1"].values())
    assert set(written["scenario2"]) == {"set1", "set2"}
    assert all(
        set(v) == {"final_time", "max_velocity_ratio"} for v in written["scenario2"].values()
    )
    assert set(written["scenario3"]) == {"unmodulated", "modulated"}
    assert all(set(v) == {"max_velocity_ratio"} for v in written["scenario3"].values())
    assert set(written["scenario4"]) == {
        "min_clearance",
        "security_distance",
        "max_sampling_time",
        "median_sampling_time",
    }
    values = [
        x
        for block in written.values()
        for v in block.values()
        for x in (v.values() if isinstance(v, dict) else [v])
    ]
    assert all(isinstance(x, float) and np.isfinite(x) for x in values)


def test_figures_state_the_claims(paper_output: tuple[Path, dict[str, Any]]) -> None:
    _, f = paper_output
    s1 = f["scenario1"]
    assert s1["conventional"]["max_tracking_error"] > 1e4 * s1["decoupled"]["max_tracking_error"]
    assert f["scenario2"]["set2"]["final_time"] > f["scenario2"]["set1"]["final_time"]
    assert f["scenario3"]["unmodulated"]["max_velocity_ratio"] > 1.2
    assert f["scenario3"]["modulated"]["max_velocity_ratio"] <= 1.001
    s4 = f["scenario4"]
    assert s4["min_clearance"] >= s4["security_distance"]
    assert s4["max_sampling_time"] >= 4 * s4["median_sampling_time"]


def test_every_case_has_a_csv_in_the_contract(paper_output: tuple[Path, dict[str, Any]]) -> None:
    directory, figures = paper_output
    names = sorted(p.name for p in directory.iterdir())
    assert names == sorted(
        [f"{c}.csv" for c in CASES] + [f"{c}.rrd" for c in CASES] + ["scenarios.json"]
    )
    for case in CASES:
        header, data = read_csv(directory / f"{case}.csv")
        assert header == [
            "time",
            "base_x",
            "base_y",
            "base_z",
            "base_qx",
            "base_qy",
            "base_qz",
            "base_qw",
            "joint1",
            "joint2",
            "joint3",
            "joint4",
        ]
        assert np.all(np.diff(data[:, 0]) > 0.0)
        np.testing.assert_array_equal(data[:, 1:8], np.tile([0, 0, 0, 0, 0, 0, 1], (len(data), 1)))
        np.testing.assert_allclose(data[0, 8:], [1.2, -0.8, -0.7, -0.6])
    # discrete-time cases sit on the grid k T_s
    _, grid = read_csv(directory / "scenario4_obstacle.csv")
    np.testing.assert_allclose(grid[:, 0], 0.005 * np.arange(len(grid)), atol=1e-9)
    # the CSV alone reproduces scenario 1's velocity figure (9 significant digits)
    _, decoupled = read_csv(directory / "scenario1_decoupled.csv")
    speeds = np.abs(np.diff(decoupled[:, 8:], axis=0)) / np.diff(decoupled[:, 0])[:, None] / 0.5
    assert speeds.max() == pytest.approx(
        figures["scenario1"]["decoupled"]["max_velocity_ratio"], rel=1e-4
    )


def test_recordings_hold_path_obstacle_and_plots(paper_output: tuple[Path, dict[str, Any]]) -> None:
    directory, _ = paper_output
    entities = {
        chunk.entity_path for chunk in RrdReader(directory / "scenario4_obstacle.rrd").stream()
    }
    for entity in (
        "/paths/desired_path",
        "/paths/end_effector_path",
        "/obstacles",
        "/plots/step_duration/grid",
        "/plots/task_error/level_1_position",  # one series per task, path_distance among them
    ):
        assert entity in entities
    free = {
        chunk.entity_path for chunk in RrdReader(directory / "scenario1_decoupled.rrd").stream()
    }
    assert "/paths/desired_path" in free
    assert "/obstacles" not in free


def test_unwritable_output_is_a_one_line_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory", encoding="utf-8")
    with pytest.raises(OutputError) as info:
        run_scenarios(blocker / "out", report=lambda line: None)
    assert "\n" not in str(info.value)
