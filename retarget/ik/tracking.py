"""Following a sampled path: one IK step per path sample."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from retarget.ik.solver import PrioritizedIK

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PathSolution:
    """Per-step results of :func:`track_path` (S steps).

    Attributes:
        configurations: (S + 1, nq) ``q`` at every step boundary (``q₀`` first).
        increments: (S, nv) applied tangent increments.
        step_durations: (S,) ``n T_s`` (or ``T``) [s].
        step_durations_qp: (S,) ``T`` from the QP [s].
        ticks: (S,) ``n``.
        fallback: (S,) level-1 fallback used.
        task_errors: error name -> (S,) error at the end of each step (vs sample ``k + 1``) [m, rad].
        solve_times: (S,) QP wall time per step [s].
        qp_counts: (S,) QPs per step.
        midpoints: (S, nv) tangent from each step's start to its corrected midpoint (None: straight).
    """

    configurations: FloatArray
    increments: FloatArray
    step_durations: FloatArray
    step_durations_qp: FloatArray
    ticks: npt.NDArray[np.int64]
    fallback: npt.NDArray[np.bool_]
    task_errors: dict[str, FloatArray]
    solve_times: FloatArray
    qp_counts: npt.NDArray[np.int64]
    midpoints: FloatArray | None = None

    @property
    def step_count(self) -> int:
        """Number of steps S."""
        return int(self.step_durations.shape[0])

    @property
    def final_time(self) -> float:
        """Total duration [s]."""
        return float(self.step_durations.sum())


def track_path(
    ik: PrioritizedIK | Sequence[PrioritizedIK],
    q0: FloatArray,
    step_count: int,
    set_targets: Callable[[int], None],
    *,
    min_step_durations: FloatArray | None = None,
    step_modes: npt.NDArray[np.int64] | None = None,
    progress: Callable[[int], None] | None = None,
) -> PathSolution:
    """Run ``step_count`` IK steps from ``q0``.

    Args:
        ik: the solver (its tasks are updated by ``set_targets``), or several solvers over the same
            model (e.g. one per foot-contact state) of which ``step_modes[k]`` picks step ``k``'s.
            Errors of tasks absent from a step's solver are NaN.
        q0: start configuration.
        step_count: number of steps S (path samples minus one).
        set_targets: ``set_targets(k)`` sets every task's targets for samples ``k`` and ``k + 1``.
        min_step_durations: (S,) ``ε`` per step [s] (None: the solver settings' ``ε``).
        step_modes: (S,) index into ``ik`` per step (with a sequence of solvers).
        progress: called with the number of steps done, every 64 steps and at the end.
    """
    solvers = [ik] if isinstance(ik, PrioritizedIK) else list(ik)
    modes = np.zeros(int(step_count), dtype=np.int64) if step_modes is None else step_modes
    model = solvers[0].model
    for solver in solvers:
        solver.reset_timing()
    S = int(step_count)
    qs = np.empty((S + 1, model.nq))
    dqs = np.empty((S, model.nv))
    durations = np.empty(S)
    durations_qp = np.empty(S)
    ticks = np.empty(S, dtype=np.int64)
    fallback = np.zeros(S, dtype=bool)
    solve_times = np.empty(S)
    qp_counts = np.empty(S, dtype=np.int64)
    midpoints = np.empty((S, model.nv))
    has_midpoints = False
    names: list[str] = []
    solver_names = [set(solver.task_levels()) for solver in solvers]
    for solver in solvers:
        names += [n for n in solver.task_levels() if n not in names]
    errors = {n: np.full(S, np.nan) for n in names}
    q = np.asarray(q0, dtype=float).copy()
    qs[0] = q
    for k in range(S):
        set_targets(k)
        solver = solvers[int(modes[k])]
        res = solver.step(q, None if min_step_durations is None else float(min_step_durations[k]))
        if k > 0:  # errors after step k-1, for the tasks step k-1's solver had
            previous = solver_names[int(modes[k - 1])]
            for n, value in res.errors.items():
                if n in previous:
                    errors[n][k - 1] = value
        q = model.integrate(q, res.increment)
        qs[k + 1] = q
        dqs[k] = res.increment
        durations[k] = res.step_duration
        durations_qp[k] = res.step_duration_qp
        ticks[k] = res.ticks
        fallback[k] = res.fallback
        solve_times[k] = res.solve_time
        qp_counts[k] = res.qp_count
        if res.midpoint is not None:
            midpoints[k] = res.midpoint
            has_midpoints = True
        else:
            midpoints[k] = 0.5 * res.increment
        if progress is not None and (k + 1) % 64 == 0:
            progress(k + 1)
    if S:
        model.update(q)
        final: dict[str, float] = {}
        for task in solvers[int(modes[S - 1])].tasks:
            if hasattr(task, "observe"):
                task.observe(q)
            final.update(task.error_norms(task.compute_error_to_next(model)))
        for n, value in final.items():
            errors[n][S - 1] = value
    if progress is not None:
        progress(S)
    return PathSolution(
        configurations=qs,
        increments=dqs,
        step_durations=durations,
        step_durations_qp=durations_qp,
        ticks=ticks,
        fallback=fallback,
        task_errors=errors,
        solve_times=solve_times,
        qp_counts=qp_counts,
        midpoints=midpoints if has_midpoints else None,
    )
