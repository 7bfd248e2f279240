"""Vectorised fixed-point text of a float table: the bytes of ``("%.<D>f" % value)`` with its
trailing zeros (and a bare decimal point) removed, without a Python call per value.

Python formats at ~0.25 us per value (its correctly rounded ``dtoa``), ~0.4 s for the 1.6 million
values of a 40,000-row CSV. Here every value is scaled by ``10^D`` (exact in binary for
``D <= 22``) and rounded once for the whole table. The text is laid out in a byte grid, one row
per value around a fixed decimal-point column: the integer digits right-aligned before it, the
fraction digits (and the separator) left-aligned after it, so that each value's text is one run
of non-NUL bytes; dropping the NULs gives the table's text. The grid is filled one character slot
at a time for all values (slot-major), then transposed.

Exactness: the scaled value ``x 10^D`` is within half an ulp of the exact product (one
multiplication by an exact power of ten). Its rounding is therefore Python's unless it lies
within 4 ulp of a half-integer; those values, NaN, infinities and magnitudes of ``10^15`` units
or more are formatted by Python itself. The text is character for character Python's, stripped:
``0.25``, ``-1.5``, ``3``, ``-0`` for a negative value that rounds to zero
(``tests/writers/test_writers_float_text.py`` compares the two on adversarial values).
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.trajectory import FloatArray

#: Most fraction digits supported: ``10^D`` must be exact in binary and the scaled values must be
#: integers of a float64 (below ``_MAX_UNITS``) to be written here.
MAX_DECIMALS: Final = 12
_MAX_UNITS: Final = 1e15  # |x| 10^D at or above: formatted by Python
_INT_POWERS: Final = 10 ** np.arange(19, dtype=np.int64)

#: ASCII of the three digits of 000-999: _DIGITS[k, n] is digit k (0 = hundreds) of n.
_DIGITS: Final = np.array([[ord(f"{n:03d}"[k]) for n in range(1000)] for k in range(3)], np.uint8)
_ZERO, _MINUS, _DOT = (np.uint8(ord(c)) for c in "0-.")


def _groups(values: npt.NDArray[np.int64], count: int) -> list[npt.NDArray[np.int64]]:
    """The ``count`` 3-digit groups of non-negative ``values`` < 1000^count, most significant first."""
    if count == 0:
        return []
    groups = []
    rest = values
    for _ in range(count - 1):
        quotient = rest // 1000
        groups.append(rest - quotient * 1000)
        rest = quotient
    groups.append(rest)
    return groups[::-1]


def _digit_rows(values: npt.NDArray[np.int64], count: int) -> list[npt.NDArray[np.uint8]]:
    """The ``3 count`` ASCII digits of non-negative ``values``, most significant first."""
    return [np.take(_DIGITS[k], group) for group in _groups(values, count) for k in range(3)]


def _put_fraction(
    slots: npt.NDArray[np.uint8],
    point: int,
    values: npt.NDArray[np.int64],
    count: int,
    separators: npt.NDArray[np.uint8],
) -> npt.NDArray[np.int64]:
    """Write ``.``, the ``3 count`` fraction digits of ``values`` without their trailing zeros and
    the separator after them into ``slots[point:]`` (slot-major: one row per character slot).

    Returns:
        The slot after the text: where the separator is (no fraction digit: ``point``, no ``.``).
    """
    digits = _digit_rows(values, count)
    shown = np.zeros(values.shape, dtype=bool)  # this or a later digit is not 0
    written = np.zeros(values.shape, dtype=np.uint8)
    for j in range(len(digits) - 1, -1, -1):
        shown |= digits[j] != _ZERO
        written += shown
        slots[point + 1 + j] = digits[j] * shown
    slots[point] = _DOT * shown
    ends = point + written.astype(np.int64) + shown
    slots[ends, np.arange(values.shape[0])] = separators
    return ends


def _put_integer(
    slots: npt.NDArray[np.uint8],
    start: int,
    values: npt.NDArray[np.int64],
    count: int,
    negative: npt.NDArray[np.bool_],
) -> None:
    """Write the ``3 count`` integer digits of ``values`` from slot ``start`` without their leading
    zeros (a zero integer part is ``0``), and ``-`` before them where ``negative``."""
    digits = _digit_rows(values, count)
    shown = np.zeros(values.shape, dtype=bool)  # this or an earlier digit is not 0
    for c, row in enumerate(digits):
        now = shown | (row != _ZERO) if c < len(digits) - 1 else np.ones_like(shown)
        slots[start - 1 + c] += _MINUS * (now & ~shown & negative)
        slots[start + c] = row * now
        shown = now


def format_fixed(table: FloatArray, decimals: int = 7) -> bytes:
    """The rows of ``table`` as text: values with at most ``decimals`` fraction digits joined by
    ``,``, each row ended by ``\n``.

    Byte for byte ``"".join(",".join(text(v) for v in row) + "\n" for row in table)`` with
    ``text(v) = ("%.<D>f" % v).rstrip("0").rstrip(".")`` for finite values (``nan``, ``inf``,
    ``-inf`` otherwise): every value is rounded to the nearest multiple of ``10^-D``.

    Args:
        table: (K, C) floats, any values.
        decimals: fraction digits ``D``, 0 to ``MAX_DECIMALS``.

    Returns:
        The ASCII text (empty for no rows).

    Raises:
        ValueError: ``table`` is not 2-D or ``decimals`` is out of range.
    """
    values = np.asarray(table, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"expected a 2-D table, got shape {values.shape}")
    if not 0 <= decimals <= MAX_DECIMALS:
        raise ValueError(f"decimals must be in 0..{MAX_DECIMALS}, got {decimals}")
    rows, columns = values.shape
    if rows == 0 or columns == 0:
        return b"\n" * rows
    flat = values.reshape(-1)
    count = flat.shape[0]
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.abs(flat) * float(10**decimals)  # exact power of ten: one rounding
        rounded = np.rint(scaled)
        # Python rounds the exact value: within 4 ulp (<= 2^-50 of the value) of a tie the
        # product may round otherwise
        margin = scaled * 2.0**-50
        undecided = ~((scaled < _MAX_UNITS) & (np.abs(scaled - rounded) < 0.5 - margin))
    units = np.where(undecided, 0.0, rounded).astype(np.int64)
    negative = np.signbit(flat) & ~undecided
    integers = units // _INT_POWERS[decimals]
    fraction_groups = -(-decimals // 3)
    fractions = (units - integers * _INT_POWERS[decimals]) * _INT_POWERS[
        3 * fraction_groups - decimals
    ]
    integer_groups = max(-(-len(str(int(integers.max()))) // 3), 1)
    point = 1 + 3 * integer_groups  # slot 0: a sign before a full integer part
    width = point + 2 + 3 * fraction_groups  # the point, fraction digits, separator
    if undecided.any():
        width = max(width, 32)  # Python's text (< 16 + D + 2 bytes) and the separator
    slots = np.zeros((width, count), dtype=np.uint8)  # slot-major: one row per character slot
    separators = np.full(count, ord(","), dtype=np.uint8)
    separators[columns - 1 :: columns] = ord("\n")
    _put_integer(slots, 1, integers, integer_groups, negative)
    _put_fraction(slots, point, fractions, fraction_groups, separators)
    text_format = f"%.{decimals}f"
    for index in np.flatnonzero(undecided).tolist():
        text = text_format % flat[index]
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        encoded = text.encode("ascii")
        if len(encoded) >= width:  # |x| beyond ~10^15 units: widen the grid
            wider = np.zeros((len(encoded) + 1, count), dtype=np.uint8)
            wider[:width] = slots
            slots, width = wider, len(encoded) + 1
        slots[:, index] = 0
        slots[: len(encoded), index] = np.frombuffer(encoded, dtype=np.uint8)
        slots[len(encoded), index] = separators[index]
    grid = np.ascontiguousarray(slots.T)
    return grid[grid != 0].tobytes()
