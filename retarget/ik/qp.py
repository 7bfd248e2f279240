"""Dense QP backends behind one call.

The problem form is the one every step builds::

    min ½ xᵀ H x + fᵀ x
    s.t. x_lower ≤ x ≤ x_upper                 (simple bounds, ±inf allowed)
         row_lower ≤ C x ≤ row_upper           (two-sided rows; equal bounds = equality)

``daqp`` is called directly (its native form is exactly this one, and skipping the qpsolvers wrapper
saves ~30 µs a call); every other backend goes through ``qpsolvers.solve_qp``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from retarget.errors import SolverError

FloatArray = npt.NDArray[np.float64]

#: daqp's "infinity" for bounds.
_BIG = 1e30
#: Finite stand-in for an infinite variable bound for the other backends (no step is that large).
_FAR = 1e4
#: Backend used when none is named: fastest measured here (benchmarks/README.md).
DEFAULT_QP_SOLVER = "daqp"
#: DAQP's equality reduction (-1: off, 0: auto, 1: on). Off: the level-1 rows are handled as active
#: constraints of the dual active set instead of being eliminated by a QR first, which is faster
#: on these QPs (12 equality rows, ~45 variables): LAFAN1 on jvrc1, compiled step, solve 0.73 ->
#: 0.64 s, every figure of the run unchanged (the same optimum). The compiled step
#: (retarget/ik/native/step.cpp) uses the same setting.
DAQP_EQ_REDUCTION = -1


@dataclass
class QPProblem:
    """A dense QP in the form of this module's docstring (arrays are not copied)."""

    H: FloatArray
    f: FloatArray
    C: FloatArray
    row_lower: FloatArray
    row_upper: FloatArray
    x_lower: FloatArray
    x_upper: FloatArray

    @property
    def size(self) -> int:
        """Number of variables."""
        return int(self.f.shape[0])


class QPSolution(NamedTuple):
    """Result of one solve: ``x`` is None when no solution was found."""

    x: FloatArray | None
    found: bool
    solve_time: float
    status: int


def available_qp_solvers() -> list[str]:
    """Names of the installed QP backends (imports qpsolvers: ~0.3 s, so only when asked)."""
    import qpsolvers

    return list(qpsolvers.available_solvers)


def check_qp_solver(name: str) -> str:
    """Return ``name`` if that backend is installed.

    Raises:
        SolverError: unknown or not installed (lists the installed ones).
    """
    if name == DEFAULT_QP_SOLVER:
        try:
            import daqp  # noqa: F401
        except ImportError:
            pass
        else:
            return name
    installed = available_qp_solvers()
    if name not in installed:
        listed = ", ".join(sorted(installed))
        raise SolverError(f"QP solver '{name}' is not installed; installed: {listed}")
    return name


def solve(problem: QPProblem, solver: str = DEFAULT_QP_SOLVER) -> QPSolution:
    """Solve ``problem`` with the named backend.

    Raises:
        SolverError: the backend is not installed.
    """
    start = time.perf_counter()
    if solver == "daqp":
        x, status = _solve_daqp(problem)
    else:
        x, status = _solve_qpsolvers(problem, solver)
    elapsed = time.perf_counter() - start
    found = x is not None and np.count_nonzero(np.isfinite(x)) == x.size
    return QPSolution(x if found else None, found, elapsed, status)


_daqp_solve: Callable[..., tuple[Any, Any, int, Any]] | None = None


def _solve_daqp(problem: QPProblem) -> tuple[FloatArray | None, int]:
    global _daqp_solve
    if _daqp_solve is None:
        import daqp

        _daqp_solve = daqp.solve
    n = problem.f.shape[0]
    m = problem.C.shape[0]
    upper = np.empty(n + m)
    lower = np.empty(n + m)
    np.minimum(problem.x_upper, _BIG, out=upper[:n])
    np.maximum(problem.x_lower, -_BIG, out=lower[:n])
    np.minimum(problem.row_upper, _BIG, out=upper[n:])
    np.maximum(problem.row_lower, -_BIG, out=lower[n:])
    sense = np.zeros(n + m, dtype=np.intc)
    sense[n:][problem.row_lower == problem.row_upper] = 5
    x, _, exitflag, _ = _daqp_solve(
        problem.H, problem.f, problem.C, upper, lower, sense, eq_reduction=DAQP_EQ_REDUCTION
    )
    return (np.asarray(x) if exitflag > 0 else None), int(exitflag)


def _solve_qpsolvers(problem: QPProblem, solver: str) -> tuple[FloatArray | None, int]:
    import warnings

    import qpsolvers

    eq = problem.row_lower == problem.row_upper
    up = ~eq & np.isfinite(problem.row_upper)
    lo = ~eq & np.isfinite(problem.row_lower)
    G = np.vstack([problem.C[up], -problem.C[lo]])
    h = np.concatenate([problem.row_upper[up], -problem.row_lower[lo]])
    A = problem.C[eq] if eq.any() else None
    b = problem.row_upper[eq] if eq.any() else None
    # interior-point backends dislike 1e30: a finite box far outside any step is used instead
    lb = np.where(np.isfinite(problem.x_lower), problem.x_lower, -_FAR)
    ub = np.where(np.isfinite(problem.x_upper), problem.x_upper, _FAR)
    # dense-to-sparse conversions and "infeasible" statuses are expected here: the status is
    # returned (None) and the caller falls back; the user should not see solver chatter
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            x = qpsolvers.solve_qp(
                problem.H,
                problem.f,
                G if G.shape[0] else None,
                h if h.shape[0] else None,
                A,
                b,
                lb,
                ub,
                solver=solver,
            )
        except (ValueError, qpsolvers.SolverError):  # numerical failure = not found
            return None, -1
    return (None, -1) if x is None else (np.asarray(x), 1)
