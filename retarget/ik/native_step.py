"""The compiled IK step (``retarget.ik._native``) over a set of mode solvers.

:func:`native_stepper` builds the compiled solvers of a set of
:class:`~retarget.ik.solver.PrioritizedIK` (one per foot-contact mode) when their tasks and
constraints are the kinds it has (frame tasks of whole position/orientation blocks, posture, sole
height dampers) and their settings are ones it supports (``Settings.unsupported``: the retargeting
ones, decoupled method with ``K e ε`` feedback, continuous ``T``, Newton corrections extending the
step, corrected midpoints). The settings cross as one ``Settings`` object
(:func:`native_settings`), each solver's carried state as one ``SolverState``
(:func:`native_state`). The compiled loop (:meth:`NativeStepper.run`) then solves every step of
the path, reading its targets from the problem's target tables: plain steps, level-1 fallbacks
(heavily weighted slack), retried steps (``retry_modes``) and split steps (``split_bend``).

Where the extension is not built or the solvers are not of that form, :func:`native_stepper`
returns None and the Python step runs everything.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import fields, replace
from typing import Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.ik import qp
from retarget.ik.constraints import (
    CapsulePairDamper,
    FramePointHeightDamper,
    InequalityConstraint,
    SegmentSphereDamper,
)
from retarget.ik.model import KinematicModel
from retarget.ik.path import LevelLayout, StepResult
from retarget.ik.settings import SolverSettings, SolverState
from retarget.ik.tasks import FrameTask, PostureTask, SegmentDirectionTask, Task

try:  # the one implementation of the IK step (setup.py builds it)
    from retarget.ik import _native  # type: ignore[attr-defined]
except ImportError as error:  # pragma: no cover - only where the install skipped the build
    raise ImportError(
        "retarget.ik._native is not built: reinstall retarget with a C++17 compiler and the "
        "Python headers"
    ) from error

FloatArray = np.ndarray

#: ``RETARGET_NATIVE=0`` runs the stance solve's Python loop (``retarget.robot.stance``); the IK
#: step has one implementation, compiled, and ignores it.
ENV_SWITCH = "RETARGET_NATIVE"


def native_available() -> bool:
    """False where ``RETARGET_NATIVE=0`` asks the stance solve for its Python loop."""
    return os.environ.get(ENV_SWITCH, "1") != "0"


class NativeStepper:
    """Compiled steps of several mode solvers over one model, with the Python solvers as fallback.

    Args:
        native: the ``_native.Native`` object.
        solvers: the Python solvers, one per mode (same order as the native modes).
        names: per mode, the error names of its levels in row-group order.
        keep: arrays the native object reads (kept alive here).
    """

    def __init__(
        self,
        native: Any,
        solvers: Sequence[_Solver],
        names: list[tuple[str, ...]],
        keep: list[FloatArray],
    ) -> None:
        self._native = native
        self._solvers = list(solvers)
        self._names = names
        self._keep = keep
        #: steps solved by the compiled step, and declined to the Python step
        self.native_steps = 0
        self.declined_steps = 0

    def set_path(
        self,
        modes: npt.NDArray[np.int64],
        epsilons: FloatArray | None,
        retry_modes: npt.NDArray[np.int64] | None,
        split_bend: float | None,
        names: Sequence[str],
    ) -> None:
        """The path :meth:`run` follows: per step its mode, ``ε`` [s] (None: the settings') and
        retry mode (None: none), the split bend [rad or m] (None: none), and the error names of
        :meth:`run`'s error columns."""
        S = int(modes.shape[0])
        eps = (
            np.full(S, self._solvers[0].settings.min_step_duration)
            if epsilons is None
            else np.asarray(epsilons, dtype=float)
        )
        retry = np.full(S, -1) if retry_modes is None else np.asarray(retry_modes)
        column = {n: i for i, n in enumerate(names)}
        self._native.set_path(
            np.asarray(modes).tolist(),
            eps.tolist(),
            retry.tolist(),
            -1.0 if split_bend is None else float(split_bend),
            [[column[n] for n in mode_names] for mode_names in self._names],
            len(names),
            epsilons is not None,
        )

    def run(self, k0: int, q: FloatArray, max_steps: int) -> SolvedSteps:
        """Path steps ``k0 .. k0 + max_steps - 1`` (fewer at the path's end) from ``q``: each in
        its mode, solved again in its retry mode where it falls back, split into sub-steps where it
        bends beyond the split bend (:meth:`set_path`)."""
        start = np.array(q, dtype=float)  # updated in place by the compiled loop
        out = self._native.run(k0, max_steps, start)
        self.native_steps += int(out[1])
        return SolvedSteps(int(out[0]), int(out[1]), *out[2:])

    def rows(
        self, mode: int, level: int, k: int, q: FloatArray, fraction: float | None = None
    ) -> LevelRows:
        """The stacked rows of ``level`` (1 or 2) of ``mode`` at ``q``, path step ``k``: what its
        QP is built from (``fraction``: errors to the target at ``k + fraction``; None: to ``k``)."""
        out = self._native.rows(
            mode,
            level,
            k,
            np.ascontiguousarray(q, dtype=float),
            -1.0 if fraction is None else fraction,
        )
        return LevelRows(*out)

    def state(self, mode: int) -> SolverState:
        """The carried state of the compiled solver of ``mode``."""
        return python_state(self._native.state(mode))

    def set_state(self, mode: int, state: SolverState) -> None:
        """Set the carried state of the compiled solver of ``mode``."""
        self._native.set_state(mode, native_state(state))


class LevelRows(NamedTuple):
    """A level's stacked rows at one configuration (``m`` task rows, ``p`` inequality rows):
    ``J Δq = Δr + K e T`` and ``A Δq <= b T + c``."""

    J: FloatArray  # (m, nv) task Jacobian (world-aligned frames)
    error: FloatArray  # (m,) e [m or rad]
    increment: FloatArray  # (m,) Δr [m or rad]
    feedback: FloatArray  # (m,) K e [per second]
    weights: FloatArray  # (m,) slack weights [-]
    A: FloatArray  # (p, nv)
    b: FloatArray  # (p,) [per second]
    c: FloatArray  # (p,)


class SolvedSteps(NamedTuple):
    """Path steps solved by :meth:`NativeStepper.run`, as solved rows (a split path step is
    several rows of the same ``owners`` entry)."""

    steps: int  # path steps done
    solved: int  # solved rows
    increments: FloatArray  # (solved, nv)
    midpoints: FloatArray  # (solved, nv)
    configurations: FloatArray  # (solved, nq) after each row
    step_durations_qp: FloatArray  # (solved,) [s]
    step_durations: FloatArray  # (solved,) [s]
    solve_times: FloatArray  # (solved,) [s]
    fallback: npt.NDArray[np.bool_]  # (solved,)
    qp_counts: npt.NDArray[np.int64]  # (solved,)
    start_errors: FloatArray  # (solved, names): errors at each row's start, NaN where absent
    owners: npt.NDArray[np.int64]  # (solved,) path step of each row
    modes: npt.NDArray[np.int64]  # (solved,) mode that solved it
    epsilons: FloatArray  # (solved,) ε of each row [s] (NaN: the path has none of its own)
    ticks: npt.NDArray[np.int64]  # (solved,) n of eq. 10
    has_midpoint: npt.NDArray[np.bool_]  # (solved,) a corrected midpoint (else Δq / 2)


def native_settings(settings: SolverSettings) -> Any:
    """The compiled step's ``Settings``, field for field from ``settings`` (None stays None)."""
    out = _native.Settings()
    for f in fields(settings):
        setattr(out, f.name, getattr(settings, f.name))
    return out


def native_state(state: SolverState) -> Any:
    """The compiled step's ``SolverState`` of ``state``."""
    out = _native.SolverState()
    out.try_nominal = state.try_nominal
    out.velocity_watch = np.asarray(state.velocity_watch, dtype=bool).tolist()
    out.qp_time = state.qp_time
    out.grid_ticks = state.grid_ticks
    return out


def python_state(state: Any) -> SolverState:
    """The :class:`SolverState` of the compiled step's ``state``."""
    return SolverState(
        bool(state.try_nominal),
        np.asarray(state.velocity_watch, dtype=bool),
        float(state.qp_time),
        int(state.grid_ticks),
    )


def _unsupported_kind(solver: _Solver) -> str:
    """The first task or constraint of a kind the compiled step does not have ('': none)."""
    for t in solver.tasks:
        if not isinstance(t, FrameTask) and type(t) is not PostureTask:
            return f"task '{t.name}' of kind {type(t).__name__}"
    for c in solver.inequalities + solver.soft_inequalities:
        if type(c) not in (FramePointHeightDamper, SegmentSphereDamper, CapsulePairDamper):
            return f"constraint '{c.name}' of kind {type(c).__name__}"
    return ""


class _Solver(Protocol):
    """What the compiled step is built from: a :class:`retarget.ik.solver.PrioritizedIK`."""

    model: KinematicModel
    level1: list[Task]
    level2: list[Task]
    inequalities: list[InequalityConstraint]
    soft_inequalities: list[InequalityConstraint]
    settings: SolverSettings
    state: SolverState

    @property
    def tasks(self) -> list[Task]: ...

    def layout(self, tasks: Sequence[Task]) -> LevelLayout: ...


class _Built(NamedTuple):
    native: Any
    names: list[tuple[str, ...]]
    keep: list[FloatArray]
    #: per registered damper: the Python constraint
    dampers: list[InequalityConstraint]


def _build(
    solvers: Sequence[_Solver],
    tables: Sequence[tuple[FloatArray, FloatArray, FloatArray, Sequence[Task]]],
    floors: Sequence[tuple[FramePointHeightDamper, FloatArray, float]],
    *,
    given: bool,
    rows_only: bool = False,
) -> _Built | str:
    """The compiled solvers of ``solvers``, or why not (a kind or setting it does not have).
    ``given``: targets are given step by step (:class:`CompiledStep`), else read from
    ``tables``; ``rows_only``: built for its rows (a baseline's), whatever the method."""
    if not solvers:
        return "no solver"
    from retarget.ik.native_model import native_kinematics

    first = solvers[0]
    model = first.model
    if any(s.model is not model or s.settings != first.settings for s in solvers):
        return "solvers over different models or settings"
    for solver in solvers:
        kind = _unsupported_kind(solver)
        if kind:
            return kind
    body_of: dict[int, int] = {}
    keep: list[FloatArray] = []
    arrays = []
    for b, (p, R, inc, tasks) in enumerate(tables):
        arrays.append(
            tuple(np.ascontiguousarray(a, dtype=float) for a in (p, R, inc))  # type: ignore[arg-type]
        )
        for t in tasks:
            body_of[id(t)] = b
    frame_ids: list[int] = []

    def frame_index(fid: int) -> int:
        if fid not in frame_ids:
            frame_ids.append(fid)
        return frame_ids.index(fid)

    for solver in solvers:
        for t in solver.tasks:
            if isinstance(t, FrameTask):
                if not given and id(t) not in body_of:
                    return f"no target table for task '{t.name}'"
                frame_index(t.frame_id)
            if isinstance(t, SegmentDirectionTask):
                frame_index(t.end_id)
        for c in solver.inequalities + solver.soft_inequalities:
            if isinstance(c, SegmentSphereDamper):
                frame_index(c.start_id)
                frame_index(c.end_id)
            elif isinstance(c, CapsulePairDamper):
                frame_index(c.frame_id)
                frame_index(c.frame_b_id)
            else:
                frame_index(c.frame_id)  # type: ignore[attr-defined]
    try:
        kinematics = native_kinematics(model, frame_ids)
    except NotImplementedError as error:
        return str(error)
    settings = native_settings(
        replace(first.settings, method="decoupled") if rows_only else first.settings
    )
    if settings.unsupported():
        return settings.unsupported()
    if model.root_nv + model.joint_v_index.size != model.nv:
        return "joints of more than one coordinate"  # the root takes all the others
    lim = model.limits
    native = _native.Native(
        kinematics,
        settings,
        model.joint_q_index.tolist(),
        model.joint_v_index.tolist(),
        lim.lower,
        lim.upper,
        lim.velocity,
    )
    for p, R, inc in arrays:
        native.add_body(p, R, inc, p.ndim == 3)  # (S, 2, 3): each step's own pair
        keep += [p, R, inc]
    floor_of: dict[int, tuple[int, float]] = {}
    for clearance, floor, band in floors:
        table = np.ascontiguousarray(floor, dtype=float)
        keep.append(table)
        floor_of[id(clearance)] = (native.add_floor(table), float(band))
    damper_index: dict[int, int] = {}
    dampers: list[InequalityConstraint] = []

    def damper_of(c: InequalityConstraint) -> int:
        if id(c) not in damper_index:
            spec = _native.DamperSpec()
            if isinstance(c, SegmentSphereDamper):
                spec.kind = 1
                spec.frame = frame_index(c.start_id)
                spec.frame_end = frame_index(c.end_id)
                spec.centre = np.asarray(c.centre, dtype=float).tolist()
                spec.radius = c.radius
            elif isinstance(c, CapsulePairDamper):
                spec.kind = 2
                spec.frame = frame_index(c.frame_id)
                spec.frame_end = frame_index(c.frame_b_id)
                spec.points = np.concatenate([c.segment_a, c.segment_b]).ravel().tolist()
                spec.radius = c.radius
                spec.scale = c.scale
            else:
                assert isinstance(c, FramePointHeightDamper)
                spec.frame = frame_index(c.frame_id)
                spec.points = np.asarray(c.points, dtype=float).ravel().tolist()
                spec.plane = c.plane_height
                spec.scale = c.scale
                spec.geometric = c.geometric
                spec.floor, spec.band = floor_of.get(id(c), (-1, 0.0))
            spec.influence = c.influence_distance
            spec.security = c.security_distance
            spec.damping = c.damping
            damper_index[id(c)] = native.add_damper(spec)
            dampers.append(c)
        return damper_index[id(c)]

    names: list[tuple[str, ...]] = []
    for solver in solvers:
        levels = []
        mode_names: tuple[str, ...] = ()
        for tasks in (solver.level1, solver.level2):
            lay = solver.layout(tasks)
            spec = _native.LevelSpec()
            specs = []
            for t, off in zip(lay.tasks, lay.offsets, strict=True):
                ts = _native.TaskSpec()
                ts.offset = off
                ts.dim = t.dim
                if isinstance(t, FrameTask):
                    ts.kind = 0
                    ts.frame = frame_index(t.frame_id)
                    if isinstance(t, SegmentDirectionTask):
                        ts.kind = 2
                        ts.frame_end = frame_index(t.end_id)
                    ts.body = -1 if given else body_of[id(t)]
                    ts.position = t.has_position
                    ts.orientation = t.has_orientation
                    if not t.whole_blocks:
                        ts.rows = t.rows.tolist()
                else:
                    assert isinstance(t, PostureTask)
                    ts.kind = 1
                    ts.posture_target = np.asarray(t.target, dtype=float).tolist()
                    ts.posture_increment = np.asarray(t.path_increment(), dtype=float).tolist()
                specs.append(ts)
            spec.tasks = specs
            spec.size = lay.size
            spec.weights = lay.weights.tolist()
            spec.gains = lay.gains.tolist()
            spec.group_starts = lay.group_starts.tolist()
            levels.append(spec)
            mode_names += lay.group_names
        native.add_mode(
            levels[0],
            levels[1],
            [damper_of(c) for c in solver.inequalities],
            [damper_of(c) for c in solver.soft_inequalities],
        )
        names.append(mode_names)
    for mode, solver in enumerate(solvers):
        native.set_state(mode, native_state(solver.state))
    return _Built(native, names, keep, dampers)


def native_stepper(
    solvers: Sequence[_Solver],
    tables: Sequence[tuple[FloatArray, FloatArray, FloatArray, Sequence[Task]]],
    floors: Sequence[tuple[FramePointHeightDamper, FloatArray, float]],
) -> NativeStepper | None:
    """The compiled mirror of ``solvers`` (one per mode) reading the targets of every path step
    from ``tables``, or None where it cannot run them.

    Args:
        solvers: the Python solvers, over one model, with shared settings.
        tables: per body: ``(positions (S+1, 3) [m], rotations (S+1, 3, 3), increments (S, 6),
            the frame tasks that follow it)``; step ``k`` targets rows ``k`` and ``k + 1`` (or
            ``(S, 2, 3)``, ``(S, 2, 3, 3)``: each step's own pair of targets).
        floors: per damper whose security distance changes every step: ``(damper, (S,) security
            distances [m], band [m])`` with the influence distance ``security + band``.
    """
    built = _build(solvers, tables, floors, given=False)
    if isinstance(built, str):
        return None
    _use_backend(built.native, solvers[0].settings.qp_solver)
    return NativeStepper(built.native, solvers, built.names, built.keep)


def _use_backend(native: Any, name: str) -> None:
    """Route the compiled step's QPs through ``retarget.ik.qp`` for a backend other than the
    vendored DAQP (SPEC keeps e.g. clarabel selectable)."""
    if name == qp.DEFAULT_QP_SOLVER:
        return

    def solve(
        H: FloatArray,
        f: FloatArray,
        C: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        x_lower: FloatArray,
        x_upper: FloatArray,
    ) -> FloatArray | None:
        sol = qp.solve(qp.QPProblem(H, f, C, lower, upper, x_lower, x_upper), name)
        return sol.x if sol.found else None

    native.set_qp_backend(solve)


class CompiledStep:
    """The compiled step of one solver, its targets read from its Python tasks at every step
    (``task.set_target``), its carried state kept in ``solver.state``."""

    def __init__(self, solver: _Solver, built: _Built) -> None:
        self._solver = solver
        self._native = built.native
        self._names = built.names[0]
        self._dampers = list(enumerate(built.dampers))
        self._levels = [
            (level, list(enumerate(solver.layout(tasks).tasks)))
            for level, tasks in ((1, solver.level1), (2, solver.level2))
        ]

    def _load_targets(self) -> None:
        """The tasks' current targets and the dampers' distances into the compiled solver."""
        native = self._native
        for level, tasks in self._levels:
            for i, task in tasks:
                if isinstance(task, FrameTask):
                    native.set_frame_target(0, level, i, *task.targets())
                elif isinstance(task, PostureTask):
                    native.set_posture_target(
                        0, level, i, task.target.tolist(), task.path_increment().tolist()
                    )
        for index, damper in self._dampers:
            native.set_damper_distances(
                index,
                damper.security_distance,  # type: ignore[attr-defined]
                damper.influence_distance,  # type: ignore[attr-defined]
            )

    def rows(self, q: FloatArray, level: int, fraction: float | None = None) -> LevelRows:
        """The stacked rows of ``level`` (1 or 2) at ``q`` to the tasks' current targets (errors
        to the target at ``k + fraction``; None: to ``k``)."""
        self._load_targets()
        q = np.ascontiguousarray(q, dtype=float)
        return LevelRows(*self._native.rows(0, level, 0, q, -1.0 if fraction is None else fraction))

    def correct(
        self,
        q: FloatArray,
        applied: FloatArray,
        duration: float | None,
        *,
        include_soft: bool = False,
        fraction: float = 1.0,
    ) -> FloatArray | None:
        """The corrective solve from ``q ⊕ applied`` to the tasks' current targets: ``δ`` (a
        tangent at ``q ⊕ applied``) removing level 1's error to ``k + fraction`` within the joint
        bounds and the velocity budget of the whole step over ``duration`` [s] (None: none), of
        small ``Q``-norm (``include_soft``: the soft tasks' errors in the cost too). None:
        nothing to correct, or no ``δ`` fits."""
        self._load_targets()
        out = self._native.correct(
            0,
            0,
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(applied, dtype=float),
            duration,
            include_soft,
            fraction,
        )
        return None if out is None else np.asarray(out)

    def step(self, q: FloatArray, epsilon: float) -> StepResult:
        """One step from ``q`` with ``ε = epsilon`` [s] to the tasks' current targets."""
        native = self._native
        self._load_targets()
        native.set_state(0, native_state(self._solver.state))
        out = native.step(0, 0, np.ascontiguousarray(q, dtype=float), float(epsilon))
        self._solver.state = python_state(native.state(0))
        increment, T, duration, fallback, errors, solve_time, qp_count, midpoint, after = out[:9]
        bend, ticks = out[9:]
        named = dict(zip(self._names, errors.tolist(), strict=True))
        return StepResult(
            increment,
            T,
            duration,
            ticks,
            fallback,
            named,
            solve_time,
            qp_count,
            midpoint,
            after,
            bend if midpoint is not None else None,
        )


def compiled_step(solver: _Solver, *, rows_only: bool = False) -> CompiledStep:
    """The compiled step of ``solver`` (``rows_only``: for its rows only, a baseline's).

    Raises:
        ConfigurationError: a task, constraint or setting the compiled step does not have.
    """
    built = _build([solver], [], [], given=True, rows_only=rows_only)
    if isinstance(built, str):
        raise ConfigurationError(f"the IK step cannot be built: {built}")
    if not rows_only:
        _use_backend(built.native, solver.settings.qp_solver)
    return CompiledStep(solver, built)
