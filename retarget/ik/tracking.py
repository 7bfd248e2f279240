"""Following a sampled path: one IK step per path sample."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from retarget.ik.path import PathSolution
from retarget.ik.solver import PrioritizedIK, StepResult
from retarget.ik.tasks import FrameTask

if TYPE_CHECKING:
    from retarget.ik.native_step import NativeStepper, SolvedSteps

__all__ = ["MAX_SPLIT", "SPLIT_TOLERANCE", "PathSolution", "track_path"]

FloatArray = npt.NDArray[np.float64]


#: Most sub-steps ``split_bend`` splits one path step into.
MAX_SPLIT = 8


def track_path(
    ik: PrioritizedIK | Sequence[PrioritizedIK],
    q0: FloatArray,
    step_count: int,
    set_targets: Callable[[int], None],
    *,
    min_step_durations: FloatArray | None = None,
    step_modes: npt.NDArray[np.int64] | None = None,
    progress: Callable[[int], None] | None = None,
    split_bend: float | None = None,
    retry_modes: npt.NDArray[np.int64] | None = None,
    native: NativeStepper | None = None,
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
        retry_modes: (S,) a solver (index into ``ik``) to solve step ``k`` again with when it
            falls back in its own, or -1; its result is kept when it does not fall back.
        split_bend: a step whose corrected midpoint lies further than this from the straight
            step's (the largest tangent entry of ``midpoint − increment / 2`` [rad or m]) is solved
            again as ``n = ⌈bend / split_bend⌉`` sub-steps (at most ``MAX_SPLIT``), each ``ε / n``
            long and moving every frame target ``1 / n`` of the way, the hard (level-1) ones from
            where their frames are at the step's start (see :func:`_split_step`). None: never.
        native: the compiled mirror of ``ik`` (``retarget.ik.native_step``): it solves the steps it
            can, reading their targets itself; ``set_targets`` and the Python step then run only
            for the steps it declines, the retried and the split ones. None: Python only.
    """
    solvers = [ik] if isinstance(ik, PrioritizedIK) else list(ik)
    modes = np.zeros(int(step_count), dtype=np.int64) if step_modes is None else step_modes
    model = solvers[0].model
    for solver in solvers:
        solver.reset_timing()
    S = int(step_count)
    names: list[str] = []
    solver_names = [set(solver.task_levels()) for solver in solvers]
    for solver in solvers:
        names += [n for n in solver.task_levels() if n not in names]
    steps_out = _Steps(model.nq, model.nv, names, [solver_names[i] for i in range(len(solvers))])
    nan = np.nan
    q = np.asarray(q0, dtype=float).copy()
    steps_out.start(q)
    loaded = -1  # the step whose targets the Python tasks hold

    def load(k: int) -> None:
        nonlocal loaded
        if loaded != k:
            set_targets(k)
            loaded = k

    def solve(mode: int, k: int, q: FloatArray, epsilon: float | None) -> StepResult:
        load(k)
        return solvers[mode].step(q, epsilon)

    k = 0
    if native is not None:
        # every step in the compiled loop, in chunks up to the progress interval (a time limit or
        # Ctrl-C is seen between calls)
        native.set_path(modes, min_step_durations, retry_modes, split_bend, names)
        while k < S:
            chunk = native.run(k, q, _PROGRESS_EVERY - k % _PROGRESS_EVERY)
            steps_out.add_block(chunk)
            q = steps_out.last_configuration()
            k += chunk.steps
            if progress is not None and k % _PROGRESS_EVERY == 0 and k < S:
                progress(k)
    while k < S:
        mode = int(modes[k])
        solver = solvers[mode]
        epsilon = None if min_step_durations is None else float(min_step_durations[k])
        res = solve(mode, k, q, epsilon)
        start_errors = res.errors  # the first attempt's: what the previous step left
        retry = -1 if retry_modes is None else int(retry_modes[k])
        if res.fallback and retry >= 0:
            again = solve(retry, k, q, epsilon)
            if not again.fallback:
                res, mode, solver = again, retry, solvers[retry]
        bend = _bend(res)
        count = _split_count(solver, q, res, split_bend, bend)
        if count > 1:
            steps, qs_split, inner = _split_step(solver, q, k, count, set_targets, epsilon)
            loaded = -1  # the sub-steps narrowed the targets
            if any(r.fallback for r in steps) and not res.fallback:
                count = 1  # the sub-steps' level 1 is out of reach: the step stays as it was
        if count > 1:
            starts = [start_errors, *inner]
        else:
            after = res.configuration
            steps, qs_split = [res], [model.integrate(q, res.increment) if after is None else after]
            starts = [start_errors]
        for r, q_next, e in zip(steps, qs_split, starts, strict=True):
            share = nan if epsilon is None else epsilon / (count if count > 1 else 1)
            steps_out.add(r, k, mode, share, q_next, e)
        q = qs_split[-1]
        k += 1
        if progress is not None and k % _PROGRESS_EVERY == 0:
            progress(k)
    final: dict[str, float] = {}
    if S:
        load(S - 1)
        model.update(q)
        for task in solvers[steps_out.last_mode()].tasks:
            if hasattr(task, "observe"):
                task.observe(q)
            final.update(task.error_norms(task.compute_error_to_next(model)))
    if progress is not None:
        progress(S)
    return steps_out.solution(S, final, min_step_durations is not None)


#: Steps between progress calls (and the longest run of compiled steps in one call).
_PROGRESS_EVERY = 64


class _Steps:
    """The solved steps of a path, in order: Python steps one by one, compiled ones in blocks."""

    def __init__(self, nq: int, nv: int, names: list[str], mode_names: list[set[str]]) -> None:
        self._nq, self._nv, self._names = nq, nv, names
        #: per mode, which of ``names`` its solver has
        self._has = np.array([[n in own for n in names] for own in mode_names], dtype=bool)
        self._configurations: list[FloatArray] = []
        self._increments: list[FloatArray] = []
        self._midpoints: list[FloatArray] = []
        self._any_midpoint = False
        self._scalars: dict[str, list[Any]] = {
            key: []
            for key in ("T", "duration", "ticks", "fallback", "solve", "qp", "owner", "mode", "eps")
        }
        self._errors: list[FloatArray] = []

    def start(self, q: FloatArray) -> None:
        self._configurations.append(q[None, :])

    def add(
        self,
        r: StepResult,
        owner: int,
        mode: int,
        eps: float,
        q_next: FloatArray,
        errors: dict[str, float],
    ) -> None:
        """One solved step; ``errors`` are the task errors at its start (absent names: NaN)."""
        self._configurations.append(np.asarray(q_next, dtype=float)[None, :])
        self._increments.append(np.asarray(r.increment, dtype=float)[None, :])
        if r.midpoint is not None:
            self._any_midpoint = True
        mid = r.midpoint if r.midpoint is not None else 0.5 * r.increment
        self._midpoints.append(np.asarray(mid, dtype=float)[None, :])
        values = (
            r.step_duration_qp,
            r.step_duration,
            r.ticks,
            r.fallback,
            r.solve_time,
            r.qp_count,
            owner,
            mode,
            eps,
        )
        for column, value in zip(self._scalars.values(), values, strict=True):
            column.append(value)
        found = errors.get
        self._errors.append(np.array([found(n, np.nan) for n in self._names], dtype=float)[None, :])

    def add_block(self, chunk: SolvedSteps) -> None:
        """The compiled loop's solved rows (:meth:`NativeStepper.run`)."""
        c = chunk.solved
        if not c:
            return
        self._configurations.append(chunk.configurations)
        self._increments.append(chunk.increments)
        self._midpoints.append(chunk.midpoints)
        self._any_midpoint = True
        columns = (
            chunk.step_durations_qp.tolist(),
            chunk.step_durations.tolist(),
            [1] * c,
            chunk.fallback.tolist(),
            chunk.solve_times.tolist(),
            chunk.qp_counts.tolist(),
            chunk.owners.tolist(),
            chunk.modes.tolist(),
            chunk.epsilons.tolist(),
        )
        for column, values in zip(self._scalars.values(), columns, strict=True):
            column.extend(values)
        self._errors.append(chunk.start_errors)

    def last_configuration(self) -> FloatArray:
        return np.array(self._configurations[-1][-1], dtype=float)

    def last_mode(self) -> int:
        return int(self._scalars["mode"][-1])

    def solution(self, S: int, final: dict[str, float], has_epsilons: bool) -> PathSolution:
        """The :class:`PathSolution`; ``final``: the task errors after the last step."""
        sc = self._scalars
        J = len(sc["T"])
        nv = self._nv
        starts = np.concatenate(self._errors) if self._errors else np.zeros((0, len(self._names)))
        # the errors after step j are those at the start of step j + 1, for the tasks step j had
        after = np.full((J, len(self._names)), np.nan)
        if J:
            modes = np.asarray(sc["mode"], dtype=np.int64)
            after[:-1] = np.where(self._has[modes[:-1]], starts[1:], np.nan)
            after[-1] = [final.get(n, np.nan) for n in self._names]
        split = J != S
        return PathSolution(
            configurations=np.concatenate(self._configurations).reshape(J + 1, self._nq),
            increments=(np.concatenate(self._increments) if J else np.zeros((0, nv))).reshape(
                -1, nv
            ),
            step_durations=np.array(sc["duration"], dtype=float),
            step_durations_qp=np.array(sc["T"], dtype=float),
            ticks=np.array(sc["ticks"], dtype=np.int64),
            fallback=np.array(sc["fallback"], dtype=bool),
            task_errors={n: after[:, i].copy() for i, n in enumerate(self._names)},
            solve_times=np.array(sc["solve"], dtype=float),
            qp_counts=np.array(sc["qp"], dtype=np.int64),
            midpoints=(
                np.concatenate(self._midpoints).reshape(-1, nv)
                if self._any_midpoint and J
                else None
            ),
            steps=np.array(sc["owner"], dtype=np.int64) if split else None,
            min_step_durations=np.array(sc["eps"], dtype=float) if split and has_epsilons else None,
        )


#: A bent step is split only when its output rows leave a level-1 target by more than this inside
#: the step (at a quarter and three quarters of it, beyond the straight share of the error it
#: started with) [m or rad]: SPEC §5's level-1 bar (0.1 mm).
SPLIT_TOLERANCE = 1e-4


def _split_count(
    solver: PrioritizedIK,
    q: FloatArray,
    res: StepResult,
    split_bend: float | None,
    bend: float | None = None,
) -> int:
    """Sub-steps a solved step is to be split into (1: kept as it is).

    A step bending more than ``split_bend`` (``track_path``) is split when the quadratic through
    its midpoint (the output rows, ``retarget.ik.timing.resample_to_grid``) takes a level-1 frame
    further than ``SPLIT_TOLERANCE`` from where it should be: its target at that fraction of the
    step, plus the share of the step's initial error not yet removed.
    """
    if split_bend is None or res.midpoint is None or not solver.level1:
        return 1
    bend = _bend(res) if bend is None else bend
    if bend <= split_bend:
        return 1
    model = solver.model
    tasks = solver.level1
    model.update_placements(q)
    initial = [t.compute_error(model) for t in tasks]
    for tau in (0.25, 0.75):
        path = 4.0 * tau * (1.0 - tau) * res.midpoint + tau * (2.0 * tau - 1.0) * res.increment
        model.update_placements(model.integrate(q, path))
        for task, e0 in zip(tasks, initial, strict=True):
            off = task.compute_error_to_fraction(model, tau) - (1.0 - tau) * e0
            if float(np.abs(off).max(initial=0.0)) > SPLIT_TOLERANCE:
                return min(MAX_SPLIT, int(np.ceil(bend / split_bend - 1e-9)))
    return 1


def _bend(res: StepResult) -> float:
    """Largest tangent entry of ``midpoint − increment / 2`` [rad or m] (0: no midpoint)."""
    if res.bend is not None:
        return res.bend
    if res.midpoint is None:
        return 0.0
    return float(np.maximum.reduce(np.abs(res.midpoint - 0.5 * res.increment), initial=0.0))


def _split_step(
    solver: PrioritizedIK,
    q: FloatArray,
    k: int,
    count: int,
    set_targets: Callable[[int], None],
    epsilon: float | None,
) -> tuple[list[StepResult], list[FloatArray], list[dict[str, float]]]:
    """Path step ``k`` from ``q`` solved as ``count`` sub-steps.

    Sub-step ``j`` moves every frame task's target from ``k + j / count`` to ``k + (j + 1) /
    count``; the level-1 frame tasks' path starts where their frames are at ``q``, so whatever
    error they start the step with (a swing foot arriving at its touch-down off its lock) is caught
    up over the sub-steps, each one near-linear, instead of by one large correction that the output
    rows' quadratic through the step's midpoint does not follow (a standing foot 10-15 mm below the
    floor inside such a step, measured on H1 LAFAN1's touch-downs).

    Returns:
        The sub-steps' results, the configuration after each, and the task errors at the start
        of sub-steps 1.. (the errors after sub-steps 0..count-2).
    """
    model = solver.model
    model.update(q)
    origins = {
        id(t): (
            np.array(model.frame_pose(t.frame_id).translation, dtype=float),
            np.array(model.frame_pose(t.frame_id).rotation, dtype=float),
        )
        for t in solver.level1
        if isinstance(t, FrameTask)
    }
    results: list[StepResult] = []
    configurations: list[FloatArray] = []
    inner: list[dict[str, float]] = []
    for j in range(count):
        set_targets(k)
        for task in solver.tasks:
            if isinstance(task, FrameTask):
                task.narrow(j / count, (j + 1) / count, origins.get(id(task)))
        res = solver.step(q, None if epsilon is None else epsilon / count)
        if j:
            inner.append(res.errors)
        q = model.integrate(q, res.increment)
        results.append(res)
        configurations.append(q)
    return results, configurations, inner
