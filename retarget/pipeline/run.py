"""One clip end to end: the stages in order, and ``retarget run``'s loading and writing.

A run whose hard tasks failed (``hard_tasks``) still returns its result and writes its outputs:
the caller decides (``retarget run`` exits with ``EXIT_HARD_TASK_FAILED``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from retarget.body import BodyTargets
from retarget.mocap.motion import Motion
from retarget.pipeline.hard_tasks import check_hard_tasks
from retarget.pipeline.inputs import check_robot_derating, load_run_motion, load_run_robot
from retarget.pipeline.options import RunOptions
from retarget.pipeline.outputs import write_outputs
from retarget.pipeline.report import build_report
from retarget.pipeline.result import RetargetResult
from retarget.pipeline.solve import (
    robot_problem,
    root_velocity_bounds,
    solve_problem,
    solver_settings,
)
from retarget.pipeline.targets import body_targets
from retarget.pipeline.trajectory import (
    measure,
    measure_pose_fidelity,
    output_period,
    sample_trajectory,
)
from retarget.quality.capsule_check import check_capsule_contacts
from retarget.robot import Robot
from retarget.writers.atomic import OutputSet
from retarget.writers.outputs import DEFAULT_FORMATS


def retarget_motion(
    motion: Motion,
    robot: Robot,
    options: RunOptions,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> RetargetResult:
    """Retarget a loaded motion onto a loaded robot (no files).

    Args:
        motion: the performer's motion.
        robot: the robot, loaded with ``options.velocity_scale`` (:func:`load_run_robot`).
        options: run options.
        progress: ``progress(done, total)`` in solver steps.

    Raises:
        ConfigurationError: the robot was loaded with another velocity scale, or the clip is too
            short.
    """
    check_robot_derating(robot, options)
    t0 = time.perf_counter()
    targets = body_targets(motion, robot, options)
    seconds = time.perf_counter() - t0
    return retarget_targets(
        motion, robot, targets, options, progress=progress, targets_seconds=seconds
    )


def retarget_targets(
    motion: Motion,
    robot: Robot,
    targets: BodyTargets,
    options: RunOptions,
    *,
    progress: Callable[[int, int], None] | None = None,
    targets_seconds: float = 0.0,
) -> RetargetResult:
    """The stages after the targets: problem, solve, trajectory, quality, hard tasks, report.

    Args:
        motion: the performer's motion ``targets`` were computed from.
        robot: the robot, loaded with ``options.velocity_scale``.
        targets: the robot's body targets, one per source frame (:func:`body_targets`).
        options: run options.
        progress: ``progress(done, total)`` in solver steps.
        targets_seconds: time the targets took, for the report [s].
    """
    check_robot_derating(robot, options)
    timings: dict[str, float] = {"targets": targets_seconds}
    period = output_period(options, robot)
    settings = solver_settings(
        options,
        frame_period=targets.frame_period,
        output_period=period,
        root_bounds=root_velocity_bounds(motion, targets),
    )
    problem = robot_problem(robot, targets)
    path = solve_problem(problem, robot, targets, settings, progress)
    step_min_durations = path.step_min_durations(problem)
    timings["solve"] = time.perf_counter() - path.started
    t2 = time.perf_counter()
    trajectory = sample_trajectory(motion, robot, targets, problem, path, options, period=period)
    quality = measure(robot, trajectory)
    hard_tasks = check_hard_tasks(robot, trajectory, quality, first_frame=motion.start_frame)
    timings["quality"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    pose = measure_pose_fidelity(robot, motion, trajectory)
    timings["pose"] = time.perf_counter() - t3
    t4 = time.perf_counter()
    contacts = check_capsule_contacts(robot, trajectory)
    timings["self_collision"] = time.perf_counter() - t4
    report = build_report(
        motion,
        robot,
        targets,
        trajectory,
        path.solution,
        quality,
        options,
        timings,
        step_min_durations=step_min_durations,
        compiled_steps=path.compiled_steps,
        hard_tasks=hard_tasks,
        pose=pose,
        self_collision=contacts,
    )
    return RetargetResult(
        trajectory,
        targets,
        quality,
        hard_tasks,
        report,
        timings,
        pose=pose,
        self_collision=contacts,
    )


def run_clip(
    clip: Path,
    output_dir: Path,
    options: RunOptions,
    *,
    formats: Sequence[str] = DEFAULT_FORMATS,
    verbose: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> RetargetResult:
    """``retarget run``: load, retarget, write ``<clip>.csv``, ``.mcap``, ``.rrd``, ``.report.json``.

    Raises:
        RetargetError: bad input or options; nothing is written then.
    """
    notes: list[str] = []
    robot = load_run_robot(options, report=notes.append)
    if verbose:
        for note in notes:
            print(note, file=sys.stderr)
    motion = load_run_motion(clip, options)
    outputs = OutputSet(output_dir)  # checks the directory can be written before the work
    bar = None
    if verbose and progress is None and sys.stderr.isatty():
        from tqdm import tqdm  # here: only a terminal needs it (~20 ms of start-up)

        bar = tqdm(total=None, unit="frame", desc=clip.stem, leave=False)

        def progress(done: int, total: int) -> None:
            assert bar is not None
            bar.total = total
            bar.n = done
            bar.refresh()

    try:
        result = retarget_motion(motion, robot, options, progress=progress)
    except BaseException:  # a failure or Ctrl-C during the solve: no empty output directory left
        outputs.abandon()
        raise
    finally:
        if bar is not None:
            bar.close()
    write_outputs(result, robot, output_dir, clip.stem, formats, outputs=outputs)
    return result
