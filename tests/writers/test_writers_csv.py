"""The CSV contract of SPEC section 4, on trajectories of the three shipped robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from writers_trajectories import URDFS, load_model, make_trajectory

from retarget.errors import InputFileError
from retarget.writers.csv import read_csv, write_csv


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
    np.testing.assert_allclose(data[:, 0], trajectory.times, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:4], trajectory.base_positions, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(data[:, 4:8], trajectory.base_quaternions, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(data[:, 8:], trajectory.joint_positions, rtol=1e-8, atol=1e-12)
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


def test_read_csv_names_the_file_and_line_of_a_malformed_table(tmp_path: Path) -> None:
    path = tmp_path / "broken.csv"
    path.write_text("time,base_x\n0.0,1.0\n0.005\n")
    with pytest.raises(InputFileError, match="broken.csv"):
        read_csv(path)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(InputFileError, match="empty.csv:1"):
        read_csv(empty)
