"""The CSV contract of SPEC section 4, on trajectories of the three shipped robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from writers_trajectories import URDFS, load_model, make_trajectory

from retarget.errors import InputFileError
from retarget.writers.csv import RESOLUTION, read_csv, trajectory_table, write_csv


@pytest.mark.parametrize("robot", ["jvrc1", "g1", "h1"])
def test_csv_header_and_values_round_trip(robot: str, tmp_path: Path) -> None:
    trajectory = make_trajectory(robot, steps=40)
    path = tmp_path / f"{robot}.csv"
    write_csv(trajectory, path)

    first_line = path.read_text().splitlines()[0]
    # the file's own header line: the base columns (SPEC), comma-separated without spaces
    assert first_line.startswith("time,base_x,base_y,base_z,base_qx,base_qy,base_qz,base_qw,")
    assert " " not in first_line
    header, data = read_csv(path)
    model = load_model(URDFS[robot])
    assert header == first_line.split(",")
    assert header[8:] == list(model.names[2:])  # URDF (model) order, after the root joint
    assert data.shape == (trajectory.sample_count, 8 + len(trajectory.joint_names))
    assert np.all(np.diff(data[:, 0]) > 0)
    # every value to the nearest multiple of the resolution (1e-7 s, m, rad)
    half = 0.5 * RESOLUTION * (1 + 1e-6)
    np.testing.assert_allclose(data[:, 0], trajectory.times, rtol=0, atol=half)
    np.testing.assert_allclose(data[:, 1:4], trajectory.base_positions, rtol=0, atol=half)
    np.testing.assert_allclose(data[:, 4:8], trajectory.base_quaternions, rtol=0, atol=half)
    np.testing.assert_allclose(data[:, 8:], trajectory.joint_positions, rtol=0, atol=half)
    # The grid: every time is k * T_s.
    ticks = data[:, 0] / trajectory.control_period
    assert np.max(np.abs(ticks - np.rint(ticks))) < 1e-6


def test_csv_rows_stay_within_limits_after_rounding(tmp_path: Path) -> None:
    trajectory = make_trajectory("jvrc1", steps=40)
    path = tmp_path / "limits.csv"
    write_csv(trajectory, path)
    _, data = read_csv(path)
    joints = data[:, 8:]
    assert np.all(joints >= trajectory.joint_lower_limits - 1e-6)
    assert np.all(joints <= trajectory.joint_upper_limits + 1e-6)


def test_csv_keeps_seven_decimals_and_no_more(tmp_path: Path) -> None:
    trajectory = make_trajectory("g1", steps=40)
    path = tmp_path / "precision.csv"
    write_csv(trajectory, path)
    _, data = read_csv(path)
    table = trajectory_table(trajectory)
    # the values are the table rounded to 1e-7: as near as the rounding allows, on its grid
    np.testing.assert_array_equal(data, np.round(table, 7))
    body = path.read_text().splitlines()[1:]
    fractions = [v.partition(".")[2] for row in body for v in row.split(",")]
    assert max(len(f) for f in fractions) == 7
    assert not any(f.endswith("0") for f in fractions)  # trailing zeros dropped
    assert body[0].split(",")[0] == "0"
    # speeds between rows as the trajectory's, within what the rounding moves them
    speeds = np.diff(data[:, 8:], axis=0) / np.diff(data[:, :1], axis=0)
    exact = np.diff(table[:, 8:], axis=0) / np.diff(table[:, :1], axis=0)
    assert np.max(np.abs(speeds - exact)) <= 2 * RESOLUTION / trajectory.control_period * 1.01


def test_read_csv_names_the_file_and_line_of_a_malformed_table(tmp_path: Path) -> None:
    path = tmp_path / "broken.csv"
    path.write_text("time,base_x\n0.0,1.0\n0.005\n")
    with pytest.raises(InputFileError, match="broken.csv"):
        read_csv(path)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(InputFileError, match="empty.csv:1"):
        read_csv(empty)
