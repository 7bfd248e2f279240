"""Prioritized IK steps: the paper's time-space decoupled QP (eq. 7) and its two baselines.

One call of :meth:`PrioritizedIK.step` advances the robot by one sample of the desired path. Methods:

``decoupled`` (eq. 7)
    ``x = [Δq, T]``: level 1 hard (``J₁Δq = Δr₁ + K₁e₁T``, ``A₁Δq ≤ b₁T``), level 2 soft, the step
    duration ``T`` free with ``ε ≤ T ≤ T_max``; velocity limits scale with ``T``, position limits do not
    (the generalized bounds). The level-2 equality slack ``w₀ = J₂Δq − Δr₂ − K₂e₂T`` is eliminated
    analytically into the cost ``α‖w₀‖²`` (same optimum, fewer variables); level-2 inequality slacks
    ``w₁ ≥ 0`` stay variables. Cost ``ΔqᵀQΔq + βT² + α‖w‖²``. If level 1 is infeasible even with free
    ``T`` the step is solved again with level 1 as a heavily weighted slack (``level1_slack_weight``);
    such steps are flagged ``fallback`` (SPEC §1), never raised.
    Then, unless disabled, a *corrective* solve at the same instant (``Δr = 0``, the full remaining
    error as right-hand side, no time added) removes the linearisation remainder of level 1.
``conventional`` (eq. 6)
    fixed ``T``; slack on every level (``α₁ ≫ α₂``).
``pseudoinverse`` (eq. 3)
    fixed ``T``; the classic null-space projection, no inequalities.

Fast paths (same optimum, less work; each is checked and falls back to the general solve):
a step at the nominal pace with no inequality binding is solved in closed form
(:meth:`PrioritizedIK._solve_nominal`); otherwise the QP carries only the velocity rows of joints
that can bind (:meth:`PrioritizedIK._solve_screened`); the corrective solve is a bounded closed form
(:meth:`PrioritizedIK._min_norm_within_bounds`); the step midpoint comes from the cubic Hermite of the
two step ends (:meth:`PrioritizedIK._midpoint`).

Discrete-time control (Section III): with a control period ``T_s`` the QP's ``T`` becomes ``n T_s``
(eq. 10) and ``Δq`` is modulated by ``n T_s / T`` (eq. 11) unless ``modulation=False``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.linalg.lapack import dposv, dpotrf, dpotrs

from retarget.errors import ConfigurationError
from retarget.ik import qp
from retarget.ik.constraints import FramePointHeightDamper, InequalityConstraint
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import CompiledStep, compiled_step
from retarget.ik.path import LevelLayout, StepResult
from retarget.ik.settings import METHODS, Method, SolverSettings, SolverState
from retarget.ik.tasks import FrameTask, PostureTask, Task
from retarget.ik.timing import discretize_step

__all__ = [
    "METHODS",
    "LevelLayout",
    "Method",
    "PrioritizedIK",
    "SolverSettings",
    "SolverState",
    "StepResult",
]

FloatArray = npt.NDArray[np.float64]
_INF = math.inf
#: C-level reductions (ndarray.all/any/max go through Python wrappers; same results)
_count = np.count_nonzero
_max = np.maximum.reduce
#: Bound excess accepted (then clipped) in the closed-form corrective step [rad].
_BOUND_TOLERANCE = 1e-10
#: Rounds of holding joints at their bounds in the closed-form corrective step.
_BOUND_ROUNDS = 3
#: A joint's velocity rows stay in the next QP while it moves above this fraction of its limit.
_WATCH_FRACTION = 0.25
#: Trust region, relative to ``max_joint_step``, of the retry of a step whose level 1 is out of reach.
_TRUST_WIDENING = 4.0


class _Level:
    """Stacked rows of one level at the current configuration (a slotted class: built 3-4 times a
    step)."""

    __slots__ = ("J", "increment", "feedback", "weights", "A", "b", "error", "c")

    def __init__(
        self,
        J: FloatArray,
        increment: FloatArray,
        feedback: FloatArray,
        weights: FloatArray,
        A: FloatArray,
        b: FloatArray,
        error: FloatArray | None = None,
        c: FloatArray | None = None,
    ) -> None:
        self.J = J  # (m, nv)
        self.increment = increment  # Δr (m,)
        self.feedback = feedback  # K e (m,) [per second]
        self.weights = weights  # (m,)
        self.A = A  # (p, nv) inequality rows A Δq ≤ b T + c
        self.b = b  # (p,)
        self.error = error  # e (m,)
        self.c = c  # (p,) constant part of the bound (None: 0)


class PrioritizedIK:
    """A two-level prioritized IK over a :class:`KinematicModel`.

    Set every task's targets for samples ``k`` and ``k + 1`` (``task.set_target``), then call
    :meth:`step` with ``q_k``; integrate the returned increment with ``model.integrate``.

    Args:
        model: the robot.
        level1: hard tasks (feet, end effector).
        level2: soft tasks (hands, pelvis, posture...).
        inequalities: level-1 (hard) constraints ``A Δq ≤ b T``.
        soft_inequalities: level-2 constraints ``A Δq ≤ b T + w₁``.
        settings: solver parameters.
    """

    def __init__(
        self,
        model: KinematicModel,
        level1: Sequence[Task],
        level2: Sequence[Task] = (),
        *,
        inequalities: Sequence[InequalityConstraint] = (),
        soft_inequalities: Sequence[InequalityConstraint] = (),
        settings: SolverSettings | None = None,
    ) -> None:
        self.model = model
        self.level1 = list(level1)
        self.level2 = list(level2)
        self.inequalities = list(inequalities)
        self.soft_inequalities = list(soft_inequalities)
        self.settings = settings or SolverSettings()
        qp.check_qp_solver(self.settings.qp_solver)
        names = [n for t in self.level1 + self.level2 for n in t.error_names]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"task error names must be unique: {names}")
        nv = model.nv
        #: tangent size (model.nv is a property over pinocchio; read once)
        self._nv = nv
        self._Q = np.full(nv, float(self.settings.regularization))
        self._Q[: model.root_nv] = float(self.settings.root_regularization)
        self._Qinv = 1.0 / self._Q
        self._end_level: _Level | None = None
        #: the shortcut midpoint can verify every level-1 inequality (sole corners) cheaply
        self._heights_checkable = all(
            isinstance(c, FramePointHeightDamper) and c.geometric for c in self.inequalities
        )
        self._end_level_exact = False
        #: largest level-1 error the last corrective solve started from [m or rad]
        self._level1_error = 0.0
        #: configuration at which the last corrective solve evaluated level 1 (see _compose)
        self._corrected_at = model.neutral_configuration()
        self._v_index = model.joint_v_index
        self._q_index = model.joint_q_index
        self._layouts: dict[int, LevelLayout] = {}
        headroom = (
            self.settings.corrective_headroom
            if (self.settings.corrective_solve and self.level1)
            else 0.0
        )
        #: velocity limits the main QP uses (part of each kept free for the corrective solve) [rad/s]
        self._qp_velocity = model.limits.velocity * (1.0 - headroom)
        #: what the solver carries from one step to the next (see SolverState)
        self.state = SolverState(velocity_watch=np.ones(self._v_index.size, dtype=bool))
        self._postures = [t for t in self.tasks if isinstance(t, PostureTask)]
        #: the compiled step of this solver (built at the first decoupled step; None: not
        #: available, the Python step runs)
        self._compiled: CompiledStep | None = None
        self._compiled_built = False
        self.reset_timing()

    # ------------------------------------------------------------------ bookkeeping
    def reset_timing(self) -> None:
        """Forget the carried rounding remainder (start of a new path)."""
        self.state.qp_time = 0.0
        self.state.grid_ticks = 0

    @property
    def tasks(self) -> list[Task]:
        """All tasks, level 1 first."""
        return self.level1 + self.level2

    def task_levels(self) -> dict[str, int]:
        """Error name -> level, for reports."""
        out: dict[str, int] = {}
        for level, tasks in ((1, self.level1), (2, self.level2)):
            for t in tasks:
                for n in t.error_names:
                    out[n] = level
        return out

    # ------------------------------------------------------------------ the step
    def step(self, q: FloatArray, min_step_duration: float | None = None) -> StepResult:
        """Advance one path sample from configuration ``q``.

        Args:
            q: configuration at the start of the step.
            min_step_duration: ``ε`` for this step [s] (None: the settings' value).
        """
        if self.settings.method == "decoupled":
            if not self._compiled_built:
                self._compiled = compiled_step(self)
                self._compiled_built = True
            if self._compiled is not None:
                epsilon = (
                    self.settings.min_step_duration
                    if min_step_duration is None
                    else min_step_duration
                )
                return self._compiled.step(q, epsilon)
        model = self.model
        model.update(q)
        for posture in self._postures:
            posture.observe(q)
        errors: dict[str, float] = {}
        lvl1 = self._stack(self.level1, self.inequalities, errors)
        lvl2 = self._stack(self.level2, self.soft_inequalities, errors)
        theta = q[self._q_index]
        method = self.settings.method
        start = time.perf_counter()
        qp_count = 1
        fallback = False
        if method == "decoupled":
            epsilon = (
                self.settings.min_step_duration if min_step_duration is None else min_step_duration
            )
            dq, T, fallback, extra = self._solve_decoupled(lvl1, lvl2, theta, epsilon)
            qp_count += extra
        elif method == "conventional":
            T = self.settings.fixed_step_duration
            dq = self._solve_conventional(lvl1, lvl2, theta, T)
        else:
            T = self.settings.fixed_step_duration
            dq = self._solve_pseudoinverse(lvl1, lvl2, T)
        ticks, duration, factor = self._discretize(T)
        applied = dq * factor
        if method == "decoupled" and self.settings.corrective_solve and self.level1:
            extend = self.settings.corrective_extends_time and self.settings.control_period is None
            self._end_level = None
            converged = False
            for _ in range(self.settings.corrective_iterations):
                correction = self.correct(q, applied, None if extend else duration)
                if correction is None:  # level 1 met, or no correction fits within the bounds
                    break
                self._end_level_exact = False  # a correction followed the last evaluation
                applied = self._compose(q, self._corrected_at, correction)
                qp_count += 1
                # Newton converges quadratically: after a correction this small the remainder is
                # far below the tolerance, and checking it would cost another FK pass
                if float(_max(np.abs(correction))) < self.settings.corrective_converged_step:
                    converged = True
                    break
            miss = self.settings.level1_miss
            if miss is not None and not converged and self._level1_error > miss:
                # the corrections did not converge (an extreme move: the linearised step found
                # level 1 reachable, the robot cannot reach it): reported like a fallback
                fallback = True
            if self.settings.soft_correction and self.level2:
                # one more Newton step with the soft tasks in the cost (level 1 stays exact)
                correction = self.correct(
                    q, applied, None if extend else duration, include_soft=True
                )
                if correction is not None:
                    applied = self._compose(q, self._corrected_at, correction)
                    qp_count += 1
            midpoint = None
            if extend and self.settings.midpoint_correction:
                midpoint = self._midpoint(q, lvl1, applied)
                qp_count += 1
            if extend:
                # the step takes the time its corrected increment needs at the velocity limits
                a = applied[self._v_index]
                if midpoint is None:
                    peak = np.abs(a)
                else:  # quadratic through the midpoint: speed extremes at the step ends
                    m = midpoint[self._v_index]
                    peak = np.maximum(np.abs(4.0 * m - a), np.abs(3.0 * a - 4.0 * m))
                needed = peak / self.model.limits.velocity
                duration = max(duration, float(_max(needed)) if needed.size else duration)
            solve_time = time.perf_counter() - start
            return StepResult(
                applied, T, duration, ticks, fallback, errors, solve_time, qp_count, midpoint
            )
        solve_time = time.perf_counter() - start
        return StepResult(applied, T, duration, ticks, fallback, errors, solve_time, qp_count)

    def _compose(self, q: FloatArray, at: FloatArray, correction: FloatArray) -> FloatArray:
        """The increment from ``q`` once ``correction``, a tangent at ``at``, is applied there.

        A correction is a tangent at the configuration it was computed at (``q' = q ⊕ Δq``, the one
        the last :meth:`correct` evaluated, or a predicted midpoint); the increment from ``q`` is
        ``(q' ⊕ δ) ⊖ q``. For the free-flyer this is not
        ``Δq + δ``: the two differ by about ``½ |Δq_root| |δ|`` (a root turning 0.1 rad in a step
        and a 1 mrad correction leave ~0.05 mm at the feet), which made Newton converge only
        linearly and every step need a second correction to remove it.
        """
        model = self.model
        return model.difference(q, model.integrate(at, correction))

    def _midpoint(self, q: FloatArray, start: _Level, applied: FloatArray) -> FloatArray:
        """Tangent from ``q`` to the step's midpoint with level 1 met at the half-way targets.

        The straight line ``q ⊕ τΔq`` between two exact step ends bends away from a foot that stands
        still while the body moves (the second-order chord error, ~0.1-0.6 mm per step at 30 fps);
        the output grid then follows a quadratic through this corrected midpoint instead.

        Along ``q ⊕ τΔq`` the level-1 rows move as ``f(τ)`` with ``f'(τ) = J(τ) Δq`` (a one-parameter
        subgroup: the tangent is constant), so the cubic Hermite interpolation of ``f`` from the two
        step ends predicts the midpoint error without another kinematics pass:
        ``e(½) = (e₀ + e₁)/2 − (J₀ − J₁) Δq / 8`` (fourth-order remainder), corrected with the mean
        Jacobian. Where that shortcut does not hold (a sole corner near the floor, a joint bound, a
        different row layout at the two ends) a Newton correction at the midpoint is solved instead.
        """
        half = 0.5 * applied
        end = self._end_level
        if (
            end is not None
            and start.error is not None
            and end.error is not None
            and end.J.shape == start.J.shape
            and self._heights_checkable
        ):
            e_end = end.error if self._end_level_exact else 0.0
            e_mid = 0.5 * (start.error + e_end) - 0.125 * ((start.J - end.J) @ applied)
            J = 0.5 * (start.J + end.J)
            correction = self._min_norm(J, e_mid, self._Qinv)
            if correction is not None:
                # a tangent at the predicted midpoint q ⊕ Δq/2, composed there
                midpoint = self._compose(q, self.model.integrate(q, half), correction)
                lim = self.model.limits
                theta = q[self._q_index] + midpoint[self._v_index]
                if (
                    _count(theta >= lim.lower) == theta.size
                    and _count(theta <= lim.upper) == theta.size
                    and (
                        not (start.A.shape[0] or end.A.shape[0])
                        or self._clear_of_floor(q, midpoint)
                    )
                ):
                    return midpoint
        delta = self.correct(q, half, None, fraction=0.5)
        return half if delta is None else self._compose(q, self._corrected_at, delta)

    def _clear_of_floor(self, q: FloatArray, tangent: FloatArray) -> bool:
        """Every level-1 sole-corner constraint holds at ``q ⊕ tangent`` (placements only)."""
        self.model.update_placements(self.model.integrate(q, tangent))
        return all(
            float(c.heights(self.model).min()) >= c.security_distance  # type: ignore[attr-defined]
            for c in self.inequalities
        )

    # ------------------------------------------------------------------ building blocks
    def layout(self, tasks: Sequence[Task]) -> LevelLayout:
        """Row offsets, constant weights and error-norm groups of a level (computed once; the compiled
        step is built from it)."""
        key = id(tasks)
        cached = self._layouts.get(key)
        if cached is not None and cached.tasks == tasks:
            return cached
        offsets, weights, group_starts, group_names = [], [], [], []
        r = 0
        for task in tasks:
            offsets.append(r)
            rw = getattr(task, "row_weights", None)
            weights.append(task.weight * (np.ones(task.dim) if rw is None else np.asarray(rw)))
            if isinstance(task, FrameTask):
                pos = task.rows < 3
                if task.has_position:
                    group_starts.append(r)
                    group_names.append(f"{task.name}.position")
                if task.has_orientation:
                    group_starts.append(r + int(pos.sum()))
                    group_names.append(f"{task.name}.orientation")
            else:
                group_starts.append(r)
                group_names.append(task.name)
            r += task.dim
        layout = LevelLayout(
            tasks=list(tasks),
            offsets=offsets,
            size=r,
            weights=np.concatenate(weights) if weights else np.zeros(0),
            gains=np.concatenate([np.full(t.dim, t.gain) for t in tasks]) if tasks else np.zeros(0),
            group_starts=np.asarray(group_starts, dtype=np.intp),
            group_names=tuple(group_names),
            writers=[(t.write_rows, off) for t, off in zip(tasks, offsets, strict=True)],
        )
        self._layouts[key] = layout
        return layout

    def _stack(
        self,
        tasks: Sequence[Task],
        inequalities: Sequence[InequalityConstraint],
        errors: dict[str, float] | None,
        *,
        fraction: float | None = None,
    ) -> _Level:
        """Stack a level's rows at the current model state.

        With ``fraction`` the error is to the target interpolated at ``k + τ`` (1: the whole remaining
        error to sample ``k + 1``, as the corrective solve needs); None: to sample ``k``.
        """
        model = self.model
        nv = self._nv
        lay = self.layout(tasks)
        J = np.empty((lay.size, nv))
        e = np.empty(lay.size)
        r = np.empty(lay.size)
        for write_rows, off in lay.writers:
            write_rows(model, J, e, r, off, fraction)
        if errors is not None and lay.size and lay.group_starts.size:
            sq = np.add.reduceat(e * e, lay.group_starts)
            errors.update(zip(lay.group_names, np.sqrt(sq).tolist(), strict=True))
        if len(inequalities) == 1:  # the common case: no stacking
            A, b, c = inequalities[0].compute(model)
            if c is None:
                c = np.zeros(b.shape[0])
        else:
            As, bs, cs = [], [], []
            for constraint in inequalities:
                rows = constraint.compute(model)
                if rows.A.shape[0]:
                    As.append(rows.A)
                    bs.append(rows.b)
                    cs.append(rows.c if rows.c is not None else np.zeros_like(rows.b))
            A = np.vstack(As) if As else np.zeros((0, nv))
            b = np.concatenate(bs) if bs else np.zeros(0)
            c = np.concatenate(cs) if cs else np.zeros(0)
        return _Level(J, r, lay.gains * e, lay.weights, A, b, e, c)

    def _position_bounds(
        self, theta: FloatArray, gain: float, trust: float = 1.0
    ) -> tuple[FloatArray, FloatArray]:
        """Bounds of ``Δθ``: ``γ`` times the distance to the position limits, within the trust
        region ``trust × max_joint_step``."""
        lim = self.model.limits
        lower, upper = gain * (lim.lower - theta), gain * (lim.upper - theta)
        step = self.settings.max_joint_step
        if step is not None:
            step *= trust
            lower = np.minimum(np.maximum(lower, -step), np.maximum(upper, -step))
            upper = np.maximum(np.minimum(upper, step), lower)
        return lower, upper

    def _discretize(self, T: float) -> tuple[int, float, float]:
        """(n, n T_s, modulation factor) for a QP step duration ``T`` (eqs. 10-11)."""
        Ts = self.settings.control_period
        if Ts is None:
            return 1, T, 1.0
        if self.settings.carry_rounding:
            self.state.qp_time += T
            target_ticks = discretize_step(self.state.qp_time, Ts, minimum=0)
            ticks = max(1, target_ticks - self.state.grid_ticks)
            self.state.grid_ticks += ticks
        else:
            ticks = discretize_step(T, Ts)
        duration = ticks * Ts
        factor = duration / T if self.settings.modulation else 1.0
        return ticks, duration, factor

    # ------------------------------------------------------------------ eq. (7)
    def _solve_decoupled(
        self, l1: _Level, l2: _Level, theta: FloatArray, epsilon: float
    ) -> tuple[FloatArray, float, bool, int]:
        s = self.settings
        nv = self._nv
        p2 = l2.A.shape[0]
        n = nv + 1 + p2
        iT = nv
        H = np.zeros((n, n))
        f = np.zeros(n)
        H.flat[: nv * (n + 1) : n + 1] = self._Q
        H[iT, iT] = s.time_weight
        if l2.J.shape[0]:
            W = s.slack_weight * l2.weights
            WJ = W[:, None] * l2.J
            H[:nv, :nv] += l2.J.T @ WJ
            if s.feedback == "T":
                # eq. 7 as written: J₂Δq = Δr₂ + K₂e₂T + w₀ (T has a column -K₂e₂)
                WKe = W * l2.feedback
                cross = -(l2.J.T @ WKe)
                H[:nv, iT] += cross
                H[iT, :nv] += cross
                H[iT, iT] += float(l2.feedback @ WKe)
                f[:nv] -= WJ.T @ l2.increment
                f[iT] += float(WKe @ l2.increment)
            else:
                # K₂e₂ε: the feedback of a step taken at the nominal pace, so that a persistent
                # soft-task error does not make a longer step cheaper (T grows only for the limits)
                f[:nv] -= WJ.T @ (l2.increment + l2.feedback * epsilon)
        if p2:
            H[nv + 1 :, nv + 1 :] += s.slack_weight * np.eye(p2)
        x_lower = np.empty(n)
        x_upper = np.empty(n)
        x_lower[:nv] = -_INF
        x_upper[:nv] = _INF
        lo, hi = self._position_bounds(theta, s.position_limit_gain)
        x_lower[self._v_index] = lo
        x_upper[self._v_index] = hi
        x_lower[iT] = epsilon
        x_upper[iT] = max(s.max_step_duration, epsilon)
        x_lower[nv + 1 :] = 0.0
        x_upper[nv + 1 :] = _INF
        if (
            self.state.try_nominal
            and s.feedback == "epsilon"
            and not p2
            and s.root_velocity_limit is None
        ):
            dq = self._solve_nominal(H, f, l1, lo, hi, epsilon)
            if dq is not None:
                return dq, epsilon, False, 0
        x, count = self._solve_screened(H, f, l1, l2, x_lower, x_upper, epsilon)
        # a step slowed by a limit is mostly followed by another: try the closed form again only
        # once the QP finds a step at the nominal pace
        self.state.try_nominal = x is not None and float(x[iT]) <= epsilon * (1.0 + 1e-9)
        if x is not None:
            return x[:nv], float(x[iT]), False, count - 1
        if s.max_joint_step is not None:
            # level 1 may be out of reach only within the trust region (a leg driven onto its
            # stops that needs one larger move): meeting level 1 comes before the trust region
            lo, hi = self._position_bounds(theta, s.position_limit_gain, _TRUST_WIDENING)
            x_lower[self._v_index] = lo
            x_upper[self._v_index] = hi
            x, extra = self._solve_screened(H, f, l1, l2, x_lower, x_upper, epsilon)
            count += extra
            if x is not None:
                return x[:nv], float(x[iT]), False, count - 1
        # Level 1 infeasible even with free T: level 1 as a heavily weighted slack.
        m1 = l1.J.shape[0]
        if m1:
            M1 = np.hstack([l1.J, -l1.feedback[:, None]])
            W1M = (s.level1_slack_weight * l1.weights)[:, None] * M1
            H[: nv + 1, : nv + 1] += M1.T @ W1M
            f[: nv + 1] -= W1M.T @ l1.increment
        soft = _Level(np.zeros((0, nv)), np.zeros(0), np.zeros(0), np.zeros(0), l1.A, l1.b, c=l1.c)
        x, extra = self._solve_screened(H, f, soft, l2, x_lower, x_upper, epsilon)
        if x is not None:
            return x[:nv], float(x[iT]), True, count + extra - 1
        # Nothing admissible (inconsistent hard inequalities): stand still, slowest allowed step.
        return np.zeros(nv), epsilon, True, count + extra - 1

    def _solve_nominal(
        self,
        H: FloatArray,
        f: FloatArray,
        l1: _Level,
        lower: FloatArray,
        upper: FloatArray,
        epsilon: float,
    ) -> FloatArray | None:
        """Eq. 7 in closed form for a step at the nominal pace, when no inequality binds.

        With ``K e ε`` feedback and no soft inequalities, ``T`` appears only in ``βT²`` and in the
        inequalities. Dropping every inequality but ``T ≥ ε`` leaves a separable problem: ``T = ε``
        and the level-1-constrained least-squares ``Δq`` (one Cholesky and a Schur complement). If
        that point satisfies every inequality (position and velocity bounds, level-1 constraints),
        it is the optimum of the full QP, which is then not needed — the case of most steps.

        Returns:
            ``Δq``, or None when an inequality would be violated (or level 1 is rank deficient).
        """
        nv = self._nv
        J1 = l1.J
        chol, info = dpotrf(H[:nv, :nv])
        if info != 0:
            return None
        rhs = np.empty((nv, 1 + J1.shape[0]))
        rhs[:, 0] = -f[:nv]
        rhs[:, 1:] = J1.T
        X, info = dpotrs(chol, rhs)
        if info != 0:
            return None
        free, HJ = X[:, 0], X[:, 1:]  # H⁻¹(-f), H⁻¹J₁ᵀ
        if J1.shape[0]:
            target = l1.increment + l1.feedback * epsilon
            _, lam, info = dposv(J1 @ HJ, target - J1 @ free)
            if info != 0:
                return None
            dq = free + HJ @ lam
        else:
            dq = free
        dtheta = dq[self._v_index]
        reach = self._qp_velocity * epsilon
        if not (
            _count(dtheta >= lower) == dtheta.size
            and _count(dtheta <= upper) == dtheta.size
            and _count(np.abs(dtheta) <= reach) == dtheta.size
            and (
                not l1.A.shape[0]
                or _count(l1.A @ dq <= l1.b * epsilon + _constant(l1)) == l1.A.shape[0]
            )
        ):
            return None
        self.state.velocity_watch = np.abs(dtheta) > _WATCH_FRACTION * reach
        return np.asarray(dq)

    def _solve_screened(
        self,
        H: FloatArray,
        f: FloatArray,
        l1: _Level,
        l2: _Level,
        x_lower: FloatArray,
        x_upper: FloatArray,
        epsilon: float,
    ) -> tuple[FloatArray | None, int]:
        """Solve eq. 7 with only the velocity rows that can bind, adding any the solution violates.

        Most joints move far below their velocity limit, and every row costs the dual solver's
        set-up. The QP without the rows of the other joints is a relaxation, so its optimum is the
        full problem's optimum as soon as it satisfies the left-out rows (and the relaxation being
        infeasible proves the full problem infeasible). Rows come from the joints near their limit
        in the previous step, plus those a solution violates (then solved again).

        Returns:
            (solution or None, number of QPs solved).
        """
        s = self.settings
        nv = self._nv
        watch = self.state.velocity_watch
        count = 0
        while True:
            rows, lower, upper = self._decoupled_rows(l1, l2, H.shape[0], epsilon, watch)
            sol = qp.solve(qp.QPProblem(H, f, rows, lower, upper, x_lower, x_upper), s.qp_solver)
            count += 1
            if not (sol.found and sol.x is not None):
                return None, count
            x = sol.x
            speed = np.abs(x[self._v_index])
            reach = self._qp_velocity * x[nv]
            violated = (speed > reach * (1.0 + 1e-9)) & ~watch
            if not _count(violated):
                self.state.velocity_watch = speed > _WATCH_FRACTION * reach
                return x, count
            watch = watch | violated

    def _decoupled_rows(
        self, l1: _Level, l2: _Level, n: int, epsilon: float, watch: npt.NDArray[np.bool_]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Rows of eq. 7: level-1 equalities, velocity bounds (of the ``watch`` joints), inequalities
        (level 1, level 2), the level-2 inequality slacks."""
        s = self.settings
        nv = self._nv
        iT = nv
        m1 = l1.J.shape[0]
        p1 = l1.A.shape[0]
        p2 = l2.A.shape[0]
        joints = watch.nonzero()[0]
        w = joints.size
        root = self.model.root_nv if s.root_velocity_limit is not None else 0
        m = m1 + 2 * (w + root) + p1 + p2
        C = np.zeros((m, n))
        lower = np.empty(m)
        lower.fill(-_INF)
        upper = np.empty(m)
        upper.fill(_INF)
        if m1:
            C[:m1, :nv] = l1.J
            if s.feedback == "T":
                C[:m1, iT] = -l1.feedback
                lower[:m1] = l1.increment
                upper[:m1] = l1.increment
            else:  # K₁e₁ε: an unreachable level-1 target is infeasible, never a reason to wait
                rhs = l1.increment + l1.feedback * epsilon
                lower[:m1] = rhs
                upper[:m1] = rhs
        r = m1
        if w:  # Δθ − q̇⁺T ≤ 0 and Δθ + q̇⁺T ≥ 0
            r = _speed_rows(
                C, lower, upper, r, self._v_index[joints], self._qp_velocity[joints], iT
            )
        if root:
            limit = np.full(root, float(s.root_velocity_limit or 0.0))
            r = _speed_rows(C, lower, upper, r, np.arange(root), limit, iT)
        if p1:
            C[r : r + p1, :nv] = l1.A
            C[r : r + p1, iT] = -l1.b
            upper[r : r + p1] = _constant(l1)
            r += p1
        if p2:
            C[r : r + p2, :nv] = l2.A
            C[r : r + p2, iT] = -l2.b
            C[r : r + p2, nv + 1 : nv + 1 + p2] = -np.eye(p2)
            upper[r : r + p2] = _constant(l2)
        return C, lower, upper

    # ------------------------------------------------------------------ corrective solve
    def correct(
        self,
        q: FloatArray,
        applied: FloatArray,
        duration: float | None,
        *,
        include_soft: bool = False,
        fraction: float = 1.0,
    ) -> FloatArray | None:
        """The corrective solve: remove the remaining level-1 error at the same instant.

        ``Δr = 0``, the whole remaining error to sample ``k + 1`` as right-hand side, no time added:
        ``min δᵀQδ (+ α‖J₂δ − e₂'‖² with include_soft)  s.t.  J₁δ = e₁'``, within bounds that keep the
        whole step ``applied + δ`` inside the velocity limits over ``duration`` and inside the position
        limits. The equality-constrained optimum is tried first in closed form (the ``Q``-weighted
        pseudo-inverse, or one KKT solve with the soft tasks); the QP runs only when that optimum
        leaves the bounds or a hard inequality.

        Returns:
            ``δ`` to add to ``applied``, or None when nothing is to be corrected or no correction fits.
        """
        s = self.settings
        model = self.model
        q_next = model.integrate(q, applied)
        self._corrected_at = q_next
        model.update(q_next)
        nv = self._nv
        l1 = self._stack(self.level1, self.inequalities, None, fraction=fraction)
        assert l1.error is not None
        # the last step-end evaluation, for the midpoint (exact: no correction follows it)
        self._end_level = l1 if fraction == 1.0 else None
        largest = float(_max(np.abs(l1.error))) if l1.error.size else 0.0
        self._level1_error = largest
        self._end_level_exact = True
        if not include_soft and largest < s.corrective_tolerance:
            return None
        H = np.diag(self._Q) if include_soft else None
        f = np.zeros(nv)
        if include_soft and self.level2:
            assert H is not None
            for posture in self._postures:
                posture.observe(q_next)
            l2 = self._stack(self.level2, (), None, fraction=fraction)
            assert l2.error is not None
            WJ = (s.slack_weight * l2.weights)[:, None] * l2.J
            H += l2.J.T @ WJ
            f -= WJ.T @ l2.error
        theta = q_next[self._q_index]
        lim = model.limits
        vi = self._v_index
        dtheta = applied[vi]
        joint_lower = lim.lower - theta
        joint_upper = lim.upper - theta
        if duration is not None:  # what is left of the velocity budget over the step
            budget = lim.velocity * duration
            joint_lower = np.maximum(joint_lower, -budget - dtheta)
            joint_upper = np.minimum(joint_upper, budget - dtheta)
            if _count(joint_lower > joint_upper):
                return None
        m1 = l1.J.shape[0]
        p1 = l1.A.shape[0]
        # damper rows (b ≠ 0): what is left of this step's budget; geometric rows: the gap at q'
        if not p1:
            ineq_upper = np.zeros(0)
        elif _count(l1.b):
            ineq_upper = np.where(
                l1.b != 0.0,
                np.maximum(0.0, l1.b * (duration or 0.0) - l1.A @ applied),
                _constant(l1),
            )
        else:
            ineq_upper = _constant(l1)
        try:
            if include_soft:
                # [H J1ᵀ; J1 0] [δ; λ] = [-f; e1]
                kkt = np.zeros((nv + m1, nv + m1))
                kkt[:nv, :nv] = H
                kkt[:nv, nv:] = l1.J.T
                kkt[nv:, :nv] = l1.J
                delta = np.linalg.solve(kkt, np.concatenate([-f, l1.error]))[:nv]
                within = False
            else:
                bounded = self._min_norm_within_bounds(l1.J, l1.error, joint_lower, joint_upper)
                if bounded is None:
                    raise np.linalg.LinAlgError("no bounded closed-form correction")
                delta = bounded
                within = True  # the bounded closed form meets the bounds (to rounding)
            # accept bound excesses at rounding level (clipped away: their effect on J₁δ is nil)
            dj = delta[vi]
            if within:
                inside = True
            else:
                slack = _BOUND_TOLERANCE * (1.0 + np.abs(dj))
                inside = (
                    _count(dj >= joint_lower - slack) == dj.size
                    and _count(dj <= joint_upper + slack) == dj.size
                )
            if inside and (not p1 or _count(l1.A @ delta <= ineq_upper + 1e-12) == p1):
                delta[vi] = np.minimum(np.maximum(dj, joint_lower), joint_upper)
                return delta
        except np.linalg.LinAlgError:
            pass
        x_lower = np.full(nv, -_INF)
        x_upper = np.full(nv, _INF)
        x_lower[vi] = joint_lower
        x_upper[vi] = joint_upper
        C = np.vstack([l1.J, l1.A])
        lower = np.concatenate([l1.error, np.full(l1.A.shape[0], -_INF)])
        upper = np.concatenate([l1.error, ineq_upper])
        H = np.diag(self._Q) if H is None else H
        sol = qp.solve(qp.QPProblem(H, f, C, lower, upper, x_lower, x_upper), s.qp_solver)
        return sol.x if sol.found else None

    @staticmethod
    def _min_norm(J: FloatArray, error: FloatArray, Qinv: FloatArray) -> FloatArray | None:
        """``Q⁻¹Jᵀ(JQ⁻¹Jᵀ)⁻¹ e``: the ``Q``-weighted least-norm ``δ`` with ``J δ = e`` (None: ``J``
        not of full row rank)."""
        JQ = J * Qinv
        _, y, info = dposv(JQ @ J.T, error)  # SPD when J has full row rank
        return None if info != 0 else np.asarray(JQ.T @ y)

    def _min_norm_within_bounds(
        self, J: FloatArray, error: FloatArray, lower: FloatArray, upper: FloatArray
    ) -> FloatArray | None:
        """``δ`` with ``J δ = e``, the joints within ``lower..upper``, of small ``Q``-norm.

        The ``Q``-weighted pseudo-inverse; a joint it would push past a bound is held at that bound
        and the rest solved again (a few rounds), so a knee resting on its limit does not send the
        correction to the QP. The result meets level 1 and the bounds exactly; it is the QP's
        optimum unless a held joint would rather leave its bound, which only changes the null-space
        part of a correction of a few mrad.

        Returns:
            ``δ``, or None (rank-deficient after holding joints, or more rounds needed).
        """
        nv = self._nv
        vi = self._v_index
        delta = self._min_norm(J, error, self._Qinv)
        if delta is None:
            return None
        dj = delta[vi]
        slack = _BOUND_TOLERANCE * (1.0 + np.abs(dj))
        # accept bound excesses at rounding level (the caller clips them)
        if _count(dj >= lower - slack) == dj.size and _count(dj <= upper + slack) == dj.size:
            return np.asarray(delta)
        held_low = dj < lower - slack
        held_high = dj > upper + slack
        for _ in range(_BOUND_ROUNDS):
            held = held_low | held_high
            free = np.ones(nv, dtype=bool)
            free[vi[held]] = False
            delta = np.zeros(nv)
            delta[vi[held_low]] = lower[held_low]
            delta[vi[held_high]] = upper[held_high]
            rest = self._min_norm(J[:, free], error - J @ delta, self._Qinv[free])
            if rest is None:
                return None
            delta[free] = rest
            dj = delta[vi]
            slack = _BOUND_TOLERANCE * (1.0 + np.abs(dj))
            below = (dj < lower - slack) & ~held
            above = (dj > upper + slack) & ~held
            if not (_count(below) or _count(above)):
                return delta
            held_low |= below
            held_high |= above
        return None

    # ------------------------------------------------------------------ eq. (6)
    def _solve_conventional(
        self, l1: _Level, l2: _Level, theta: FloatArray, T: float
    ) -> FloatArray:
        s = self.settings
        nv = self._nv
        p1, p2 = l1.A.shape[0], l2.A.shape[0]
        n = nv + p1 + p2
        H = np.zeros((n, n))
        f = np.zeros(n)
        H[np.arange(nv), np.arange(nv)] = self._Q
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
        upper = np.concatenate([l1.b, l2.b]) * T + np.concatenate([_constant(l1), _constant(l2)])
        lower = np.full(p1 + p2, -_INF)
        x_lower = np.full(n, -_INF)
        x_upper = np.full(n, _INF)
        lo, hi = self._position_bounds(theta, s.position_limit_gain)
        vel = self.model.limits.velocity * T
        lo, hi = np.maximum(lo, -vel), np.minimum(hi, vel)
        lo = np.minimum(lo, hi)
        x_lower[self._v_index] = lo
        x_upper[self._v_index] = hi
        if s.root_velocity_limit is not None:
            x_lower[: self.model.root_nv] = -s.root_velocity_limit * T
            x_upper[: self.model.root_nv] = s.root_velocity_limit * T
        x_lower[nv:] = 0.0
        sol = qp.solve(qp.QPProblem(H, f, C, lower, upper, x_lower, x_upper), s.qp_solver)
        if sol.found and sol.x is not None:
            return sol.x[:nv]
        return np.zeros(nv)

    # ------------------------------------------------------------------ eq. (3)
    def _solve_pseudoinverse(self, l1: _Level, l2: _Level, T: float) -> FloatArray:
        nv = self._nv
        Qinv = 1.0 / self._Q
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
            return dq1
        J2h = l2.J @ N1
        return dq1 + N1 @ (_weighted_pinv(J2h, Qinv) @ (r2 - l2.J @ dq1))


def _speed_rows(
    C: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    row: int,
    columns: npt.NDArray[np.intp],
    limit: FloatArray,
    time_column: int,
) -> int:
    """Fill the two rows per variable ``x − q̇ T ≤ 0`` and ``x + q̇ T ≥ 0`` from ``row`` on.

    Returns:
        The first row after them.
    """
    k = columns.size
    middle = row + k
    end = middle + k
    C[np.arange(row, end), np.concatenate((columns, columns))] = 1.0
    C[row:middle, time_column] = -1.0 * limit
    C[middle:end, time_column] = limit
    upper[row:middle] = 0.0
    lower[middle:end] = 0.0
    return end


def _constant(level: _Level) -> FloatArray:
    """The constant part ``c`` of a level's inequality bounds (zeros when absent)."""
    return level.c if level.c is not None else np.zeros(level.A.shape[0])


def _weighted_pinv(J: FloatArray, Qinv: FloatArray, damping: float = 1e-10) -> FloatArray:
    """``Q⁻¹Jᵀ(JQ⁻¹Jᵀ)⁻¹`` (eq. 4), lightly damped for rank-deficient ``J``."""
    JQ = J * Qinv[None, :]
    G = JQ @ J.T
    G[np.diag_indices_from(G)] += damping * max(1.0, float(np.trace(G)) / max(G.shape[0], 1))
    return np.asarray(np.linalg.solve(G, JQ).T)
