"""Rotation matrices in numpy, vectorised over frames: log, exp, geodesics, smoothing.

Only what the mapping needs, without scipy (``scipy.spatial`` alone costs about a second of import
time). Every function takes stacks of (..., 3, 3) rotation matrices or (..., 3) rotation vectors
(axis times angle [rad]).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def transposed(rotations: FloatArray) -> FloatArray:
    """(..., 3, 3) inverses of rotation matrices (their transposes)."""
    return np.swapaxes(rotations, -1, -2)


def skew(vectors: FloatArray) -> FloatArray:
    """(..., 3, 3) cross-product matrices ``[v]_x`` of (..., 3) vectors."""
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def exp_rotations(vectors: FloatArray) -> FloatArray:
    """Rotation matrices of rotation vectors (Rodrigues' formula).

    Args:
        vectors: (..., 3) axis times angle [rad].

    Returns:
        (..., 3, 3) rotations.
    """
    vectors = np.asarray(vectors, dtype=float)
    angle = np.linalg.norm(vectors, axis=-1)[..., None, None]
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    k = skew(vectors)
    identity = np.broadcast_to(np.eye(3), k.shape)
    return np.asarray(identity + a * k + b * (k @ k))


def quaternions_from_rotations(rotations: FloatArray) -> FloatArray:
    """Unit quaternions ``(x, y, z, w)`` with ``w >= 0`` of rotation matrices.

    Shepperd's method: each matrix uses the best-conditioned of four formulas.

    Args:
        rotations: (..., 3, 3) rotations.

    Returns:
        (..., 4) quaternions.
    """
    r = np.asarray(rotations, dtype=float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack(
        [
            np.stack(
                [
                    1.0 + m00 - m11 - m22,
                    r[..., 0, 1] + r[..., 1, 0],
                    r[..., 0, 2] + r[..., 2, 0],
                    r[..., 2, 1] - r[..., 1, 2],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    r[..., 0, 1] + r[..., 1, 0],
                    1.0 - m00 + m11 - m22,
                    r[..., 1, 2] + r[..., 2, 1],
                    r[..., 0, 2] - r[..., 2, 0],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    r[..., 0, 2] + r[..., 2, 0],
                    r[..., 1, 2] + r[..., 2, 1],
                    1.0 - m00 - m11 + m22,
                    r[..., 1, 0] - r[..., 0, 1],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    r[..., 2, 1] - r[..., 1, 2],
                    r[..., 0, 2] - r[..., 2, 0],
                    r[..., 1, 0] - r[..., 0, 1],
                    1.0 + trace,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    best = np.argmax(np.stack([m00, m11, m22, trace], axis=-1), axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., 3:4] < 0.0, -q, q))


def log_rotations(rotations: FloatArray) -> FloatArray:
    """Rotation vectors of rotation matrices, angles in ``[0, pi]``.

    Args:
        rotations: (..., 3, 3) rotations.

    Returns:
        (..., 3) axis times angle [rad].
    """
    q = quaternions_from_rotations(rotations)
    sine = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sine, q[..., 3:4])
    small = sine < 1e-8
    factor = np.where(small, 2.0 / np.maximum(q[..., 3:4], 1e-12), angle / np.where(small, 1, sine))
    return np.asarray(factor * q[..., :3])


def rotation_angles(rotations: FloatArray) -> FloatArray:
    """(...) rotation angles [rad] of (..., 3, 3) rotations, in ``[0, pi]``."""
    return np.asarray(np.linalg.norm(log_rotations(rotations), axis=-1))


def along_geodesic(start: FloatArray, stop: FloatArray, weight: FloatArray) -> FloatArray:
    """Rotations from ``start`` (weight 0) to ``stop`` (weight 1) along the shortest arc.

    Args:
        start: (N, 3, 3) or (3, 3) rotations.
        stop: (N, 3, 3) or (3, 3) rotations.
        weight: (N,) weights (outside [0, 1] extrapolates).

    Returns:
        (N, 3, 3) ``start @ exp(weight * log(start^T stop))``.
    """
    step = log_rotations(transposed(start) @ stop)
    weight = np.asarray(weight, dtype=float)
    return np.asarray(start @ exp_rotations(weight[:, None] * step))


def rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """The smallest rotation taking direction ``a`` to direction ``b``.

    Args:
        a: (3,) a non-zero vector.
        b: (3,) a non-zero vector.

    Returns:
        (3, 3) rotation ``R`` with ``R a / |a| = b / |b|`` (a half turn about an axis normal to
        ``a`` when they are opposite).
    """
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    axis = np.cross(a, b)
    sine, cosine = float(np.linalg.norm(axis)), float(np.dot(a, b))
    if sine < 1e-12:
        if cosine > 0.0:
            return np.eye(3)
        normal = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        return np.asarray(exp_rotations(np.pi * normal / np.linalg.norm(normal)))
    return np.asarray(exp_rotations(axis / sine * np.arctan2(sine, cosine)))


def smooth_rotations(rotations: FloatArray, width: int) -> FloatArray:
    """Centred moving average of a rotation sequence, taken in the tangent space of each frame.

    Each frame is replaced by ``R_k exp(mean_j log(R_k^T R_j))`` over its window (edges use the
    frames available): one step of the Karcher mean, exact to second order for the small spreads
    of a short window.

    Args:
        rotations: (N, 3, 3) rotations.
        width: window length in frames (odd; 1 or less returns a copy).

    Returns:
        (N, 3, 3) smoothed rotations.
    """
    count = rotations.shape[0]
    if width <= 1 or count < 2:
        return np.array(rotations, copy=True)
    half = width // 2
    offsets = np.arange(-half, half + 1)
    index = np.arange(count)[:, None] + offsets[None, :]
    valid = (index >= 0) & (index < count)
    neighbours = rotations[np.clip(index, 0, count - 1)]
    relative = log_rotations(transposed(rotations)[:, None] @ neighbours)
    mean = np.sum(relative * valid[..., None], axis=1) / valid.sum(axis=1)[:, None]
    return np.asarray(rotations @ exp_rotations(mean))
