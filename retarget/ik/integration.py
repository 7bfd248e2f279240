"""Floating-base integration (Section IV).

The solver integrates with pinocchio's ``integrate`` (the SE(3) exponential of the local twist
``[ν, ω] ΔT``). The paper's eq. (14) integrates position and orientation separately::

    p_t = p_{t-1} + R_{t-1} Δp̂,   R_t = R_{t-1} exp([Δr̂]^),   θ_t = θ_{t-1} + Δθ

The two agree to first order; they differ at second order by ``½ R (ω × ν) ΔT²`` in position
(tested: the difference shrinks with the square of the step). Functions here work on whole batches
of base poses (vectorised over rows) for the output grid.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]


def skew(v: FloatArray) -> FloatArray:
    """(..., 3) vectors -> (..., 3, 3) skew-symmetric matrices ``[v]^``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def so3_exp(omega: FloatArray) -> FloatArray:
    """Rodrigues' formula over a batch: (..., 3) rotation vectors [rad] -> (..., 3, 3).

    Compiled (``_native.so3_exp_rows``): the arithmetic of :func:`so3_exp_numpy`, bit for bit,
    without its temporaries and one BLAS call per 3x3 product (a problem's target tables
    exponentiate every step of every body: 15 x 7,000 rotations on LAFAN1).
    """
    omega = np.asarray(omega, dtype=float)
    rows = np.ascontiguousarray(omega.reshape(-1, 3))
    return np.asarray(_native().so3_exp_rows(rows)).reshape(omega.shape[:-1] + (3, 3))


def so3_exp_times(omega: FloatArray, rotations: FloatArray) -> FloatArray:
    """``so3_exp(omega) @ rotations`` for (N, 3) rotation vectors [rad] and (N, 3, 3) rotations,
    bit for bit, compiled (``_native.so3_exp_times_rows``)."""
    rows = np.ascontiguousarray(np.asarray(omega, dtype=float).reshape(-1, 3))
    turned = np.ascontiguousarray(np.asarray(rotations, dtype=float))
    return np.asarray(_native().so3_exp_times_rows(rows, turned))


def _native() -> Any:
    """The compiled module (imported here: ``retarget.ik.model`` users need not load it)."""
    from retarget.ik import _native as compiled  # type: ignore[attr-defined]  # compiled

    return compiled


def so3_exp_numpy(omega: FloatArray) -> FloatArray:
    """:func:`so3_exp` in numpy (the formula the compiled one follows; tests compare the two)."""
    omega = np.asarray(omega, dtype=float)
    theta = np.linalg.norm(omega, axis=-1)[..., None, None]
    K = skew(omega)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return np.asarray(eye + a * K + b * (K @ K))


def se3_exp(twist: FloatArray) -> tuple[FloatArray, FloatArray]:
    """SE(3) exponential over a batch: (..., 6) twists ``[ν, ω]`` -> (R (..., 3, 3), p (..., 3))."""
    twist = np.asarray(twist, dtype=float)
    nu, omega = twist[..., :3], twist[..., 3:]
    theta = np.linalg.norm(omega, axis=-1)[..., None, None]
    K = skew(omega)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    eye = np.broadcast_to(np.eye(3), K.shape)
    V = eye + b * K + c * (K @ K)
    return so3_exp(omega), np.einsum("...ij,...j->...i", V, nu)


def quaternion_to_matrix(quat_xyzw: FloatArray) -> FloatArray:
    """(..., 4) unit quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(quat_xyzw, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quaternion(R: FloatArray) -> FloatArray:
    """(..., 3, 3) rotation matrices -> (..., 4) quaternions (x, y, z, w) with w >= 0."""
    R = np.asarray(R, dtype=float)
    m = R.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    cand = np.stack(
        [
            1 + 2 * m[:, 0, 0] - tr,
            1 + 2 * m[:, 1, 1] - tr,
            1 + 2 * m[:, 2, 2] - tr,
            1 + tr,
        ],
        axis=1,
    )
    k = np.argmax(cand, axis=1)
    q = np.empty((m.shape[0], 4))
    s = np.sqrt(np.maximum(cand[np.arange(m.shape[0]), k], 1e-300)) * 2.0  # 4 * |component|
    for i in range(4):
        sel = k == i
        if not sel.any():
            continue
        ms, ss = m[sel], s[sel]
        if i == 3:
            q[sel] = np.stack(
                [
                    (ms[:, 2, 1] - ms[:, 1, 2]) / ss,
                    (ms[:, 0, 2] - ms[:, 2, 0]) / ss,
                    (ms[:, 1, 0] - ms[:, 0, 1]) / ss,
                    ss / 4,
                ],
                axis=1,
            )
        elif i == 0:
            q[sel] = np.stack(
                [
                    ss / 4,
                    (ms[:, 0, 1] + ms[:, 1, 0]) / ss,
                    (ms[:, 0, 2] + ms[:, 2, 0]) / ss,
                    (ms[:, 2, 1] - ms[:, 1, 2]) / ss,
                ],
                axis=1,
            )
        elif i == 1:
            q[sel] = np.stack(
                [
                    (ms[:, 0, 1] + ms[:, 1, 0]) / ss,
                    ss / 4,
                    (ms[:, 1, 2] + ms[:, 2, 1]) / ss,
                    (ms[:, 0, 2] - ms[:, 2, 0]) / ss,
                ],
                axis=1,
            )
        else:
            q[sel] = np.stack(
                [
                    (ms[:, 0, 2] + ms[:, 2, 0]) / ss,
                    (ms[:, 1, 2] + ms[:, 2, 1]) / ss,
                    ss / 4,
                    (ms[:, 1, 0] - ms[:, 0, 1]) / ss,
                ],
                axis=1,
            )
    q[q[:, 3] < 0] *= -1.0
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(R.shape[:-2] + (4,))


def integrate_paper(model: KinematicModel, q: FloatArray, dq: FloatArray) -> FloatArray:
    """Eq. (14): ``p + R Δp̂``, ``R exp([Δr̂]^)``, ``θ + Δθ`` (free-flyer); eq. (12) for a fixed base."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    out = q.copy()
    if model.floating_base:
        R = quaternion_to_matrix(q[3:7])
        out[:3] = q[:3] + R @ dq[:3]
        out[3:7] = matrix_to_quaternion(R @ so3_exp(dq[3:6]))
    out[model.joint_q_index] = q[model.joint_q_index] + dq[model.joint_v_index]
    return out


def integrate_base_batch(
    positions: FloatArray, rotations: FloatArray, twists: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Pinocchio's free-flyer integration over a batch: ``M ⊕ twist = M exp6(twist)``.

    Args:
        positions: (K, 3) base positions [m].
        rotations: (K, 3, 3) base orientations.
        twists: (K, 6) local twists ``[ν, ω]`` (already multiplied by the time step).

    Returns:
        (positions (K, 3), rotations (K, 3, 3)) after integration.
    """
    dR, dp = se3_exp(twists)
    new_p = positions + np.einsum("kij,kj->ki", rotations, dp)
    return new_p, rotations @ dR
