"""Discrete-time control (Section III) and the output grid.

* eq. (10): the QP's step duration ``T`` becomes ``n T_s`` with
  ``(n − 1) T_s + T_s/2 < T ≤ n T_s + T_s/2``, ``n ≥ 1``;
* eq. (11): ``Δq`` is modulated by ``n T_s / T`` so the joint velocity ``Δq / T`` is unchanged;
* the output trajectory: each step of ``n`` ticks is filled in at constant velocity on the grid
  ``k T_s`` (vectorised over all rows at once).

For offline use there is a second way onto the grid, :func:`resample_to_grid`: solve with ``T``
continuous (no discretisation) and sample the exact piecewise-linear motion at ``k T_s``. Every grid
speed is then a convex combination of step speeds and every grid position one of step-end positions,
so limits that hold at the steps hold on the grid, and the path is not stretched by eq. 11's factor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from retarget.ik.integration import integrate_base_batch, matrix_to_quaternion, quaternion_to_matrix
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import _native
from retarget.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from retarget.ik.path import PathSolution

FloatArray = npt.NDArray[np.float64]
GridSamples = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


def discretize_step(T: float, control_period: float, minimum: int = 1) -> int:
    """``n`` of eq. (10) for a step duration ``T`` [s] and control period ``T_s`` [s]."""
    n = math.ceil(T / control_period - 0.5 - 1e-9)
    return max(minimum, int(n))


def expand_to_grid(
    model: KinematicModel,
    configurations: FloatArray,
    ticks: npt.NDArray[np.int64],
    control_period: float,
) -> GridSamples:
    """Fill each step of ``n`` ticks at constant velocity on the grid ``k T_s``.

    Args:
        model: the robot.
        configurations: (S + 1, nq) configuration at every step boundary.
        ticks: (S,) ``n`` of every step.
        control_period: ``T_s`` [s].

    Returns:
        times (K,), base positions (K, 3), base quaternions (K, 4) xyzw, joint positions (K, J),
        joint velocities (K, J), with ``K = sum(n) + 1``.
    """
    configurations = np.asarray(configurations, dtype=float)
    ticks = np.asarray(ticks, dtype=np.int64)
    S = ticks.shape[0]
    K = int(ticks.sum()) + 1
    step_of_row = np.repeat(np.arange(S), ticks)
    starts = np.concatenate([[0], np.cumsum(ticks)[:-1]])
    frac = (np.arange(K - 1) - starts[step_of_row]) / ticks[step_of_row]
    times: FloatArray = np.arange(K, dtype=np.float64) * float(control_period)
    theta = configurations[:, model.joint_q_index]
    dtheta = np.diff(theta, axis=0)  # (S, J)
    joints = np.empty((K, theta.shape[1]))
    joints[:-1] = theta[step_of_row] + frac[:, None] * dtheta[step_of_row]
    joints[-1] = theta[-1]
    velocities = np.empty_like(joints)
    velocities[:-1] = (dtheta / (ticks[:, None] * control_period))[step_of_row]
    velocities[-1] = velocities[-2] if K > 1 else 0.0
    if model.floating_base:
        p = configurations[:, :3]
        R = quaternion_to_matrix(configurations[:, 3:7])
        # local twist of each step: pinocchio difference (log6 of M_s^-1 M_{s+1})
        twists = _base_twists(model, configurations)
        bp, bR = integrate_base_batch(
            p[step_of_row], R[step_of_row], frac[:, None] * twists[step_of_row]
        )
        base_p = np.vstack([bp, p[-1:]])
        base_q = np.vstack([matrix_to_quaternion(bR), matrix_to_quaternion(R[-1:])])
    else:
        base_p = np.zeros((K, 3))
        base_q = np.tile([0.0, 0.0, 0.0, 1.0], (K, 1))
    return times, base_p, base_q, joints, velocities


def _base_twists(model: KinematicModel, configurations: FloatArray) -> FloatArray:
    """(S, 6) local twist of the free-flyer over each step (pinocchio ``difference``)."""
    steps = configurations.shape[0] - 1
    if steps <= 0:
        return np.zeros((0, 6))
    return np.stack(
        [model.difference(configurations[s], configurations[s + 1])[:6] for s in range(steps)]
    )


def resample_to_grid(
    model: KinematicModel,
    configurations: FloatArray,
    step_durations: FloatArray,
    control_period: float,
    midpoints: FloatArray | None = None,
    increments: FloatArray | None = None,
) -> GridSamples:
    """Sample the piecewise-linear motion through the step ends at ``k T_s``.

    Args:
        model: the robot.
        configurations: (S + 1, nq) configuration at every step boundary.
        step_durations: (S,) continuous step durations ``T`` [s].
        control_period: ``T_s`` [s].
        midpoints: (S, nv) tangent from each step's start to its midpoint: the motion within a step
            is then the quadratic ``L(τ) = 4τ(1−τ) m + τ(2τ−1) Δq`` through it (None: straight).
        increments: (S, nv) each step's tangent ``Δq`` with ``q_{s+1} = q_s ⊕ Δq`` (the solver's,
            equal to ``q_{s+1} ⊖ q_s`` to rounding); None: taken from the configurations.

    Returns:
        As :func:`expand_to_grid`; the last row is the final configuration, at the first grid time at
        or after the end of the motion. Velocities are forward differences between rows.

    Computed in one pass over the rows by the compiled ``resample_grid`` (``native/grid.cpp``).
    """
    configurations = np.asarray(configurations, dtype=float)
    durations = np.asarray(step_durations, dtype=float)
    none = np.zeros((0, 0))
    if model.floating_base and durations.shape[0] and increments is None:
        increments = _base_twists(model, configurations)
    times, base_p, base_q, joints, velocities = _native.resample_grid(
        configurations,
        durations,
        float(control_period),
        none if midpoints is None else np.asarray(midpoints, dtype=float),
        none if increments is None else np.asarray(increments, dtype=float),
        np.asarray(model.joint_q_index, dtype=np.int64),
        np.asarray(model.joint_v_index, dtype=np.int64),
        np.asarray(model.limits.lower, dtype=float),
        np.asarray(model.limits.upper, dtype=float),
        bool(model.floating_base),
    )
    return times, base_p, base_q, joints, velocities


def to_trajectory(
    model: KinematicModel,
    solution: PathSolution,
    *,
    control_period: float | None,
    source_frame_period: float,
    task_levels: Mapping[str, int],
    robot_name: str | None = None,
    method: str = "decoupled",
    metadata: dict[str, object] | None = None,
    step_frames: npt.NDArray[np.int64] | None = None,
    resample: bool = False,
) -> Trajectory:
    """Turn a solved path into a :class:`Trajectory` on the grid ``k T_s``.

    With ``control_period=None`` every step is one row (times = cumulative step durations).
    ``step_frames`` maps steps to the source frame they move towards (default: step ``s`` -> ``s+1``).
    With ``resample`` the (continuous-time) solution is sampled on the grid by
    :func:`resample_to_grid` instead of being filled in tick by tick.
    """
    ticks = solution.ticks
    if resample:
        if control_period is None:
            raise ValueError("resampling needs a control period")
        times, base_p, base_q, joints, velocities = resample_to_grid(
            model,
            solution.configurations,
            solution.step_durations,
            control_period,
            midpoints=solution.midpoints,
            increments=solution.increments,
        )
        Ts = control_period
    elif control_period is None:
        Ts = 1.0
        times_steps = np.concatenate([[0.0], np.cumsum(solution.step_durations)])
        grid_ticks = np.ones_like(ticks)
    else:
        Ts = control_period
        grid_ticks = ticks
    if not resample:
        times, base_p, base_q, joints, velocities = expand_to_grid(
            model, solution.configurations, grid_ticks, Ts
        )
    if control_period is None:
        times = times_steps
        velocities[:-1] = np.diff(joints, axis=0) / np.diff(times)[:, None]
        if velocities.shape[0] > 1:
            velocities[-1] = velocities[-2]
    starts = np.concatenate([[0.0], np.cumsum(solution.step_durations)[:-1]])
    lim = model.limits
    return Trajectory(
        robot_name=robot_name or model.name,
        joint_names=model.joint_names,
        times=times,
        base_positions=base_p,
        base_quaternions=base_q,
        joint_positions=joints,
        joint_velocities=velocities,
        control_period=float(control_period if control_period is not None else 0.0),
        source_frame_period=float(source_frame_period),
        step_start_times=starts,
        step_durations=np.asarray(solution.step_durations, dtype=float),
        step_durations_qp=np.asarray(solution.step_durations_qp, dtype=float),
        step_frames=(
            np.arange(1, solution.step_count + 1, dtype=np.int64)
            if step_frames is None
            else np.asarray(step_frames, dtype=np.int64)
        ),
        task_errors={k: np.asarray(v, dtype=float) for k, v in solution.task_errors.items()},
        task_levels=dict(task_levels),
        fallback_steps=np.asarray(solution.fallback, dtype=bool),
        solve_times=np.asarray(solution.solve_times, dtype=float),
        joint_lower_limits=lim.lower.copy(),
        joint_upper_limits=lim.upper.copy(),
        joint_velocity_limits=lim.velocity.copy(),
        fixed_base=not model.floating_base,
        method=method,
        metadata=dict(metadata or {}),
    )
