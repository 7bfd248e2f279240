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

    def source_times(self) -> FloatArray:
        """(K,) source (performer) time of every output row [s of source time].

        Robot time maps to source time through the solver steps: step ``s`` moves from the source
        frame the previous step reached (the first step: from ``step_frames[0] - 1``) to
        ``step_frames[s]``; the steps that move to the same frame (sub-steps of one frame, split
        steps) share that frame interval equally, and within a step source time advances with the
        fraction of its duration elapsed. Times are relative to the clip's first frame (frame 0),
        so a run of the whole clip starts at 0 and ends at its duration ``(N - 1) * frame period``;
        where a step is not dilated (duration = its share of the frame period), source time
        advances as fast as robot time.
        """
        frames = np.asarray(self.step_frames, dtype=np.float64)
        S = frames.shape[0]
        if S == 0:
            return np.zeros(self.sample_count)
        # the boundaries of runs of steps that move to the same frame
        new_run = np.concatenate([[True], frames[1:] != frames[:-1]])
        run_id = np.cumsum(new_run) - 1
        run_first = np.flatnonzero(new_run)
        run_length = np.diff(np.concatenate([run_first, [S]]))
        run_frame = frames[run_first]
        run_start = np.concatenate([[run_frame[0] - 1.0], run_frame[:-1]])
        position = np.arange(S) - run_first[run_id] + 1  # 1..m within the run
        step_end = run_start[run_id] + position / run_length[run_id] * (
            run_frame[run_id] - run_start[run_id]
        )
        boundary_frames = np.concatenate([[run_start[0]], step_end])
        knots = np.concatenate(
            [[self.step_start_times[0]], self.step_start_times + self.step_durations]
        )
        frame_at_row = np.interp(self.times, knots, boundary_frames)
        result: FloatArray = frame_at_row * float(self.source_frame_period)
        return result
