"""What a step and a path of steps give back (:meth:`retarget.ik.solver.PrioritizedIK.step`,
:func:`retarget.ik.tracking.track_path`), and the row layout of a level."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from retarget.ik.tasks import Task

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
        steps: (S,) the path step each solved step belongs to (``split_bend`` splits a path step
            into several solved steps); None: one solved step per path step.
        min_step_durations: (S,) ``ε`` each solved step had [s] (None: the solver settings').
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
    steps: npt.NDArray[np.int64] | None = None
    min_step_durations: FloatArray | None = None

    @property
    def step_count(self) -> int:
        """Number of steps S."""
        return int(self.step_durations.shape[0])

    @property
    def final_time(self) -> float:
        """Total duration [s]."""
        return float(self.step_durations.sum())


@dataclass(frozen=True)
class StepResult:
    """What one step did.

    Attributes:
        increment: applied tangent increment ``Δq`` (modulated, corrected), (nv,).
        step_duration_qp: ``T`` chosen by the QP (or the fixed ``T``) [s].
        step_duration: duration actually given to the step, ``n T_s`` (or ``T``) [s].
        ticks: ``n`` (1 when there is no control period).
        fallback: level 1 was infeasible and its slack fallback was used, or (with
            ``level1_miss``) the corrective solves left it unmet.
        errors: task error norms at the *start* of the step (vs the sample-``k`` targets)
            [m or rad].
        solve_time: wall time of the QP solves [s].
        qp_count: number of QPs solved.
        midpoint: tangent from the start to the corrected midpoint of the step (None: the straight
            midpoint ``increment / 2``).
    """

    increment: FloatArray
    step_duration_qp: float
    step_duration: float
    ticks: int
    fallback: bool
    errors: dict[str, float]
    solve_time: float
    qp_count: int
    midpoint: FloatArray | None = None
    #: the configuration after the step, ``q ⊕ increment`` (None: not computed by the solver)
    configuration: FloatArray | None = None
    #: largest entry of ``midpoint − increment / 2`` [rad or m] (None: not computed)
    bend: float | None = None


@dataclass
class LevelLayout:
    """Constant structure of a level: where each task's rows go, weights, error groups."""

    tasks: list[Task]
    offsets: list[int]
    size: int
    weights: FloatArray
    gains: FloatArray
    group_starts: npt.NDArray[np.intp]
    group_names: tuple[str, ...]
