"""The retargeted motion: what the pipeline produces and every writer consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Trajectory:
    """A time-stamped joint trajectory of a floating-base (or fixed-base) robot.

    Rows are samples of the output grid ``k * control_period`` (strictly increasing); each solver step
    spans ``n`` grid ticks filled in at constant velocity. Per-step arrays (length S) describe the solver
    steps: step ``s`` runs from ``step_start_times[s]`` for ``step_durations[s]`` seconds.

    Attributes:
        robot_name: name of the robot (settings name, or the URDF's robot name).
        joint_names: actuated joint names, in URDF order (the CSV columns after the base).
        times: (K,) sample times [s].
        base_positions: (K, 3) root link position in the world [m] (Z up, ground z = 0).
        base_quaternions: (K, 4) root link orientation, quaternion (x, y, z, w).
        joint_positions: (K, J) joint angles [rad] (or [m] for prismatic joints).
        joint_velocities: (K, J) joint velocities over the step that starts at each row [rad/s]
            (the last row repeats the previous one).
        control_period: grid period T_s [s].
        source_frame_period: period of the source motion samples [s].
        step_start_times: (S,) start time of each solver step [s].
        step_durations: (S,) step duration on the grid, ``n * T_s`` [s].
        step_durations_qp: (S,) step duration T chosen by the QP before discretisation [s].
        step_frames: (S,) index of the source frame each step moves *to*.
        task_errors: task name -> (S,) error norm after each step [m for positions, rad for
            orientations; a 6-D pose task is split into ``<name>.position`` and ``<name>.orientation``].
        task_levels: task name (as in ``task_errors``) -> priority level (1 hard, 2 soft).
        fallback_steps: (S,) True where level 1 was infeasible and the slack fallback was used.
        solve_times: (S,) wall time of each step's QP solves [s].
        joint_lower_limits, joint_upper_limits: (J,) position limits [rad].
        joint_velocity_limits: (J,) velocity limits in force during the run [rad/s] (already derated).
        fixed_base: True for a fixed-base robot (base columns constant).
        method: solver method name ("decoupled", "conventional", "pseudoinverse").
        metadata: free-form extra information (clip name, robot URDF path, options).
    """

    robot_name: str
    joint_names: tuple[str, ...]
    times: FloatArray
    base_positions: FloatArray
    base_quaternions: FloatArray
    joint_positions: FloatArray
    joint_velocities: FloatArray
    control_period: float
    source_frame_period: float
    step_start_times: FloatArray
    step_durations: FloatArray
    step_durations_qp: FloatArray
    step_frames: npt.NDArray[np.int64]
    task_errors: dict[str, FloatArray]
    task_levels: dict[str, int]
    fallback_steps: BoolArray
    solve_times: FloatArray
    joint_lower_limits: FloatArray
    joint_upper_limits: FloatArray
    joint_velocity_limits: FloatArray
    fixed_base: bool = False
    method: str = "decoupled"
    metadata: dict[str, object] = field(default_factory=dict)

    @property
    def sample_count(self) -> int:
        """Number of rows K."""
        return int(self.times.shape[0])

    @property
    def step_count(self) -> int:
        """Number of solver steps S."""
        return int(self.step_durations.shape[0])

    @property
    def duration(self) -> float:
        """Duration of the output motion [s]."""
        return float(self.times[-1] - self.times[0]) if self.sample_count else 0.0
