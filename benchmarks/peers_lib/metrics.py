"""Every method measured the same way: one row of the benchmark table.

A peer's output (one configuration per source frame) is wrapped into a
:class:`retarget.trajectory.Trajectory` with ``times = k · frame period`` and measured by
:func:`retarget.quality.evaluate_trajectory`, exactly as our own trajectories are: limit violations,
foot skating. Task errors of a peer are measured by forward kinematics at every frame against that
frame's targets; ours are the solver's own record after the last (sub-)step into every frame (the
same quantity: the pose reached at the frame's instant against the frame's target).

Pose fidelity (:func:`retarget.quality.pose.measure_pose`) and self-collision
(:func:`retarget.quality.self_collision.measure_self_collision`) are measured on every method's
trajectory the same way too (:func:`fidelity_extras`): a peer's rows are its frames, ours the output
grid; both compare with the performer at the same source time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from peers_lib.problem import PeerProblem, PeerRun
from retarget.body import FEET, HANDS, PELVIS, BodyTargets
from retarget.mocap.motion import Motion
from retarget.quality import VELOCITY_TOLERANCE, evaluate_trajectory
from retarget.robot import Robot
from retarget.robot.kinematics import frame_trajectories
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]

#: The keys of every ``peers.json`` object, in order (issue 7).
JSON_KEYS = (
    "method",
    "robot",
    "clip",
    "frames",
    "frames_per_second",
    "position_violations",
    "velocity_violations",
    "feet_error_max_m",
    "hands_error_mean_m",
    "pelvis_error_mean_m",
    "skate_mean_mm_s",
    "time_dilation",
)


@dataclass(frozen=True)
class BenchmarkRow:
    """One method on one robot and clip.

    Attributes:
        method: ``decoupled``, ``conventional``, ``pink``, ``mink`` or ``placo``.
        robot: robot name.
        clip: clip label.
        frames: source frames retargeted.
        frames_per_second: source frames per second of IK wall time, one core [1/s].
        position_violations: joint-samples beyond a position limit (``retarget.quality`` tolerance).
        velocity_violations: joint-steps above a velocity limit, between consecutive output rows.
        feet_error_max_m: largest foot position error over both feet and all frames [m].
        hands_error_mean_m: mean hand position error over both hands and all frames [m].
        pelvis_error_mean_m: mean pelvis position error [m].
        skate_mean_mm_s: mean horizontal sole speed while on the ground [mm/s].
        time_dilation: output duration / source duration [-] (1 for the peers by construction).
        extras: figures beyond the issue's keys (not written to the JSON), e.g. our velocity
            violations with the output resampled at the clip's frame rate, QP failures of a peer.
    """

    method: str
    robot: str
    clip: str
    frames: int
    frames_per_second: float
    position_violations: int
    velocity_violations: int
    feet_error_max_m: float
    hands_error_mean_m: float
    pelvis_error_mean_m: float
    skate_mean_mm_s: float
    time_dilation: float
    extras: dict[str, float] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        """The issue's keys only, in order."""
        return {key: getattr(self, key) for key in JSON_KEYS}


def peer_trajectory(problem: PeerProblem, run: PeerRun) -> Trajectory:
    """A peer's per-frame configurations as a Trajectory on the clip's own time grid.

    Task errors are measured by forward kinematics against each frame's targets (positions [m],
    orientations [rad]); feet are level 1, the rest level 2.
    """
    robot = problem.robot
    q = np.asarray(run.configurations, dtype=float)
    n = q.shape[0]
    period = problem.frame_period
    theta = q[:, robot.model.joint_q_index]
    velocities = np.zeros_like(theta)
    if n > 1:
        velocities[:-1] = np.diff(theta, axis=0) / period
        velocities[-1] = velocities[-2]
    errors = frame_errors(robot, problem.targets, q, problem.task_bodies)
    steps = max(n - 1, 0)
    limits = robot.model.limits
    return Trajectory(
        robot_name=robot.name,
        joint_names=tuple(robot.model.joint_names),
        times=np.arange(n, dtype=np.float64) * period,
        base_positions=q[:, :3],
        base_quaternions=q[:, 3:7],
        joint_positions=theta,
        joint_velocities=velocities,
        control_period=period,
        source_frame_period=period,
        step_start_times=np.arange(steps) * period,
        step_durations=np.full(steps, period),
        step_durations_qp=np.full(steps, period),
        step_frames=np.arange(1, n, dtype=np.int64),
        task_errors={name: e[1:] for name, e in errors.items()},
        task_levels={name: 1 if name.split(".")[0] in FEET else 2 for name in errors},
        fallback_steps=np.zeros(steps, dtype=bool),
        solve_times=np.full(steps, run.solve_seconds / steps if steps else 0.0),
        joint_lower_limits=limits.lower.copy(),
        joint_upper_limits=limits.upper.copy(),
        joint_velocity_limits=limits.velocity.copy(),
        method=run.method,
        metadata={"source_duration": steps * period},
    )


def frame_errors(
    robot: Robot, targets: BodyTargets, configurations: FloatArray, bodies: tuple[str, ...]
) -> dict[str, FloatArray]:
    """Per-frame task errors of configurations against the targets of the same frames.

    Args:
        robot: the robot.
        targets: the clip's targets.
        configurations: (N, nq) one configuration per source frame (pinocchio layout).
        bodies: task bodies to measure.

    Returns:
        ``<body>.position`` -> (N,) position error [m] and ``<body>.orientation`` -> (N,) rotation
        angle between the frame and its target [rad].
    """
    q = np.asarray(configurations, dtype=float)
    frames = {body: robot.frames[body] for body in bodies}
    poses = frame_trajectories(
        robot.model, q[:, :3], q[:, 3:7], q[:, robot.model.joint_q_index], frames.values()
    )
    errors = {}
    for body, frame in frames.items():
        pose = poses[frame]
        errors[f"{body}.position"] = np.linalg.norm(
            pose.positions - targets.positions[body], axis=1
        )
        relative = np.einsum("nji,njk->nik", pose.rotations, targets.rotations[body])
        cos = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        errors[f"{body}.orientation"] = np.arccos(cos)
    return errors


def _error_figures(errors: dict[str, FloatArray]) -> tuple[float, float, float]:
    """(feet max, hands mean, pelvis mean) position errors [m]."""
    feet = np.concatenate([errors[f"{b}.position"] for b in FEET])
    hands = [errors[f"{b}.position"] for b in HANDS if f"{b}.position" in errors]
    pelvis = errors.get(f"{PELVIS}.position")
    return (
        float(feet.max()),
        float(np.concatenate(hands).mean()) if hands else float("nan"),
        float(pelvis.mean()) if pelvis is not None else float("nan"),
    )


def _row(
    method: str,
    robot: str,
    clip: str,
    frames: int,
    solve_seconds: float,
    quality: Any,
    errors: dict[str, FloatArray],
    extras: dict[str, float],
) -> BenchmarkRow:
    """A table row from the measured quality and per-frame errors (same for peers and ours)."""
    feet, hands, pelvis = _error_figures(errors)
    return BenchmarkRow(
        method=method,
        robot=robot,
        clip=clip,
        frames=frames,
        frames_per_second=(frames - 1) / solve_seconds if solve_seconds > 0 else float("nan"),
        position_violations=quality.position_violations,
        velocity_violations=quality.velocity_violations,
        feet_error_max_m=feet,
        hands_error_mean_m=hands,
        pelvis_error_mean_m=pelvis,
        skate_mean_mm_s=quality.foot_skating_mean,
        time_dilation=quality.time_dilation,
        extras={"worst_velocity_ratio": quality.worst_velocity_ratio, **extras},
    )


#: The pose and self-collision figures of :func:`fidelity_extras`: key, label, unit scale, format.
FIDELITY_KEYS: Final = (
    ("pose_mean_deg", "pose mean [deg]", 1.0, ".1f"),
    ("pose_p95_deg", "pose p95 [deg]", 1.0, ".1f"),
    ("pose_unlike_share", "unlike [%]", 100.0, ".0f"),
    ("root_speed_ratio", "root speed [x]", 1.0, ".1f"),
    ("hip_path_ratio", "hip path [x]", 1.0, ".2f"),
    ("contact_share", "rows in contact [%]", 100.0, ".1f"),
    ("contact_deepest_m", "deepest contact [mm]", 1000.0, ".0f"),
)


def fidelity_extras(robot: Robot, motion: Motion, trajectory: Trajectory) -> dict[str, float]:
    """Pose fidelity and self-collision of a trajectory against its performer (``FIDELITY_KEYS``)."""
    from retarget.quality.pose import measure_pose
    from retarget.quality.self_collision import measure_self_collision

    pose = measure_pose(robot, motion, trajectory)
    contact = measure_self_collision(robot, motion, trajectory)
    return {
        "pose_mean_deg": pose.mean,
        "pose_p95_deg": pose.p95,
        "pose_unlike_share": pose.unlike_share,
        "root_speed_ratio": pose.root_speed_ratio,
        "hip_path_ratio": pose.path_ratio,
        "contact_share": contact.contact_share,
        "contact_deepest_m": contact.deepest,
    }


def peer_row(
    problem: PeerProblem, run: PeerRun, clip: str, motion: Motion | None = None
) -> BenchmarkRow:
    """Measure a peer's run (with ``motion``, the performer: pose and self-collision too)."""
    trajectory = peer_trajectory(problem, run)
    quality = evaluate_trajectory(problem.robot, trajectory)
    fidelity = {} if motion is None else fidelity_extras(problem.robot, motion, trajectory)
    return _row(
        run.method,
        problem.robot.name,
        clip,
        problem.frame_count,
        run.solve_seconds,
        quality,
        trajectory.task_errors,
        {"qp_failures": float(run.failed_frames), **fidelity},
    )


def frame_end_errors(trajectory: Trajectory) -> dict[str, FloatArray]:
    """Our solver's task errors after the last (sub-)step into every source frame."""
    frames = np.asarray(trajectory.step_frames)
    last = np.ones(frames.size, dtype=bool)
    last[:-1] = frames[1:] != frames[:-1]
    return {name: np.asarray(e, dtype=float)[last] for name, e in trajectory.task_errors.items()}


def velocity_violations_at_rate(trajectory: Trajectory, period: float) -> tuple[int, float]:
    """Velocity violations of a trajectory resampled every ``period`` seconds (linearly).

    Returns:
        (joint-steps above their limit by more than ``VELOCITY_TOLERANCE``, worst speed / limit).
    """
    times = np.asarray(trajectory.times, dtype=float)
    grid = np.arange(times[0], times[-1] + 1e-12, period)
    theta = np.asarray(trajectory.joint_positions, dtype=float)
    index = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, times.size - 2)
    fraction = ((grid - times[index]) / (times[index + 1] - times[index]))[:, None]
    sampled = theta[index] * (1.0 - fraction) + theta[index + 1] * fraction
    if sampled.shape[0] < 2:
        return 0, 0.0
    ratio = (
        np.abs(np.diff(sampled, axis=0)) / np.diff(grid)[:, None] / trajectory.joint_velocity_limits
    )
    return int(np.count_nonzero(ratio > 1.0 + VELOCITY_TOLERANCE)), float(ratio.max())


def ours_row(
    result: Any, robot: Robot, clip: str, method: str, motion: Motion | None = None
) -> BenchmarkRow:
    """Measure one of our runs (a ``retarget.pipeline.RetargetResult``; with ``motion``, the
    performer: pose and self-collision too)."""
    trajectory: Trajectory = result.trajectory
    fidelity = {} if motion is None else fidelity_extras(robot, motion, trajectory)
    quality = result.quality
    at_rate, at_rate_ratio = velocity_violations_at_rate(trajectory, result.targets.frame_period)
    return _row(
        method,
        robot.name,
        clip,
        result.targets.frame_count,
        float(result.timings["solve"]),
        quality,
        frame_end_errors(trajectory),
        {
            "velocity_violations_at_clip_rate": float(at_rate),
            "worst_velocity_ratio_at_clip_rate": at_rate_ratio,
            "level1_fallback_steps": float(quality.fallback_steps),
            **fidelity,
        },
    )
