"""The CSV trajectory (SPEC section 4): one header row, then one row per sample of its grid.

The grid is ``k · T_out``, ``T_out = n · T_s`` a whole number ``n`` of the trajectory's control
periods ``T_s`` (``rows_every``): the rows are every ``n``-th control-grid sample, exactly as
solved (no resampling). ``retarget run`` writes it at ``retarget.writers.outputs.CSV_RATE`` by
default (``--format csv:HZ`` for another rate, ``csv:all`` for every control-grid sample).

Columns: ``time, base_x, base_y, base_z, base_qx, base_qy, base_qz, base_qw``, then one column per
actuated joint named by its URDF joint name, in ``Trajectory.joint_names`` order. Times [s], base
position in the world [m] (Z up, ground z = 0), base orientation as a unit quaternion (x, y, z, w),
joint positions [rad] (or [m] for prismatic joints). Every value is written rounded to the
nearest multiple of ``RESOLUTION`` (1e-7 s, m, rad, trailing zeros dropped: ``0.005``,
``-0.2157239``, ``1``): at most 5e-8 off, 20 times below the 1e-6 rad tolerance of the position
limit checks (SPEC section 5), and a speed between two 5 ms rows off by at most 2e-5 rad/s
(1e-5 of a 2 rad/s limit, against the checks' 0.1 %). The text of the whole table is formatted
at once by ``retarget.writers.float_text.format_fixed`` (Python's ``%.7f``, trailing zeros
stripped).
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np

from retarget.errors import InputFileError
from retarget.trajectory import FloatArray, Trajectory
from retarget.writers.float_text import format_fixed

BASE_COLUMNS: Final = (
    "time",
    "base_x",
    "base_y",
    "base_z",
    "base_qx",
    "base_qy",
    "base_qz",
    "base_qw",
)
#: Fraction digits of every value: the CSV's resolution is ``10^-DECIMALS`` [s, m, rad].
DECIMALS: Final = 7
RESOLUTION: Final = 10.0**-DECIMALS


def csv_header(trajectory: Trajectory) -> list[str]:
    """Column names of the CSV of ``trajectory``."""
    return [*BASE_COLUMNS, *trajectory.joint_names]


def trajectory_table(trajectory: Trajectory) -> FloatArray:
    """The (K, 8 + J) array of the CSV rows: time, base position, base quaternion, joints."""
    return np.column_stack(
        (
            np.asarray(trajectory.times, dtype=np.float64),
            np.asarray(trajectory.base_positions, dtype=np.float64),
            np.asarray(trajectory.base_quaternions, dtype=np.float64),
            np.asarray(trajectory.joint_positions, dtype=np.float64),
        )
    )


def rows_every(control_period: float, rate: float | None) -> int:
    """How many control-grid samples one CSV row stands for at ``rate`` [Hz]: the whole number
    ``n >= 1`` of control periods [s] nearest ``1 / rate`` (None or not positive: 1, every
    sample). 50 Hz on a 5 ms grid: 4 (rows every 20 ms); on a 3 ms grid: 7 (21 ms)."""
    if rate is None or not rate > 0 or not control_period > 0:
        return 1
    return max(1, round(1.0 / (rate * control_period)))


def write_csv(trajectory: Trajectory, path: Path, *, every: int = 1) -> None:
    """Write ``trajectory`` as the CSV of SPEC section 4.

    Args:
        trajectory: the motion to write (K rows, J joints).
        path: file to write (overwritten).
        every: write every ``every``-th sample (rows at ``k · every · T_s``, see
            :func:`rows_every`); 1 writes them all.

    Raises:
        ValueError: the trajectory's arrays disagree in shape with its joint names.
    """
    header = csv_header(trajectory)
    for name in header:
        if "," in name or any(ch.isspace() for ch in name):
            raise ValueError(f"joint name {name!r} cannot be a CSV column name")
    if every < 1:
        raise ValueError(f"every must be a positive number of samples, got {every}")
    table = trajectory_table(trajectory)[::every]
    if table.shape[1] != len(header):
        raise ValueError(
            f"trajectory has {table.shape[1] - len(BASE_COLUMNS)} joint columns "
            f"but {len(trajectory.joint_names)} joint names"
        )
    text = format_fixed(table, DECIMALS)
    with Path(path).open("wb") as stream:
        stream.write(",".join(header).encode("utf-8") + b"\n")
        stream.write(text)


def read_csv(path: Path) -> tuple[list[str], FloatArray]:
    """Read a CSV written by ``write_csv``.

    Args:
        path: the CSV file.

    Returns:
        The column names and the (K, C) data.

    Raises:
        InputFileError: the file is missing, empty or not a numeric table under one header row.
    """
    path = Path(path)
    try:
        with path.open(encoding="utf-8") as stream:
            header_line = stream.readline()
            if not header_line.strip():
                raise InputFileError(path, "empty file; expected a header row", line=1)
            header = [name.strip() for name in header_line.strip().split(",")]
            data = np.loadtxt(stream, delimiter=",", dtype=np.float64, ndmin=2)
    except OSError as error:
        raise InputFileError(path, f"cannot read ({error.strerror})") from error
    except ValueError as error:
        raise InputFileError(path, f"not a numeric table under the header ({error})") from error
    if data.size == 0:
        data = np.zeros((0, len(header)))
    if data.shape[1] != len(header):
        raise InputFileError(
            path, f"{data.shape[1]} values per row but {len(header)} columns in the header", line=2
        )
    return header, data
