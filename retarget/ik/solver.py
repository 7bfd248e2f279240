"""The prioritized IK step: the paper's time-space decoupled QP (eq. 7) and its two baselines.

One call of :meth:`PrioritizedIK.step` advances the robot by one sample of the desired path.

``decoupled`` (eq. 7)
    The compiled step (``retarget/ik/native/``, the one implementation; driven through
    :class:`retarget.ik.native_step.CompiledStep`): ``x = [Δq, T]``, level 1 hard
    (``J₁Δq = Δr₁ + K₁e₁T``, ``A₁Δq ≤ b₁T``), level 2 soft, the step duration ``T`` free with
    ``ε ≤ T ≤ T_max``; velocity limits scale with ``T``, position limits do not (the generalized
    bounds). If level 1 is infeasible even with free ``T`` the step is solved again with level 1
    as a heavily weighted slack (``level1_slack_weight``); such steps are flagged ``fallback``
    (SPEC §1), never raised. Then, unless disabled, Newton *corrective* solves at the same instant
    remove the linearisation remainder of level 1, and (``midpoint_correction``) a corrected
    midpoint is returned for the output grid. With a control period ``T_s`` the QP's ``T``
    becomes ``n T_s`` (eq. 10) and ``Δq`` is modulated by ``n T_s / T`` (eq. 11).
``conventional`` (eq. 6), ``pseudoinverse`` (eq. 3)
    the fixed-``T`` baselines (:mod:`retarget.ik.baselines`), over the rows the compiled core
    stacks.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.ik import baselines, qp
from retarget.ik.constraints import InequalityConstraint
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import CompiledStep, LevelRows, compiled_step
from retarget.ik.path import LevelLayout, StepResult
from retarget.ik.settings import METHODS, Method, SolverSettings, SolverState
from retarget.ik.tasks import FrameTask, SegmentDirectionTask, Task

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

    Raises:
        ConfigurationError: duplicate task error names; a task, constraint or setting the
            compiled step does not have (at the first step).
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
        #: diagonal of the regularisation Q (the baselines' cost)
        self._Q = np.full(model.nv, float(self.settings.regularization))
        self._Q[: model.root_nv] = float(self.settings.root_regularization)
        self._layouts: dict[int, LevelLayout] = {}
        #: what the solver carries from one step to the next (see SolverState)
        self.state = SolverState(velocity_watch=np.ones(model.joint_v_index.size, dtype=bool))
        #: the compiled step (or, for a baseline, the compiled rows), built at the first step
        self._compiled: CompiledStep | None = None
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

    @property
    def compiled(self) -> CompiledStep:
        """The compiled step of this solver (built once)."""
        if self._compiled is None:
            self._compiled = compiled_step(self, rows_only=self.settings.method != "decoupled")
        return self._compiled

    # ------------------------------------------------------------------ the step
    def step(self, q: FloatArray, min_step_duration: float | None = None) -> StepResult:
        """Advance one path sample from configuration ``q``.

        Args:
            q: configuration at the start of the step.
            min_step_duration: ``ε`` for this step [s] (None: the settings' value; decoupled).
        """
        s = self.settings
        if s.method == "decoupled":
            epsilon = s.min_step_duration if min_step_duration is None else min_step_duration
            return self.compiled.step(q, epsilon)
        start = time.perf_counter()
        l1 = self.compiled.rows(q, 1)
        l2 = self.compiled.rows(q, 2)
        errors = self._error_norms(self.level1, l1)
        errors.update(self._error_norms(self.level2, l2))
        T = s.fixed_step_duration
        if s.method == "conventional":
            theta = np.asarray(q)[self.model.joint_q_index]
            dq = baselines.solve_conventional(self.model, self._Q, l1, l2, theta, T, s)
        else:
            dq = baselines.solve_pseudoinverse(self._Q, l1, l2, T)
        ticks, duration, factor = baselines.discretize(T, s, self.state)
        solve_time = time.perf_counter() - start
        return StepResult(dq * factor, T, duration, ticks, False, errors, solve_time, 1)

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

        ``Δr = 0``, the whole remaining error to sample ``k + fraction`` as right-hand side, no
        time added: ``min δᵀQδ (+ α‖J₂δ − e₂'‖² with include_soft)  s.t.  J₁δ = e₁'``, within
        bounds that keep the whole step ``applied + δ`` inside the velocity limits over
        ``duration`` [s] (None: no budget) and inside the position limits (the compiled step's).

        Returns:
            ``δ`` (a tangent at ``q ⊕ applied``), or None when nothing is to be corrected or no
            correction fits.
        """
        return self.compiled.correct(
            q, applied, duration, include_soft=include_soft, fraction=fraction
        )

    def errors_to_next(self, q: FloatArray) -> dict[str, float]:
        """Error norm per error group at ``q`` to the sample-``k + 1`` targets [m or rad]."""
        errors = self._error_norms(self.level1, self.compiled.rows(q, 1, 1.0))
        errors.update(self._error_norms(self.level2, self.compiled.rows(q, 2, 1.0)))
        return errors

    def _error_norms(self, tasks: Sequence[Task], rows: LevelRows) -> dict[str, float]:
        """Error norm per error group of a level (the step-start errors of a StepResult)."""
        lay = self.layout(tasks)
        if not lay.size or not lay.group_starts.size:
            return {}
        norms = np.sqrt(np.add.reduceat(rows.error * rows.error, lay.group_starts))
        return dict(zip(lay.group_names, norms.tolist(), strict=True))

    # ------------------------------------------------------------------ building blocks
    def layout(self, tasks: Sequence[Task]) -> LevelLayout:
        """Row offsets, constant weights and error-norm groups of a level (computed once; the compiled
        step is built from it)."""
        key = id(tasks)
        cached = self._layouts.get(key)
        if cached is not None and cached.tasks == tasks:
            return cached
        offsets, weights, group_starts = [], [], []
        group_names: list[str] = []
        r = 0
        for task in tasks:
            offsets.append(r)
            rw = getattr(task, "row_weights", None)
            weights.append(task.weight * (np.ones(task.dim) if rw is None else np.asarray(rw)))
            if isinstance(task, SegmentDirectionTask):
                group_starts.append(r)
                group_names.extend(task.error_names)  # an angle [rad], not a position
            elif isinstance(task, FrameTask):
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
        )
        self._layouts[key] = layout
        return layout
