"""The per-step results of following a path (:func:`retarget.ik.tracking.track_path`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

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
