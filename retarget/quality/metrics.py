"""Limits, feet and task errors of a retargeted trajectory (SPEC §5).

Everything is computed on the output rows by forward kinematics of the robot's URDF model:

* **joint positions** outside the URDF limits by more than ``POSITION_TOLERANCE`` [rad] (count of
  joint-samples, worst excess);
* **joint speeds** ``|θ[k+1] - θ[k]| / (t[k+1] - t[k])`` above the velocity limit in force during
  the run (``Trajectory.joint_velocity_limits``, already derated) by more than
  ``VELOCITY_TOLERANCE`` (count of joint-steps, worst ratio speed / limit);
* **foot skating**: horizontal speed of each sole while it is on the ground [mm/s]. Between rows k
  and k+1 the sole's corner that is lowest at row k is followed (a foot rolling over its toe or heel
  edge does not skate). A foot is on the ground over that interval when its lowest corner is within
  ``CONTACT_HEIGHT`` of ``z = 0`` at both rows — or, when ``contacts`` are given, when it is flagged
  in contact at both ends;
* **ground penetration**: how far the lowest sole corner goes below ``z = 0`` [m];
* **task errors** (from the solver's own per-step record), **time dilation** and solve times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.body import FEET
from retarget.errors import ConfigurationError
from retarget.robot.kinematics import frame_trajectories
from retarget.robot.loading import Robot
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: A joint position beyond its limit by more than this is a violation [rad].
POSITION_TOLERANCE: Final = 1e-6
#: A joint speed above its limit by more than this fraction is a violation [-].
VELOCITY_TOLERANCE: Final = 1e-3
#: A sole whose lowest corner is at most this high is on the ground [m].
CONTACT_HEIGHT: Final = 0.005


@dataclass(frozen=True)
class ErrorStatistics:
    """Statistics of one task's error over the solver steps.

    Attributes:
        level: priority level (1 hard, 2 soft).
        mean: mean error [m or rad].
        p95: 95th percentile [m or rad].
        max: largest error [m or rad].
    """

    level: int
    mean: float
    p95: float
    max: float


@dataclass(frozen=True)
class SkatingStatistics:
    """Horizontal sole speed of one foot while on the ground.

    Attributes:
        contact_steps: number of row intervals with the foot on the ground.
        mean: mean speed over those intervals [mm/s] (0 when there are none).
        max: largest speed [mm/s].
    """

    contact_steps: int
    mean: float
    max: float


@dataclass(frozen=True)
class QualityMetrics:
    """All SPEC §5 figures of one trajectory.

    Attributes:
        sample_count: output rows K.
        step_count: solver steps S.
        source_duration: duration of the source motion covered [s].
        duration: duration of the output motion [s].
        time_dilation: ``duration / source_duration`` (> 1: slowed down) [-].
        position_violations: joint-samples beyond a position limit by > ``POSITION_TOLERANCE``.
        worst_position_excess: largest excess beyond a position limit [rad] (0 if none).
        worst_position_joint: joint of that excess ("" if none).
        velocity_violations: joint-steps above a velocity limit by > ``VELOCITY_TOLERANCE``.
        worst_velocity_ratio: largest speed / limit over all joint-steps [-].
        worst_velocity_joint: joint of that ratio.
        foot_skating: foot body -> skating statistics.
        ground_penetration: deepest sole corner below ``z = 0`` [m] (0 if never below).
        task_errors: task name (as in ``Trajectory.task_errors``) -> statistics.
        level1_error_max: largest level-1 error over tasks and steps [m or rad] (0 if no such task).
        fallback_steps: steps where level 1 was infeasible and its slack fallback was used.
        solve_time_mean: mean wall time of a step's QP solves [s].
        solve_time_max: largest wall time of a step's QP solves [s].
    """

    sample_count: int
    step_count: int
    source_duration: float
    duration: float
    time_dilation: float
    position_violations: int
    worst_position_excess: float
    worst_position_joint: str
    velocity_violations: int
    worst_velocity_ratio: float
    worst_velocity_joint: str
    foot_skating: dict[str, SkatingStatistics]
    ground_penetration: float
    task_errors: dict[str, ErrorStatistics]
    level1_error_max: float
    fallback_steps: int
    solve_time_mean: float
    solve_time_max: float

    @property
    def limit_violations(self) -> int:
        """Position plus velocity violations (must be 0)."""
        return self.position_violations + self.velocity_violations

    @property
    def foot_skating_mean(self) -> float:
        """Mean skating speed over both feet's ground intervals [mm/s]."""
        steps = sum(s.contact_steps for s in self.foot_skating.values())
        total = sum(s.mean * s.contact_steps for s in self.foot_skating.values())
        return total / steps if steps else 0.0

    @property
    def foot_skating_max(self) -> float:
        """Largest skating speed of any foot [mm/s]."""
        return max((s.max for s in self.foot_skating.values()), default=0.0)

    def as_dict(self) -> dict[str, object]:
        """Plain-data form (JSON-ready) including the derived figures."""
        data: dict[str, object] = asdict(self)
        data["limit_violations"] = self.limit_violations
        data["foot_skating_mean"] = self.foot_skating_mean
        data["foot_skating_max"] = self.foot_skating_max
        return data


def joint_columns(robot: Robot, trajectory: Trajectory) -> FloatArray:
    """(K, J) trajectory joint columns in ``robot.model.joint_names`` order.

    Raises:
        ConfigurationError: the trajectory lacks some of the robot's joints.
    """
    names = robot.model.joint_names
    if tuple(trajectory.joint_names) == tuple(names):
        return np.asarray(trajectory.joint_positions, dtype=float)
    missing = sorted(set(names) - set(trajectory.joint_names))
    if missing:
        raise ConfigurationError(
            f"trajectory of robot '{trajectory.robot_name}' lacks joints of robot '{robot.name}': "
            f"{', '.join(missing[:5])}"
        )
    columns = [trajectory.joint_names.index(n) for n in names]
    return np.asarray(trajectory.joint_positions, dtype=float)[:, columns]


def _position_violations(
    theta: FloatArray, lower: FloatArray, upper: FloatArray
) -> tuple[int, float, int]:
    excess = lower - theta  # then max(lower − θ, θ − upper), in place
    np.maximum(excess, theta - upper, out=excess)
    count = int(np.count_nonzero(excess > POSITION_TOLERANCE))
    if excess.size == 0:
        return 0, 0.0, -1
    flat = int(np.argmax(excess))
    worst = float(max(excess.flat[flat], 0.0))
    return count, worst, flat % theta.shape[1] if worst > 0.0 else -1


def _velocity_violations(
    theta: FloatArray, times: FloatArray, limits: FloatArray
) -> tuple[int, float, int]:
    if theta.shape[0] < 2:
        return 0, 0.0, -1
    ratio = np.abs(np.diff(theta, axis=0))  # |Δθ| / Δt / limit, in place
    ratio /= np.diff(times)[:, None]
    ratio /= limits
    count = int(np.count_nonzero(ratio > 1.0 + VELOCITY_TOLERANCE))
    flat = int(np.argmax(ratio))
    return count, float(ratio.flat[flat]), flat % theta.shape[1]


def interval_contacts(trajectory: Trajectory, contacts: BoolArray) -> BoolArray:
    """(K-1,) contact flag of each row interval ``k -> k+1`` from a contact sequence.

    Args:
        trajectory: the trajectory.
        contacts: (K,) flags per output row, or (N,) flags per source frame (then the interval's
            flag is that of both source frames its solver step moves between).

    Raises:
        ConfigurationError: the length fits neither.
    """
    flags = np.asarray(contacts, dtype=bool)
    k = trajectory.sample_count
    if flags.shape == (k,):
        return flags[:-1] & flags[1:]
    frames = np.asarray(trajectory.step_frames, dtype=np.int64)
    if flags.ndim != 1 or frames.size == 0 or frames.max() >= flags.size:
        raise ConfigurationError(
            f"contact flags of length {flags.size} fit neither the {k} output rows nor the source "
            f"frames of the trajectory (up to frame {int(frames.max()) if frames.size else 0})"
        )
    step = np.searchsorted(trajectory.step_start_times, trajectory.times[:-1], side="right") - 1
    step = np.clip(step, 0, frames.size - 1)
    target = frames[step]
    origin = np.where(step > 0, frames[np.maximum(step - 1, 0)], np.maximum(frames[0] - 1, 0))
    return flags[target] & flags[origin]


def _skating(
    corners: FloatArray, times: FloatArray, in_contact: BoolArray | None
) -> tuple[SkatingStatistics, float]:
    """Skating of one foot from its (K, 4, 3) world sole corners; also its deepest penetration."""
    heights = corners[:, :, 2]
    lowest = np.argmin(heights, axis=1)
    lowest_height = heights[np.arange(heights.shape[0]), lowest]
    penetration = float(max(-lowest_height.min(), 0.0)) if heights.size else 0.0
    if heights.shape[0] < 2:
        return SkatingStatistics(0, 0.0, 0.0), penetration
    if in_contact is None:
        on_ground = lowest_height <= CONTACT_HEIGHT
        in_contact = on_ground[:-1] & on_ground[1:]
    rows = np.arange(heights.shape[0] - 1)
    start = corners[rows, lowest[:-1], :2]
    end = corners[rows + 1, lowest[:-1], :2]
    speed = np.linalg.norm(end - start, axis=1) / np.diff(times) * 1000.0
    speed = speed[in_contact]
    if speed.size == 0:
        return SkatingStatistics(0, 0.0, 0.0), penetration
    return SkatingStatistics(int(speed.size), float(speed.mean()), float(speed.max())), penetration


def _source_duration(trajectory: Trajectory) -> float:
    frames = np.asarray(trajectory.step_frames)
    if "source_duration" in trajectory.metadata:
        return float(trajectory.metadata["source_duration"])  # type: ignore[arg-type]
    if frames.size == 0:
        return 0.0
    first = max(int(frames.min()) - 1, 0)
    return float(int(frames.max()) - first) * trajectory.source_frame_period


def _error_statistics(trajectory: Trajectory) -> dict[str, ErrorStatistics]:
    stats = {}
    for name, errors in trajectory.task_errors.items():
        e = np.asarray(errors, dtype=float)
        e = e[np.isfinite(e)]  # NaN: the task was not active at that step
        if e.size == 0:
            continue
        stats[name] = ErrorStatistics(
            level=int(trajectory.task_levels.get(name, 2)),
            mean=float(e.mean()),
            p95=float(np.percentile(e, 95)),
            max=float(e.max()),
        )
    return stats


def world_points(rotations: FloatArray, positions: FloatArray, local: FloatArray) -> FloatArray:
    """(K, C, 3) points given in a frame, in the world: ``R p + t`` for (K, 3, 3) rotations,
    (K, 3) positions [m] and (C, 3) local points [m].

    The values of ``np.einsum("kij,cj->kci", R, p) + t`` bit for bit (its sum is
    ``(R_i0 p_0 + R_i2 p_2) + R_i1 p_1``; tested), a sixth of its time: column by column over
    the rows instead of einsum's loop per output entry.
    """
    R = np.asarray(rotations, dtype=float)
    points = np.asarray(local, dtype=float)
    out = np.empty((R.shape[0], points.shape[0], 3))
    for c, (x, y, z) in enumerate(points):
        out[:, c, :] = (R[:, :, 0] * x + R[:, :, 2] * z) + R[:, :, 1] * y
    out += np.asarray(positions, dtype=float)[:, None, :]
    return out


def evaluate_trajectory(
    robot: Robot,
    trajectory: Trajectory,
    contacts: Mapping[str, BoolArray] | None = None,
) -> QualityMetrics:
    """Measure a trajectory (SPEC §5; see the module docstring for the definitions).

    Args:
        robot: the robot the trajectory was made for (its URDF limits and soles are used).
        trajectory: the output trajectory.
        contacts: optional foot body -> contact flags, per output row (K,) or per source frame; when
            given, skating is measured over the flagged intervals instead of by sole height.

    Raises:
        ConfigurationError: the trajectory's joints are not the robot's, or contact flags have a
            length that fits neither rows nor source frames.
    """
    theta = joint_columns(robot, trajectory)
    times = np.asarray(trajectory.times, dtype=float)
    limits = robot.model.limits
    pos_count, pos_worst, pos_joint = _position_violations(theta, limits.lower, limits.upper)
    if tuple(trajectory.joint_names) == tuple(robot.model.joint_names):
        velocity_limits = np.asarray(trajectory.joint_velocity_limits, dtype=float)
    else:
        order = [trajectory.joint_names.index(n) for n in robot.model.joint_names]
        velocity_limits = np.asarray(trajectory.joint_velocity_limits, dtype=float)[order]
    vel_count, vel_worst, vel_joint = _velocity_violations(theta, times, velocity_limits)

    foot_frames = [robot.frames[f] for f in FEET]
    poses = frame_trajectories(
        robot.model, trajectory.base_positions, trajectory.base_quaternions, theta, foot_frames
    )
    skating, penetration = {}, 0.0
    for foot, frame in zip(FEET, foot_frames, strict=True):
        pose = poses[frame]
        local = robot.soles[foot].corners()
        corners = world_points(pose.rotations, pose.positions, local)
        flags = (
            None
            if contacts is None or foot not in contacts
            else interval_contacts(trajectory, contacts[foot])
        )
        skating[foot], depth = _skating(corners, times, flags)
        penetration = max(penetration, depth)

    errors = _error_statistics(trajectory)
    level1 = [s.max for s in errors.values() if s.level == 1]
    source_duration = _source_duration(trajectory)
    solve = np.asarray(trajectory.solve_times, dtype=float)
    names = robot.model.joint_names
    return QualityMetrics(
        sample_count=trajectory.sample_count,
        step_count=trajectory.step_count,
        source_duration=source_duration,
        duration=trajectory.duration,
        time_dilation=trajectory.duration / source_duration if source_duration > 0 else 1.0,
        position_violations=pos_count,
        worst_position_excess=pos_worst,
        worst_position_joint=names[pos_joint] if pos_joint >= 0 else "",
        velocity_violations=vel_count,
        worst_velocity_ratio=vel_worst,
        worst_velocity_joint=names[vel_joint] if vel_joint >= 0 else "",
        foot_skating=skating,
        ground_penetration=penetration,
        task_errors=errors,
        level1_error_max=max(level1, default=0.0),
        fallback_steps=int(np.count_nonzero(trajectory.fallback_steps)),
        solve_time_mean=float(solve.mean()) if solve.size else 0.0,
        solve_time_max=float(solve.max()) if solve.size else 0.0,
    )


#: A soft task "gives way" where its error exceeds these thresholds [m] (positions), [rad] (rotations).
GIVE_WAY_POSITION: Final = 0.02
GIVE_WAY_ORIENTATION: Final = 0.1
#: Spans listed per task in the report (the largest ones).
GIVE_WAY_SPANS: Final = 10


def soft_task_give_way(trajectory: Trajectory) -> dict[str, dict[str, object]]:
    """Where each level-2 task's error went over its threshold: spans of steps, max per span.

    Returns:
        task name -> ``{"threshold", "steps_over", "max", "intervals": [{"from_s", "to_s",
        "from_frame", "to_frame", "max", "at_s"}]}`` (times in output seconds, frames = source
        frames), for the tasks that gave way at least once.
    """
    found: dict[str, dict[str, object]] = {}
    starts = trajectory.step_start_times
    ends = starts + trajectory.step_durations
    for name, values in trajectory.task_errors.items():
        if trajectory.task_levels.get(name) != 2 or name == "posture":
            continue
        errors = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)
        threshold = GIVE_WAY_POSITION if name.endswith("position") else GIVE_WAY_ORIENTATION
        over = errors > threshold
        if not over.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate(([0], over.astype(np.int8), [0]))))
        spans = []
        for a, b in zip(edges[::2], edges[1::2], strict=True):  # steps a..b-1 are over
            worst = a + int(np.argmax(errors[a:b]))
            spans.append(
                {
                    "from_s": float(starts[a]),
                    "to_s": float(ends[b - 1]),
                    "from_frame": int(trajectory.step_frames[a]),
                    "to_frame": int(trajectory.step_frames[b - 1]),
                    "max": float(errors[worst]),
                    "at_s": float(starts[worst]),
                }
            )
        spans.sort(key=lambda span: span["max"], reverse=True)
        found[name] = {
            "threshold": threshold,
            "steps_over": int(over.sum()),
            "max": float(errors.max()),
            "intervals": sorted(spans[:GIVE_WAY_SPANS], key=lambda span: span["from_s"]),
        }
    return found
