"""Upper bounds on a link's support function from a small table (the capsule check's proof that two
links stand apart where their capsules overlap).

The support function of a point set ``V`` (a link's geometry, in its frame, about a centre ``c``:
its capsule's axis midpoint) is ``h(u) = max_{v in V} u . (v - c)``; it is positively
homogeneous and convex, so for ``p = sum_i l_i c_i`` with ``l_i >= 0``,
``h(p) <= sum_i l_i h(c_i)``. The table holds ``h`` at the points of an
``N x N`` grid on each face of the cube ``[-1, 1]^3`` (:func:`support_table`); a direction ``u``
scaled onto the cube face it points at lies in one triangle of a grid cell, and the barycentric
combination of its three corners' values bounds ``h(u)`` from above (:func:`support_bounds`;
``retarget/ik/native/clearance.cpp`` has the same arithmetic). With ``N`` =
:data:`SUPPORT_GRID` a cell spans ~7.5 deg, and the bound exceeds ``h(u)`` by at most ~5 % of the
geometry's extent from ``c`` (2.3 % at the 99th percentile, on random points).

Two convex sets ``A`` and ``B`` with ``min_{a in A} u . a > max_{b in B} u . b`` for some unit ``u``
are apart (a separating axis): with the bounds, ``u . c_a - h_A(-R_a^T u) - u . c_b -
h_B(R_b^T u) > 0`` proves it for links whose centres stand at ``c_a`` and ``c_b`` (world) and
frames are rotated by ``R_a`` and ``R_b``.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Grid cells per cube-face edge of a support table [-].
SUPPORT_GRID: Final = 12


def grid_directions(n: int = SUPPORT_GRID) -> FloatArray:
    """(6, n + 1, n + 1, 3) the table's grid points on the cube faces: face ``2 k + (sign > 0)``
    is ``x_k = sign``, its grid axes the other two coordinates in cyclic order (k + 1, k + 2)."""
    ticks = np.linspace(-1.0, 1.0, n + 1)
    points = np.zeros((6, n + 1, n + 1, 3))
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        for positive in (0, 1):
            face = points[2 * k + positive]
            face[:, :, k] = 1.0 if positive else -1.0
            face[:, :, i] = ticks[:, None]
            face[:, :, j] = ticks[None, :]
    return points


def support_table(points: FloatArray, centre: FloatArray, n: int = SUPPORT_GRID) -> FloatArray:
    """(6, n + 1, n + 1) the support function of ``points`` ((M, 3), link frame [m]) about
    ``centre`` ((3,), link frame [m]) at the cube grid points [m]."""
    grid = grid_directions(n).reshape(-1, 3)
    rel = np.asarray(points, dtype=float) - np.asarray(centre, dtype=float)
    values = np.max(rel @ grid.T, axis=0)
    return np.asarray(values.reshape(6, n + 1, n + 1), dtype=float)


def support_bounds(table: FloatArray, directions: FloatArray) -> FloatArray:
    """(N,) upper bounds on the support function tabulated in ``table`` ((6, n + 1, n + 1)) along
    ``directions`` ((N, 3), unit) [m] (module docstring)."""
    u = np.asarray(directions, dtype=float).reshape(-1, 3)
    n = table.shape[1] - 1
    k = np.argmax(np.abs(u), axis=1)
    rows = np.arange(u.shape[0])
    major = u[rows, k]
    scale = np.abs(major)
    face = 2 * k + (major > 0)
    a = u[rows, (k + 1) % 3] / scale
    b = u[rows, (k + 2) % 3] / scale
    x = (a + 1.0) * 0.5 * n
    y = (b + 1.0) * 0.5 * n
    ix = np.clip(np.floor(x).astype(np.int64), 0, n - 1)
    iy = np.clip(np.floor(y).astype(np.int64), 0, n - 1)
    fx, fy = x - ix, y - iy
    lower = fx + fy <= 1.0
    h00 = table[face, ix, iy]
    h10 = table[face, ix + 1, iy]
    h01 = table[face, ix, iy + 1]
    h11 = table[face, ix + 1, iy + 1]
    low = (1.0 - fx - fy) * h00 + fx * h10 + fy * h01
    high = (fx + fy - 1.0) * h11 + (1.0 - fx) * h01 + (1.0 - fy) * h10
    return np.asarray(scale * np.where(lower, low, high), dtype=float)
