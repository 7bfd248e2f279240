"""Whether a run met its hard tasks: a run that did not is a failure (exit status, batch row).

Level 1 (the feet) is hard: a run fails when, on some frame,

- a level-1 task's error exceeds ``LEVEL1_TOLERANCE`` (SPEC §2: 0.1 mm), or
- a sole goes deeper than ``PENETRATION_TOLERANCE`` under the ground (SPEC §5's 5 mm contact band), or
- the step fell back on level 1 (its slack used because level 1 was out of reach).

Frames are named by their index in the BVH file (``Motion.start_frame`` added): the source frame a
step, or the output row's step, moves towards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from retarget.body import FEET
from retarget.quality import QualityMetrics
from retarget.robot import Robot
from retarget.robot.kinematics import frame_trajectories
from retarget.trajectory import Trajectory

#: Largest level-1 error a run may leave on any step [m for positions, rad for orientations].
LEVEL1_TOLERANCE: Final = 1e-4
#: Deepest a sole may go under the ground on any output row [m].
PENETRATION_TOLERANCE: Final = 5e-3
#: Frames listed per failure in the report (the first ones).
LISTED_FRAMES: Final = 1000

FailureKind = Literal["level1_error", "ground_penetration", "level1_fallback"]


@dataclass(frozen=True)
class HardTaskFailure:
    """One way a run missed its hard tasks.

    Attributes:
        kind: ``level1_error``, ``ground_penetration`` or ``level1_fallback``.
        frames: the source frames (BVH file indices) where it happened, ascending.
        worst: the largest error [m or rad], the deepest penetration [m], or the fallback steps.
        tolerance: the bar it went over [m or rad; 0 for fallbacks].
        task: the level-1 task of the largest error (``level1_error``; else "").
    """

    kind: FailureKind
    frames: tuple[int, ...]
    worst: float
    tolerance: float
    task: str = ""

    def describe(self) -> str:
        """One clause for the summary, e.g. ``feet 12.3 mm under the ground at frames 40-52``."""
        at = f"at frame{'s' if len(self.frames) > 1 else ''} {frame_ranges(self.frames)}"
        if self.kind == "level1_error":
            unit = "mrad" if self.task.endswith("orientation") else "mm"
            return (
                f"level-1 error up to {self.worst * 1e3:.3g} {unit} ({self.task}; tolerance "
                f"{self.tolerance * 1e3:g} {unit}) {at}"
            )
        if self.kind == "ground_penetration":
            return (
                f"feet {self.worst * 1e3:.3g} mm under the ground "
                f"(tolerance {self.tolerance * 1e3:g} mm) {at}"
            )
        return f"{self.worst:.0f} level-1 fallback step(s) {at}"


@dataclass(frozen=True)
class HardTaskCheck:
    """The hard-task verdict of one run: met, or the ways it failed."""

    failures: tuple[HardTaskFailure, ...]

    @property
    def met(self) -> bool:
        """Every hard task met on every frame."""
        return not self.failures

    def describe(self) -> str:
        """One line: ``hard tasks met`` or what failed where."""
        if self.met:
            return "hard tasks met"
        return "hard tasks failed: " + "; ".join(f.describe() for f in self.failures)

    def as_dict(self) -> dict[str, object]:
        """Plain-data form for the report (frames cut to ``LISTED_FRAMES``)."""
        return {
            "met": self.met,
            "description": self.describe(),
            "failures": {
                f.kind: {
                    "frames": list(f.frames[:LISTED_FRAMES]),
                    "frame_count": len(f.frames),
                    "worst": f.worst,
                    "tolerance": f.tolerance,
                    **({"task": f.task} if f.task else {}),
                }
                for f in self.failures
            },
        }


def check_hard_tasks(
    robot: Robot, trajectory: Trajectory, quality: QualityMetrics, *, first_frame: int = 0
) -> HardTaskCheck:
    """Where ``trajectory`` missed its hard tasks (level-1 error, ground penetration, fallbacks).

    Args:
        robot: the robot (its soles, for the penetration of each row).
        trajectory: the run's output.
        quality: its figures (the penetration rows are looked for only when its deepest is over).
        first_frame: the BVH file index of the clip's frame 0.
    """
    step_frames = np.asarray(trajectory.step_frames, dtype=np.int64) + int(first_frame)
    failures = []
    level1 = {
        name: np.nan_to_num(np.asarray(errors, dtype=float), nan=0.0)
        for name, errors in trajectory.task_errors.items()
        if trajectory.task_levels.get(name) == 1
    }
    if level1:
        names = list(level1)
        errors = np.vstack([level1[name] for name in names])  # (tasks, S)
        over = errors.max(axis=0) > LEVEL1_TOLERANCE
        if over.any():
            task, step = np.unravel_index(int(np.argmax(errors)), errors.shape)
            failures.append(
                HardTaskFailure(
                    "level1_error",
                    _frames(step_frames[over]),
                    float(errors[task, step]),
                    LEVEL1_TOLERANCE,
                    task=names[int(task)],
                )
            )
    if quality.ground_penetration > PENETRATION_TOLERANCE:
        depth = _row_penetration(robot, trajectory)
        rows = np.flatnonzero(depth > PENETRATION_TOLERANCE)
        failures.append(
            HardTaskFailure(
                "ground_penetration",
                _frames(step_frames[_row_steps(trajectory, rows)]),
                float(depth.max()),
                PENETRATION_TOLERANCE,
            )
        )
    fallback = np.asarray(trajectory.fallback_steps, dtype=bool)
    if fallback.any():
        failures.append(
            HardTaskFailure(
                "level1_fallback",
                _frames(step_frames[fallback]),
                float(np.count_nonzero(fallback)),
                0.0,
            )
        )
    return HardTaskCheck(tuple(failures))


def _row_penetration(robot: Robot, trajectory: Trajectory) -> npt.NDArray[np.float64]:
    """(K,) how far the lowest sole corner of either foot is under the ground on each row [m]."""
    names = tuple(trajectory.joint_names)
    theta = np.asarray(trajectory.joint_positions, dtype=float)
    if names != tuple(robot.model.joint_names):
        theta = theta[:, [names.index(n) for n in robot.model.joint_names]]
    frames = [robot.frames[f] for f in FEET]
    poses = frame_trajectories(
        robot.model, trajectory.base_positions, trajectory.base_quaternions, theta, frames
    )
    depth = np.zeros(trajectory.sample_count)
    for foot, frame in zip(FEET, frames, strict=True):
        pose = poses[frame]
        corners = robot.soles[foot].corners()
        heights = np.einsum("kij,cj->kci", pose.rotations, corners)[:, :, 2]
        heights = heights + pose.positions[:, None, 2]
        depth = np.maximum(depth, -heights.min(axis=1))
    return depth


def _row_steps(trajectory: Trajectory, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """The step each output row ends in: rows after a step's start up to its end (row 0: step 0)."""
    times = np.asarray(trajectory.times, dtype=float)[rows]
    steps = np.searchsorted(trajectory.step_start_times, times, side="left") - 1
    return np.clip(steps, 0, trajectory.step_count - 1)


def _frames(frames: npt.NDArray[np.int64]) -> tuple[int, ...]:
    return tuple(sorted({int(f) for f in frames}))


def frame_ranges(frames: tuple[int, ...], limit: int = 8) -> str:
    """``3-7, 12, 40-52`` (the first ``limit`` runs of consecutive frames, then ``…``)."""
    runs: list[tuple[int, int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], f)
        else:
            runs.append((f, f))
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:limit])
    return text + (f", … ({len(frames)} frames)" if len(runs) > limit else "")
