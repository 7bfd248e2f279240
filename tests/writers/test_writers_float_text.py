"""format_fixed writes exactly the text of Python's "%.<D>f", trailing zeros stripped (the CSV's
values)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from writers_trajectories import make_trajectory

from retarget.writers.csv import trajectory_table, write_csv
from retarget.writers.float_text import format_fixed


def _value_text(value: float, decimals: int) -> str:
    text = f"%.{decimals}f" % value
    return text.rstrip("0").rstrip(".") if "." in text else text


def _python_text(table: np.ndarray, decimals: int = 7) -> bytes:
    return "".join(
        ",".join(_value_text(v, decimals) for v in row) + "\n" for row in table.tolist()
    ).encode()


#: Values where the notation, the number of digits or the rounding changes.
ADVERSARIAL = np.array(
    [
        0.0,
        -0.0,
        np.nan,
        np.inf,
        -np.inf,
        1.0,
        -1.0,
        0.5,
        1e-4,
        9.9999999995e-5,  # rounds up into fixed notation
        9.99999999949e-5,
        0.0001234567891,
        1e-5,
        123456789.0,
        999999999.4,
        999999999.5,  # rounds to 1e+09
        1e9,
        1234567890.0,
        1e16,
        1e22,
        1e23,
        1e100,
        -1e-100,
        1e-300,
        1e300,
        5e-324,  # subnormals: formatted by Python
        1e-310,
        1.7976931348623157e308,
        0.1 + 0.2,
        2.5,
        1.0000000005,  # ties in decimal, not in binary
        0.12345678949999999,
        0.00000005,  # half a unit of the 7th decimal, either side
        -0.00000005,
        0.00000015,
        0.12345675,
        -1e-9,  # rounds to -0
        178.995,
        -3.14159265358979,
        99999999.99999995,
        123456789.1234567,
        1e8,
        1e15,
    ]
)


@pytest.mark.parametrize("decimals", [0, 1, 2, 6, 7, 9, 12])
def test_adversarial_values_and_their_neighbours(decimals: int) -> None:
    with np.errstate(over="ignore"):
        neighbours = np.concatenate(
            [ADVERSARIAL, np.nextafter(ADVERSARIAL, np.inf), np.nextafter(ADVERSARIAL, -np.inf)]
        )
    table = neighbours.reshape(-1, 3)
    assert format_fixed(table, decimals) == _python_text(table, decimals)


def test_random_magnitudes_from_1e_minus_12_to_1e12() -> None:
    rng = np.random.default_rng(7)
    values = rng.standard_normal(60_000) * 10.0 ** rng.integers(-12, 12, 60_000)
    decimals = rng.integers(-(10**12), 10**12, 30_000) / 10.0 ** rng.integers(0, 14, 30_000)
    table = np.concatenate([values, decimals]).reshape(-1, 9)
    assert format_fixed(table) == _python_text(table)


@settings(max_examples=200, deadline=None)
@given(
    hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=7),
        elements=st.floats(allow_nan=True, allow_infinity=True, width=64),
    ),
    st.integers(min_value=0, max_value=12),
)
def test_any_floats_any_decimals(table: np.ndarray, decimals: int) -> None:
    assert format_fixed(table, decimals) == _python_text(table, decimals)


def test_empty_tables_and_bad_arguments() -> None:
    assert format_fixed(np.zeros((0, 5))) == b""
    assert format_fixed(np.zeros((3, 0))) == b"\n\n\n"
    with pytest.raises(ValueError, match="2-D"):
        format_fixed(np.zeros(4))
    with pytest.raises(ValueError, match="decimals"):
        format_fixed(np.zeros((1, 1)), 13)


def test_the_csv_is_the_text_of_percent_7f_stripped(tmp_path: Path) -> None:
    trajectory = make_trajectory("jvrc1", steps=30)
    write_csv(trajectory, tmp_path / "a.csv")
    header, body = (tmp_path / "a.csv").read_bytes().split(b"\n", 1)
    assert header.decode().split(",")[8:] == list(trajectory.joint_names)
    assert body == _python_text(trajectory_table(trajectory))
