"""Following a sampled path: the compiled loop of IK steps (decoupled), or one baseline step per
path sample."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.ik.constraints import FramePointHeightDamper, InequalityConstraint
from retarget.ik.native_step import NativeStepper, SolvedSteps, compiled_step, native_stepper
from retarget.ik.path import PathSolution, StepResult
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PostureTask

__all__ = ["MAX_SPLIT", "PathSolution", "track_path"]

FloatArray = npt.NDArray[np.float64]


#: Most sub-steps ``split_bend`` splits one path step into (the compiled loop's MAX_SPLIT).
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

    The decoupled method runs in the compiled loop (:meth:`NativeStepper.run`): ``native``, or
    one built here over the targets ``set_targets`` loads for every step (read from the tasks
    once, before the loop; a posture's reference and a constraint's distances other than a sole
    damper's floor must then stay fixed along the path). The baselines step one by one.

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
            where their frames are at the step's start. None: never.
        native: the compiled loop over the solvers, reading their targets from the problem's
            tables (``retarget.ik.native_step.native_stepper``). None: built here (decoupled).

    Raises:
        ConfigurationError: a target the compiled loop cannot take from tables changes along the
            path, or a task, constraint or setting it does not have.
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
    decoupled = all(solver.settings.method == "decoupled" for solver in solvers)
    if native is None and decoupled and S:
        tables, floors = _recorded_targets(solvers, S, set_targets)
        native = native_stepper(solvers, tables, floors)
        if native is None:
            compiled_step(solvers[0])  # raises with what the compiled step does not have
            raise ConfigurationError("the IK step cannot be built for these solvers")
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
    while k < S:  # the baselines (fixed T: no retry, no split)
        mode = int(modes[k])
        epsilon = None if min_step_durations is None else float(min_step_durations[k])
        set_targets(k)
        res = solvers[mode].step(q, epsilon)
        q_next = model.integrate(q, res.increment)
        steps_out.add(res, k, mode, nan if epsilon is None else epsilon, q_next, res.errors)
        q = q_next
        k += 1
        if progress is not None and k % _PROGRESS_EVERY == 0:
            progress(k)
    final: dict[str, float] = {}
    if S:
        set_targets(S - 1)
        final = solvers[steps_out.last_mode()].errors_to_next(q)
    if progress is not None:
        progress(S)
    return steps_out.solution(S, final, min_step_durations is not None)


def _recorded_targets(
    solvers: Sequence[PrioritizedIK], S: int, set_targets: Callable[[int], None]
) -> tuple[
    list[tuple[FloatArray, FloatArray, FloatArray, list[FrameTask]]],
    list[tuple[FramePointHeightDamper, FloatArray, float]],
]:
    """The targets ``set_targets`` loads for steps ``0 .. S - 1``, as the compiled loop's tables:
    per frame task its pair of targets of every step ((S, 2, 3) positions [m], (S, 2, 3, 3)
    rotations, (S, 6) increments); per sole damper whose security distance changes, its (S,)
    distances [m] and the (fixed) band to its influence distance [m]."""
    frames: dict[int, FrameTask] = {}
    postures: dict[int, PostureTask] = {}
    dampers: dict[int, InequalityConstraint] = {}
    for solver in solvers:
        for t in solver.tasks:
            if isinstance(t, FrameTask):
                frames.setdefault(id(t), t)
            elif isinstance(t, PostureTask):
                postures.setdefault(id(t), t)
        for c in solver.inequalities + solver.soft_inequalities:
            dampers.setdefault(id(c), c)
    p = {key: np.empty((S, 2, 3)) for key in frames}
    R = {key: np.empty((S, 2, 3, 3)) for key in frames}
    inc = {key: np.empty((S, 6)) for key in frames}
    distances = {key: np.empty((S, 2)) for key in dampers}
    fixed: dict[int, tuple[FloatArray, FloatArray]] = {}
    for k in range(S):
        set_targets(k)
        for key, t in frames.items():
            p_now, R_now, p_next, R_next, increment = t.targets()
            p[key][k, 0], p[key][k, 1] = p_now, p_next
            R[key][k, 0], R[key][k, 1] = R_now, R_next
            inc[key][k] = increment
        for key, c in dampers.items():
            distances[key][k] = (c.security_distance, c.influence_distance)  # type: ignore[attr-defined]
        for key, posture in postures.items():
            now = (posture.target.copy(), posture.path_increment().copy())
            first = fixed.setdefault(key, now)
            if not (np.array_equal(first[0], now[0]) and np.array_equal(first[1], now[1])):
                raise ConfigurationError(
                    f"posture '{posture.name}': its reference changes along the path (the IK "
                    "step takes a fixed one)"
                )
    tables = [(p[key], R[key], inc[key], [t]) for key, t in frames.items()]
    floors = []
    for key, c in dampers.items():
        security, influence = distances[key][:, 0], distances[key][:, 1]
        band = influence - security
        if np.array_equal(security, np.full(S, security[0])) and np.array_equal(
            influence, np.full(S, influence[0])
        ):
            continue  # fixed: the damper's own distances
        if not isinstance(c, FramePointHeightDamper) or np.ptp(band) > 1e-12:
            raise ConfigurationError(
                f"constraint '{c.name}': its distances change along the path in a way the IK "
                "step does not take (only a sole damper's floor, at a fixed band)"
            )
        floors.append((c, security.copy(), float(band[0])))
    return tables, floors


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
        self._any_midpoint = self._any_midpoint or bool(chunk.has_midpoint.any())
        columns = (
            chunk.step_durations_qp.tolist(),
            chunk.step_durations.tolist(),
            chunk.ticks.tolist(),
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
