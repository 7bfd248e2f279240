"""The paper's two baselines, fixed step duration ``T`` (Section II): their QPs in Python over the
rows the compiled core stacks (:meth:`retarget.ik.native_step.CompiledStep.rows`).

``conventional`` (eq. 6)
    slack on every level (``α₁ ≫ α₂``), the velocity limits over ``T`` and the position limits as
    bounds.
``pseudoinverse`` (eq. 3)
    the classic null-space projection, no inequalities.

With a control period ``T_s`` the step lasts ``n T_s`` (eq. 10, :func:`discretize`) and ``Δq`` is
modulated by ``n T_s / T`` (eq. 11) unless ``modulation=False``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from retarget.ik import qp
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import LevelRows
from retarget.ik.settings import SolverSettings, SolverState
from retarget.ik.timing import discretize_step

FloatArray = npt.NDArray[np.float64]
_INF = math.inf


def discretize(T: float, settings: SolverSettings, state: SolverState) -> tuple[int, float, float]:
    """(n, n T_s, modulation factor) for a step duration ``T`` [s] (eqs. 10-11); with
    ``carry_rounding`` the cumulative time in ``state`` is rounded (and updated)."""
    Ts = settings.control_period
    if Ts is None:
        return 1, T, 1.0
    if settings.carry_rounding:
        state.qp_time += T
        target_ticks = discretize_step(state.qp_time, Ts, minimum=0)
        ticks = max(1, target_ticks - state.grid_ticks)
        state.grid_ticks += ticks
    else:
        ticks = discretize_step(T, Ts)
    duration = ticks * Ts
    return ticks, duration, duration / T if settings.modulation else 1.0


def position_bounds(
    model: KinematicModel, theta: FloatArray, settings: SolverSettings
) -> tuple[FloatArray, FloatArray]:
    """Bounds of ``Δθ``: ``γ`` times the distance to the position limits, within the trust region
    ``max_joint_step``."""
    lim = model.limits
    gain = settings.position_limit_gain
    lower, upper = gain * (lim.lower - theta), gain * (lim.upper - theta)
    step = settings.max_joint_step
    if step is not None:
        lower = np.minimum(np.maximum(lower, -step), np.maximum(upper, -step))
        upper = np.maximum(np.minimum(upper, step), lower)
    return lower, upper


def solve_conventional(
    model: KinematicModel,
    Q: FloatArray,
    l1: LevelRows,
    l2: LevelRows,
    theta: FloatArray,
    T: float,
    settings: SolverSettings,
) -> FloatArray:
    """Eq. 6: ``Δq`` [rad or m] of the fixed-``T`` QP with a slack on every level (zeros when the
    QP has no solution)."""
    s = settings
    nv = model.nv
    p1, p2 = l1.A.shape[0], l2.A.shape[0]
    n = nv + p1 + p2
    H = np.zeros((n, n))
    f = np.zeros(n)
    H[np.arange(nv), np.arange(nv)] = Q
    for lvl, alpha in ((l1, s.level1_slack_weight), (l2, s.slack_weight)):
        if lvl.J.shape[0]:
            WJ = (alpha * lvl.weights)[:, None] * lvl.J
            H[:nv, :nv] += lvl.J.T @ WJ
            f[:nv] -= WJ.T @ (lvl.increment + lvl.feedback * T)
    if p1:
        H[nv : nv + p1, nv : nv + p1] += s.level1_slack_weight * np.eye(p1)
    if p2:
        H[nv + p1 :, nv + p1 :] += s.slack_weight * np.eye(p2)
    C = np.zeros((p1 + p2, n))
    C[:p1, :nv] = l1.A
    C[p1:, :nv] = l2.A
    C[:, nv:] = -np.eye(p1 + p2)
    upper = np.concatenate([l1.b, l2.b]) * T + np.concatenate([l1.c, l2.c])
    lower = np.full(p1 + p2, -_INF)
    x_lower = np.full(n, -_INF)
    x_upper = np.full(n, _INF)
    lo, hi = position_bounds(model, theta, s)
    vel = model.limits.velocity * T
    lo, hi = np.maximum(lo, -vel), np.minimum(hi, vel)
    lo = np.minimum(lo, hi)
    x_lower[model.joint_v_index] = lo
    x_upper[model.joint_v_index] = hi
    if s.root_velocity_limit is not None:
        root = np.full(model.root_nv, s.root_velocity_limit)
        if s.root_angular_velocity_limit is not None:
            root[3:] = s.root_angular_velocity_limit
        x_lower[: model.root_nv] = -root * T
        x_upper[: model.root_nv] = root * T
    x_lower[nv:] = 0.0
    sol = qp.solve(qp.QPProblem(H, f, C, lower, upper, x_lower, x_upper), s.qp_solver)
    if sol.found and sol.x is not None:
        return np.asarray(sol.x[:nv])
    return np.zeros(nv)


def solve_pseudoinverse(Q: FloatArray, l1: LevelRows, l2: LevelRows, T: float) -> FloatArray:
    """Eq. 3: ``Δq`` of the ``Q``-weighted pseudo-inverse with level 2 in level 1's null space."""
    nv = Q.size
    Qinv = 1.0 / Q
    r1 = l1.increment + l1.feedback * T
    r2 = l2.increment + l2.feedback * T
    if l1.J.shape[0]:
        J1p = _weighted_pinv(l1.J, Qinv)
        dq1 = J1p @ r1
        N1 = np.eye(nv) - J1p @ l1.J
    else:
        dq1 = np.zeros(nv)
        N1 = np.eye(nv)
    if not l2.J.shape[0]:
        return np.asarray(dq1)
    J2h = l2.J @ N1
    return np.asarray(dq1 + N1 @ (_weighted_pinv(J2h, Qinv) @ (r2 - l2.J @ dq1)))


def _weighted_pinv(J: FloatArray, Qinv: FloatArray, damping: float = 1e-10) -> FloatArray:
    """``Q⁻¹Jᵀ(JQ⁻¹Jᵀ)⁻¹`` (eq. 4), lightly damped for rank-deficient ``J``."""
    JQ = J * Qinv[None, :]
    G = JQ @ J.T
    G[np.diag_indices_from(G)] += damping * max(1.0, float(np.trace(G)) / max(G.shape[0], 1))
    return np.asarray(np.linalg.solve(G, JQ).T)
