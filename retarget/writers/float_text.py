"""Vectorised ``%.<P>g`` text of a float table: the bytes of ``"%.9g" % value``, without a Python
call per value.

Python formats ``%.9g`` at ~0.25 us per value (its correctly rounded ``dtoa``), ~0.4 s for the
1.4 million values of a 36,000-row CSV. Here the ``P`` significant digits of every value come from
one float multiplication by a power of ten and a rounding, for the whole table at once. The text is
laid out in a byte grid, one row per value around a fixed decimal-point column: the integer digits
right-aligned before it, the fraction digits (and the separator) left-aligned after it, so that
each value's text is one run of non-NUL bytes; dropping the NULs gives the table's text. The grid is
filled one character slot at a time for all values (slot-major), then transposed.

Exactness: the scaled value ``|x| 10^(P-1-e)`` lies in ``[10^(P-1), 10^P)`` and is within 2 ulp of
the exact product (the power of ten is correctly rounded, then one multiplication). Its rounding
is therefore the correct one unless it lies within 16 ulp of a half-integer; those values (about 4
in 10^6 for ``P = 9``), NaN, infinities and magnitudes outside ``[1e-290, 1e290]`` are formatted
by Python itself. The text is character for character Python's: fixed notation for decimal
exponents ``-4 <= X < P`` and ``d.ddde±XX`` otherwise, trailing zeros and a bare decimal point
removed, ``-0`` for negative zero (``tests/writers/test_writers_float_text.py`` compares the two on
adversarial values).
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.trajectory import FloatArray

#: Largest supported precision: the scaled value must be an exact integer in a float64 (< 2^53)
#: and the fraction digits must fit an int64. Beyond ``P = 12`` more and more values fall back to
#: Python, as the rounding margin grows.
MAX_PRECISION: Final = 15
_MAX_EXPONENT: Final = 290  # |decimal exponent| handled here; beyond, Python formats
#: Correctly rounded powers of ten 10^k for k in [-_POWERS_RANGE, _POWERS_RANGE].
_POWERS_RANGE: Final = _MAX_EXPONENT + MAX_PRECISION + 2
_POWERS: Final = np.array([float(f"1e{k}") for k in range(-_POWERS_RANGE, _POWERS_RANGE + 1)])
_INT_POWERS: Final = 10 ** np.arange(19, dtype=np.int64)

#: ASCII of the three digits of 000-999: _DIGITS[k, n] is digit k (0 = hundreds) of n.
_DIGITS: Final = np.array([[ord(f"{n:03d}"[k]) for n in range(1000)] for k in range(3)], np.uint8)
#: "e-05", "e+100", ... (NUL-padded to 5 bytes) for decimal exponents in [-999, 999].
_EXPONENT_TEXT: Final = np.array(
    [list(f"e{x:+03d}".encode().ljust(5, b"\0")) for x in range(-999, 1000)], dtype=np.uint8
)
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


def _significant_digits(
    magnitudes: FloatArray, precision: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """``P``-digit mantissas and decimal exponents of ``magnitudes`` (>= 0).

    Returns:
        mantissas ``m`` in ``[10^(P-1), 10^P)``, exponents ``X`` with ``|x| ~ m 10^(X-P+1)``, and
        where the rounding could not be decided here (zeros included; their entries are
        meaningless).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        logs = np.floor(np.log10(magnitudes))
        undecided = ~(np.abs(logs) <= _MAX_EXPONENT)  # zeros, NaN and infinities too
        exponents = np.where(undecided, 0.0, logs).astype(np.int64)
        low, high = 10.0 ** (precision - 1), 10.0**precision
        scaled = magnitudes * np.take(_POWERS, precision - 1 - exponents + _POWERS_RANGE)
        # log10 can be one decade off next to powers of ten
        for step in (-1, 1):
            wrong = np.flatnonzero(scaled < low if step < 0 else scaled >= high)
            if wrong.size:
                exponents[wrong] += step
                scaled[wrong] = magnitudes[wrong] * np.take(
                    _POWERS, precision - 1 - exponents[wrong] + _POWERS_RANGE
                )
                undecided[wrong] |= ~((scaled[wrong] >= low) & (scaled[wrong] < high))
        rounded = np.rint(scaled)
        # the scaled value is within 2 ulp of the exact product; 16 ulp of margin around the ties
        margin = 16.0 * float(np.spacing(high))
        undecided |= ~(np.abs(scaled - rounded) < 0.5 - margin)  # NaN too
        mantissas = rounded.astype(np.int64)  # meaningless where undecided
    carried = mantissas == 10**precision  # 9.9999999996 -> 10.0000000
    mantissas[carried] = 10 ** (precision - 1)
    exponents[carried] += 1
    return mantissas, exponents, undecided


def format_table(table: FloatArray, precision: int = 9) -> bytes:
    """The rows of ``table`` as text: ``"%.<P>g"`` values joined by ``,``, each row ended by ``\\n``.

    Byte for byte ``"".join(",".join(["%.9g"] * C) % tuple(row) + "\\n" for row in table)``.

    Args:
        table: (K, C) floats, any values (NaN and infinities as Python writes them).
        precision: significant digits ``P``, 1 to ``MAX_PRECISION``.

    Returns:
        The ASCII text (empty for no rows).

    Raises:
        ValueError: ``table`` is not 2-D or ``precision`` is out of range.
    """
    values = np.asarray(table, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"expected a 2-D table, got shape {values.shape}")
    if not 1 <= precision <= MAX_PRECISION:
        raise ValueError(f"precision must be in 1..{MAX_PRECISION}, got {precision}")
    rows, columns = values.shape
    if rows == 0 or columns == 0:
        return b"\n" * rows
    flat = values.reshape(-1)
    count = flat.shape[0]
    negative = np.signbit(flat)
    magnitudes = np.abs(flat)
    zero = magnitudes == 0
    mantissas, exponents, undecided = _significant_digits(magnitudes, precision)
    undecided &= ~zero
    exponential = ~undecided & ~zero & ((exponents < -4) | (exponents >= precision))
    fixed = ~(undecided | exponential)  # zeros are fixed: m = 0, X = 0 writes "0"
    fixed_mantissas = np.where(fixed & ~zero, mantissas, 0)
    fixed_exponents = np.where(fixed & ~zero, exponents, 0)
    decimals = precision - 1 - fixed_exponents  # fraction digits before stripping, >= 0
    integer_groups = -(-(max(int(fixed_exponents.max()), 0) + 1) // 3)
    fraction_groups = -(-int(decimals.max()) // 3)
    exponent_groups = -(-(precision - 1) // 3)
    # slots: sign, integer digits, the point, fraction digits and what follows them
    point = 1 + 3 * integer_groups
    width = point + 2 + 3 * fraction_groups  # point, fraction digits, separator
    if exponential.any():
        width = max(width, point + 1 + 3 * exponent_groups + 6)  # point, digits, "e-100", separator
    if undecided.any():
        width = max(width, precision + 8)  # Python's text and the separator from slot 0
    slots = np.zeros((width, count), dtype=np.uint8)  # slot-major: one row per character slot
    separators = np.full(count, ord(","), dtype=np.uint8)
    separators[columns - 1 :: columns] = ord("\n")

    scale = np.take(_INT_POWERS, decimals)
    integers = fixed_mantissas // scale
    _put_integer(slots, 1, integers, integer_groups, negative)
    fractions = (fixed_mantissas - integers * scale) * np.take(
        _INT_POWERS, 3 * fraction_groups - decimals
    )
    _put_fraction(slots, point, fractions, fraction_groups, separators)

    if exponential.any():
        where = np.flatnonzero(exponential)
        m = mantissas[where]
        first = m // _INT_POWERS[precision - 1]
        rest = (m - first * _INT_POWERS[precision - 1]) * _INT_POWERS[
            3 * exponent_groups - (precision - 1)
        ]
        block = np.zeros((width, where.shape[0]), dtype=np.uint8)
        block[point - 2] = _MINUS * negative[where]
        block[point - 1] = first + _ZERO
        no_separators = np.zeros(where.shape[0], dtype=np.uint8)
        ends = _put_fraction(block, point, rest, exponent_groups, no_separators)
        text = np.take(_EXPONENT_TEXT, exponents[where] + 999, axis=0)
        columns_e = np.arange(where.shape[0])
        for k in range(5):
            block[ends + k, columns_e] = text[:, k]
        block[ends + 4 + (np.abs(exponents[where]) >= 100), columns_e] = separators[where]
        slots[:, where] = block

    text_format = f"%.{precision}g"
    for index in np.flatnonzero(undecided).tolist():
        text = (text_format % flat[index]).encode("ascii")
        slots[:, index] = 0
        slots[: len(text), index] = np.frombuffer(text, dtype=np.uint8)
        slots[len(text), index] = separators[index]
    grid = np.ascontiguousarray(slots.T)
    return grid[grid != 0].tobytes()
