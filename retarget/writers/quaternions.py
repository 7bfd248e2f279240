"""Quaternions (x, y, z, w) of rotations, in numpy: what the recording needs, without importing
``scipy.spatial`` (~0.2-0.4 s per process that would otherwise not load it)."""

from __future__ import annotations

import numpy as np

from retarget.trajectory import FloatArray


def multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton products ``a b`` of quaternions (..., 4) (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def rpy_quaternion(rpy: tuple[float, ...]) -> FloatArray:
    """(4,) quaternion of a URDF origin's fixed-axis roll, pitch, yaw [rad]: ``Rz(y) Ry(p) Rx(r)``."""
    roll, pitch, yaw = (0.5 * float(angle) for angle in rpy)
    about_x = np.array([np.sin(roll), 0.0, 0.0, np.cos(roll)])
    about_y = np.array([0.0, np.sin(pitch), 0.0, np.cos(pitch)])
    about_z = np.array([0.0, 0.0, np.sin(yaw), np.cos(yaw)])
    return multiply(about_z, multiply(about_y, about_x))


def rotate(quaternion: FloatArray, vectors: FloatArray) -> FloatArray:
    """``vectors`` (N, 3) rotated by the unit ``quaternion`` (4,)."""
    vector_part, scalar_part = np.asarray(quaternion[:3]), float(quaternion[3])
    vectors = np.asarray(vectors, dtype=np.float64)
    twice_cross = 2.0 * np.cross(vector_part, vectors)
    return np.asarray(vectors + scalar_part * twice_cross + np.cross(vector_part, twice_cross))


def matrix_quaternions(matrices: FloatArray) -> FloatArray:
    """(N, 4) unit quaternions of rotation matrices (N, 3, 3), from the largest of ``w``, ``x``,
    ``y``, ``z`` for each matrix (Shepperd's method: no division by a small number)."""
    m = np.asarray(matrices, dtype=np.float64).reshape(-1, 3, 3)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # 4 w^2, 4 x^2, 4 y^2, 4 z^2 (up to rounding): pick the largest per matrix
    squares = np.stack(
        (
            1.0 + trace,
            1.0 + 2.0 * m[:, 0, 0] - trace,
            1.0 + 2.0 * m[:, 1, 1] - trace,
            1.0 + 2.0 * m[:, 2, 2] - trace,
        ),
        axis=1,
    )
    largest = np.argmax(squares, axis=1)
    root = np.sqrt(np.maximum(squares[np.arange(m.shape[0]), largest], 1e-300))  # 2 |component|
    yz, zy = m[:, 1, 2], m[:, 2, 1]
    zx, xz = m[:, 2, 0], m[:, 0, 2]
    xy, yx = m[:, 0, 1], m[:, 1, 0]
    candidates = np.stack(
        (
            np.stack((zy - yz, xz - zx, yx - xy, root * root), axis=1),  # from w
            np.stack((root * root, xy + yx, xz + zx, zy - yz), axis=1),  # from x
            np.stack((xy + yx, root * root, yz + zy, xz - zx), axis=1),  # from y
            np.stack((xz + zx, yz + zy, root * root, yx - xy), axis=1),  # from z
        ),
        axis=1,
    )
    quaternions = candidates[np.arange(m.shape[0]), largest] / (2.0 * root[:, None])
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    return np.asarray(quaternions)
