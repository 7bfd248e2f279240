"""One clip end to end: BVH → Motion → targets → prioritized IK → Trajectory → files.

Data flows one way; the writers see only the finished :class:`~retarget.trajectory.Trajectory`.
Outputs are written through :class:`~retarget.writers.atomic.OutputSet`: a failed or interrupted run
leaves no file behind.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from retarget.body import HEAD, PELVIS, TORSO, BodyTargets
from retarget.errors import ConfigurationError
from retarget.ik.native_step import native_available
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.timing import to_trajectory
from retarget.ik.tracking import PathSolution
from retarget.problem import (
    LIFT_OFF_PEEL,
    RetargetingProblem,
    build_problem,
    mode_solvers,
    solve_path,
)
from retarget.quality import soft_task_give_way
from retarget.trajectory import Trajectory

OUTPUT_FORMATS: tuple[str, ...] = ("csv", "mcap", "rrd")
#: Trust region of one IK step [rad] (see SolverSettings.max_joint_step).
MAX_JOINT_STEP = 0.25
#: A step whose corrected midpoint bends further than this from the straight step [rad or m] is
#: solved again as sub-steps (``retarget.ik.tracking.track_path``). Measured on H1 LAFAN1: a
#: touch-down step whose landing foot arrives 0.2 rad off its lock needs a correction of up to
#: 0.86 rad, its midpoint bends 0.52 rad, and the quadratic output rows through it left the standing
#: foot 14.7 mm below the floor (SPEC §5 penetration; 0.91 mm split). The steps of an ordinary
#: motion bend by less than 0.01; on LAFAN1 43 of 8131 steps bend more than 0.05 on H1, 0 of 7113
#: on JVRC-1, 4 of 6218 on G1. With 0.02 (91, 9, 12 steps) one G1 step of CMU 131_01 was split
#: (bend 0.028), the run took another course from there (hands 12 -> 17 mm mean), every bar met.
SPLIT_BEND = 0.05
#: Q on the joints: damping that keeps arms near singularities from large motions for tiny gains.
JOINT_REGULARIZATION = 1e-2
#: Default α/β: leaving a soft task's path costs 10⁴ times more than slowing down (SPEC §1).
DEFAULT_DEVIATION_COST = 1e4
#: IK steps that bring the robot from its reference pose to the first frame's targets (not output).
SETTLE_STEPS = 30
#: Newton iterations that then converge on the first frame's targets.
SETTLE_ITERATIONS = 20


@dataclass(frozen=True)
class RunOptions:
    """Options of ``retarget run`` (and ``batch``), validated.

    Attributes:
        robot: shipped robot name or URDF path.
        method: ``decoupled`` or ``conventional``.
        qp_solver: QP backend.
        control_period: output grid ``T_s`` [s]; None: the robot's.
        velocity_scale: factor on every velocity limit, ``0 < s ≤ 1``.
        as_fast_as_possible: ``ε = T_s`` instead of the source frame period.
        deviation_cost: ``α/β`` (None: ``DEFAULT_DEVIATION_COST``).
        units, up_axis: BVH overrides (None: detected).
        mapping_file: user skeleton mapping (TOML).
        start, end: clip bounds (frame or seconds, see ``retarget.mocap.motion.parse_clip_bound``).
    """

    robot: str = "jvrc1"
    method: str = "decoupled"
    qp_solver: str = "daqp"
    control_period: float | None = None
    velocity_scale: float = 1.0
    as_fast_as_possible: bool = False
    deviation_cost: float | None = None
    units: str | None = None
    up_axis: str | None = None
    mapping_file: Path | None = None
    start: Any = None
    end: Any = None

    def __post_init__(self) -> None:
        if self.control_period is not None and not (
            math.isfinite(self.control_period) and self.control_period > 0.0
        ):
            raise ConfigurationError(
                f"--control-period must be a positive number of seconds, got {self.control_period}"
            )
        if not (math.isfinite(self.velocity_scale) and 0.0 < self.velocity_scale <= 1.0):
            raise ConfigurationError(
                f"--velocity-scale must be in (0, 1], got {self.velocity_scale}"
            )
        if self.deviation_cost is not None and not (
            math.isfinite(self.deviation_cost) and self.deviation_cost > 0.0
        ):
            raise ConfigurationError(f"--deviation-cost must be > 0, got {self.deviation_cost}")
        if self.method not in ("decoupled", "conventional"):
            raise ConfigurationError(
                f"--method must be decoupled or conventional, got {self.method}"
            )

    @classmethod
    def from_cli(cls, *, start: str | None, end: str | None, **options: Any) -> RunOptions:
        """Build from CLI strings (clip bounds parsed here)."""
        from retarget.mocap.motion import parse_clip_bound

        return cls(
            start=parse_clip_bound(start) if start is not None else None,
            end=parse_clip_bound(end) if end is not None else None,
            **options,
        )

    def signature(self) -> dict[str, Any]:
        """Plain-data form, for reports and batch resume hashes."""
        return {
            k: (str(v) if isinstance(v, Path) else v if not hasattr(v, "__dict__") else repr(v))
            for k, v in self.__dict__.items()
        }


@dataclass
class RetargetResult:
    """Everything one retargeting produced (in memory)."""

    trajectory: Trajectory
    targets: BodyTargets
    quality: Any
    report: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def summary(self) -> str:
        """The one-paragraph summary printed at the end of ``retarget run``."""
        return format_summary(self.report)


def solver_settings(
    options: RunOptions, *, frame_period: float, control_period: float
) -> SolverSettings:
    """Solver parameters for retargeting a clip sampled every ``frame_period`` seconds."""
    alpha = options.deviation_cost if options.deviation_cost is not None else DEFAULT_DEVIATION_COST
    epsilon = control_period if options.as_fast_as_possible else frame_period
    return SolverSettings(
        method=options.method,  # type: ignore[arg-type]
        qp_solver=options.qp_solver,
        min_step_duration=epsilon,
        max_step_duration=max(2.0, 100.0 * frame_period),
        fixed_step_duration=frame_period,
        time_weight=1.0,
        slack_weight=alpha,
        level1_slack_weight=1e3 * alpha,
        # offline: T stays continuous and the exact motion is sampled on the grid afterwards
        # (retarget.ik.timing.resample_to_grid), so no eq. 11 stretch can push past a limit
        control_period=None,
        corrective_solve=True,
        corrective_iterations=6,
        corrective_tolerance=1e-6,
        corrective_extends_time=True,
        # with the corrections composed on the free-flyer (PrioritizedIK._compose) Newton converges
        # quadratically: after a correction below 2 mrad / 2 mm the remainder is µm-level (LAFAN1 on
        # jvrc1: feet ≤ 0.010 mm, 1.65 corrections a step instead of 2.0)
        corrective_converged_step=2e-3,
        midpoint_correction=True,
        soft_correction=False,
        # a step that leaves level 1 > 0.1 mm off (corrections not converging) counts as a fallback
        level1_miss=1e-4,
        feedback="epsilon",
        max_joint_step=MAX_JOINT_STEP,
        regularization=JOINT_REGULARIZATION,
        position_limit_gain=0.95,
    )


def settle(ik: PrioritizedIK, q0: np.ndarray, problem: RetargetingProblem) -> np.ndarray:
    """Bring the robot from its start pose onto frame 0's targets (not part of the output).

    The frames are first driven along straight paths from where they are to frame 0's targets
    (``SETTLE_STEPS`` IK steps, so every step is small and admissible), then Newton iterations of the
    corrective solve (soft tasks included) converge on the targets.
    """
    from retarget.ik.integration import so3_exp
    from retarget.ik.tasks import FrameTask
    from retarget.problem import rotation_log_batch

    model = ik.model
    problem.set_targets(0)
    frame_tasks = [t for t in ik.level1 + ik.level2 if isinstance(t, FrameTask)]
    goals = {t.name: t.target() for t in frame_tasks}
    model.update_placements(q0)
    starts = {
        t.name: (
            model.frame_pose(t.frame_id).translation.copy(),
            model.frame_pose(t.frame_id).rotation.copy(),
        )
        for t in frame_tasks
    }
    fractions = np.linspace(0.0, 1.0, SETTLE_STEPS + 1)
    paths = {}
    for t in frame_tasks:
        (p0, R0), (p1, R1) = starts[t.name], goals[t.name]
        rotvec = rotation_log_batch((R1 @ R0.T)[None])[0]
        positions = p0 + fractions[:, None] * (p1 - p0)
        rotations = so3_exp(fractions[:, None] * rotvec) @ R0
        paths[t.name] = (positions, rotations)
    q = q0.copy()
    for i in range(SETTLE_STEPS):
        for t in frame_tasks:
            positions, rotations = paths[t.name]
            pose_now = np.eye(4)
            pose_now[:3, :3], pose_now[:3, 3] = rotations[i], positions[i]
            pose_next = np.eye(4)
            pose_next[:3, :3], pose_next[:3, 3] = rotations[i + 1], positions[i + 1]
            t.set_target(pose_now, pose_next)
        q = model.integrate(q, ik.step(q).increment)
    problem.set_targets(0)
    for task in ik.level1 + ik.level2:
        task.hold()
    zero = np.zeros(model.nv)
    for _ in range(SETTLE_ITERATIONS):
        delta = ik.correct(q, zero, 1.0, include_soft=True)
        if delta is None:
            break
        q = model.integrate(q, delta)
        if float(np.abs(delta).max()) < 1e-10:
            break
    return q


#: Joints whose world axes in the reference pose are within this angle of each other turn about
#: one axis (``single_joint_axis``) [rad].
SAME_AXIS = 1e-3


def single_joint_axis(
    model: Any,
    frames: dict[str, str],
    reference: np.ndarray,
    body_name: str,
    carrier: str = "pelvis",
) -> tuple[np.ndarray, np.ndarray] | None:
    """The axis the joints between ``carrier``'s and ``body_name``'s frames turn about, if one.

    The joints on the chain are those moving ``body_name``'s frame and not ``carrier``'s (their
    columns of the frames' Jacobians, the free-flyer's moving both), their axes the angular parts
    of those columns, in the reference pose.

    Args:
        model: the robot's ``KinematicModel``.
        frames: semantic body -> frame name.
        reference: the reference configuration (nq,).
        body_name: the upper body (e.g. ``torso``).
        carrier: the body the chain starts from.

    Returns:
        ``(axis, rest_relative)``: the (3,) unit axis in ``carrier``'s frame and the (3, 3)
        rotation ``carrier`` -> ``body_name`` in the reference pose; None when either body is not
        mapped, or no joint or joints with two or more axes lie between them.
    """
    if body_name not in frames or carrier not in frames:
        return None
    model.update(reference)
    ids = [model.frame_id(frames[name]) for name in (carrier, body_name)]
    moved = [np.abs(model.frame_jacobian(i)).max(axis=0) > 1e-12 for i in ids]
    axes = model.frame_jacobian(ids[1])[3:, moved[1] & ~moved[0]]
    if axes.shape[1] == 0:
        return None
    axes = axes / np.linalg.norm(axes, axis=0, keepdims=True)
    if np.linalg.norm(np.cross(axes[:, :1].T, axes.T), axis=1).max() > SAME_AXIS:
        return None
    carrier_rotation = model.frame_pose(ids[0]).rotation
    axis = carrier_rotation.T @ axes[:, 0]
    return axis, carrier_rotation.T @ model.frame_pose(ids[1]).rotation


def upper_body_within_joints(
    model: Any, frames: dict[str, str], reference: np.ndarray, targets: BodyTargets
) -> BodyTargets:
    """Torso and head orientation targets turned relative to the pelvis target only about the axis
    of the joints between them where those turn about one axis (H1's torso yaw;
    ``retarget.mapping.upper_body``); other targets unchanged."""
    from retarget.mapping.upper_body import within_single_axis

    for name in (TORSO, HEAD):
        found = single_joint_axis(model, frames, reference, name, PELVIS)
        if found is not None:
            targets = within_single_axis(targets, name, found[0], found[1], PELVIS)
    return targets


def retarget_motion(
    motion: Any,
    robot: Any,
    options: RunOptions,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> RetargetResult:
    """Retarget a loaded motion onto a loaded robot (no files).

    Args:
        motion: a ``retarget.mocap.motion.Motion``.
        robot: a ``retarget.robot.Robot`` (its limits already derated by ``velocity_scale``).
        options: run options.
        progress: ``progress(done, total)`` in solver steps.
    """
    from retarget.mapping.targets import compute_targets
    from retarget.quality import evaluate_trajectory
    from retarget.robot import body_dimensions

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    targets = compute_targets(
        motion, body_dimensions(robot), calibration_motion=whole_clip(motion, options)
    )
    targets = upper_body_within_joints(
        robot.model, robot.frames, robot.reference_configuration, targets
    )
    timings["targets"] = time.perf_counter() - t0
    if targets.frame_count < 2:
        raise ConfigurationError(f"{motion.source}: the clip needs at least 2 frames to retarget")
    control_period = options.control_period or robot.settings.control_period
    settings = solver_settings(
        options, frame_period=targets.frame_period, control_period=control_period
    )
    model = robot.model
    reference = robot.reference_configuration
    problem = build_problem(
        model,
        robot.frames,
        targets,
        model.joint_positions(reference),
        robot.settings.weights,
        sole_corners={foot: sole.corners() for foot, sole in robot.soles.items()},
    )
    solvers = mode_solvers(problem, model, settings)
    t1 = time.perf_counter()
    first = solvers[int(problem.step_modes[0])] if problem.step_count else solvers[3]
    q_start = settle(first, _start_configuration(robot, targets), problem)
    solution, compiled_steps = solve_path(
        problem, solvers, q_start, split_bend=SPLIT_BEND, peel=LIFT_OFF_PEEL, progress=progress
    )
    # a split path step is several solved steps, of the same source frame
    step_frames = (
        problem.step_frames if solution.steps is None else problem.step_frames[solution.steps]
    )
    step_epsilons = (
        problem.step_min_durations
        if solution.min_step_durations is None
        else solution.min_step_durations
    )
    timings["solve"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    trajectory = to_trajectory(
        model,
        solution,
        control_period=control_period,
        source_frame_period=targets.frame_period,
        task_levels={n: lvl for solver in solvers for n, lvl in solver.task_levels().items()},
        robot_name=robot.name,
        method=options.method,
        metadata={"clip": str(motion.source), "robot_urdf": str(robot.urdf_path)},
        step_frames=step_frames,
        resample=True,
    )
    quality = evaluate_trajectory(robot, trajectory, contacts=None)
    timings["quality"] = time.perf_counter() - t2
    report = build_report(
        motion,
        robot,
        targets,
        trajectory,
        solution,
        quality,
        options,
        timings,
        step_min_durations=step_epsilons,
        compiled_steps=compiled_steps,
    )
    return RetargetResult(trajectory, targets, quality, report, timings)


def whole_clip(motion: Any, options: RunOptions) -> Any:
    """The whole file a part of a clip (``--start``/``--end``) was cut from, to calibrate on.

    None when ``motion`` is the whole file, or the file cannot be read again (then the part is
    calibrated on itself).
    """
    from retarget.errors import RetargetError
    from retarget.mocap.motion import load_motion

    start = int(getattr(motion, "start_frame", 0))
    total = int(getattr(motion, "file_frame_count", 0))
    skipped = int(getattr(motion, "leading_poses_skipped", 0))  # not motion: not part of a clip
    if start == skipped and (total == 0 or start + motion.frame_count >= total):
        return None
    try:
        return load_motion(
            motion.source,
            units=options.units,
            up_axis=options.up_axis,
            mapping_file=options.mapping_file,
        )
    except (RetargetError, OSError):
        return None


def _start_configuration(robot: Any, targets: BodyTargets) -> np.ndarray:
    """The reference configuration moved under frame 0's pelvis target (position and yaw)."""
    from retarget.ik.integration import matrix_to_quaternion, quaternion_to_matrix

    q = np.array(robot.reference_configuration, dtype=float)
    if not robot.model.floating_base:
        return q
    pelvis = targets.positions.get("pelvis")
    if pelvis is None:
        return q
    R_target = targets.rotations["pelvis"][0]
    robot.model.update_placements(q)
    fid = robot.model.frame_id(robot.frames["pelvis"])
    pose = robot.model.frame_pose(fid)
    # yaw of the pelvis target relative to the reference pelvis
    R_rel = R_target @ pose.rotation.T
    yaw = math.atan2(R_rel[1, 0], R_rel[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    R_yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_base = quaternion_to_matrix(q[3:7])
    p_base = q[:3]
    offset = p_base - pose.translation
    new_pelvis = np.array([pelvis[0][0], pelvis[0][1], pose.translation[2]])
    q[:3] = new_pelvis + R_yaw @ offset
    q[3:7] = matrix_to_quaternion(R_yaw @ R_base)
    return q


def build_report(
    motion: Any,
    robot: Any,
    targets: BodyTargets,
    trajectory: Trajectory,
    solution: PathSolution,
    quality: Any,
    options: RunOptions,
    timings: dict[str, float],
    *,
    step_min_durations: np.ndarray | None = None,
    compiled_steps: int = 0,
) -> dict[str, Any]:
    """The report (SPEC §4): frames, durations, dilation, errors, violations, fallbacks, skating.

    ``compiled_steps``: how many steps the compiled step solved (``retarget.ik.native_step``; the
    others ran in Python).

    A step is *slowed* when its ``T`` exceeds its ``ε`` (the performer's pace) by more than 0.1 %.
    """
    q = quality.as_dict()
    epsilon = (
        np.asarray(step_min_durations, dtype=float)
        if step_min_durations is not None
        else np.full(trajectory.step_count, targets.frame_period)
    )
    step_dilation = trajectory.step_durations_qp / epsilon
    frames_in = targets.frame_count
    duration_in = (frames_in - 1) * targets.frame_period
    solve_seconds = timings.get("solve", float("nan"))
    return {
        "clip": str(motion.source),
        "robot": robot.name,
        "method": options.method,
        "options": options.signature(),
        "frames_in": frames_in,
        "first_frame": int(getattr(motion, "start_frame", 0)),
        "leading_poses_skipped": int(getattr(motion, "leading_poses_skipped", 0)),
        "frames_out": trajectory.sample_count,
        "steps": trajectory.step_count,
        "frame_period_in": targets.frame_period,
        "control_period": trajectory.control_period,
        "duration_in": duration_in,
        "duration_out": trajectory.duration,
        "time_dilation": trajectory.duration / duration_in if duration_in > 0 else 1.0,
        "max_step_dilation": float(step_dilation.max()) if step_dilation.size else 1.0,
        "slowed_steps": int(np.count_nonzero(step_dilation > 1.001)),
        "slowed_frames": sorted({int(f) for f in trajectory.step_frames[step_dilation > 1.001]})[
            :1000
        ],
        "leg_scale": targets.leg_scale,
        "arm_scale": targets.arm_scale,
        "convention": getattr(motion, "convention", ""),
        "quality": q,
        "level1_fallback_steps": int(solution.fallback.sum()),
        "level1_fallback_frames": sorted(
            {int(f) for f in trajectory.step_frames[trajectory.fallback_steps]}
        )[:1000],
        "soft_task_give_way": soft_task_give_way(trajectory),
        "compiled_steps": compiled_steps,
        "solve_time_per_step_mean_s": float(solution.solve_times.mean()),
        "solve_time_per_step_max_s": float(solution.solve_times.max()),
        "timings_s": dict(timings),
        "frames_per_second": (frames_in - 1) / solve_seconds if solve_seconds > 0 else None,
    }


def format_summary(report: dict[str, Any]) -> str:
    """One paragraph for the terminal."""
    q = report["quality"]
    errors = q.get("task_errors", {})

    def worst(level: int, kind: str) -> str:
        items = [
            (name, stats["max"])
            for name, stats in errors.items()
            if stats["level"] == level and name.endswith(kind)
        ]
        if not items:
            return "n/a"
        name, value = max(items, key=lambda x: x[1])
        unit = "mm" if kind == "position" else "mrad"
        return f"{value * 1e3:.3g} {unit} ({name.split('.')[0]})"

    fps = report.get("frames_per_second")
    give_way = report.get("soft_task_give_way") or {}
    gave = ""
    if give_way:
        name, worst_task = max(give_way.items(), key=lambda item: item[1]["max"])
        spans = worst_task["intervals"]
        at = max(spans, key=lambda span: span["max"])["at_s"] if spans else 0.0
        unit = "mm" if name.endswith("position") else "mrad"
        scale = 1e3
        gave = (
            f" Soft tasks gave way in {len(give_way)} task(s); worst {name.split('.')[0]} "
            f"{worst_task['max'] * scale:.0f} {unit} at {at:.2f} s (report: soft_task_give_way)."
        )
    skipped = report.get("leading_poses_skipped", 0)
    skip_note = (
        " (frame 0 skipped: the performer leaves it faster than a person moves: a calibration pose)"
        if skipped == 1
        else (f" (frames 0-{skipped - 1} skipped: calibration poses)" if skipped else "")
    )
    return (
        f"{report['robot']} <- {Path(report['clip']).name}: {report['frames_in']} frames "
        f"({report['duration_in']:.2f} s){skip_note} -> {report['frames_out']} rows at "
        f"{report['control_period'] * 1e3:g} ms ({report['duration_out']:.2f} s, time dilation "
        f"{report['time_dilation']:.3f}, {report['slowed_steps']} steps slowed, up to "
        f"{report['max_step_dilation']:.2f}x). Worst errors: feet {worst(1, 'position')}, "
        f"soft tasks {worst(2, 'position')}. Limit violations: {q['position_violations']} position, "
        f"{q['velocity_violations']} velocity (max speed/limit {q['worst_velocity_ratio']:.3f}). "
        f"Level-1 fallbacks: {report['level1_fallback_steps']}. Foot skating "
        f"{q['foot_skating_mean']:.2f} mm/s mean, ground penetration "
        f"{q['ground_penetration'] * 1e3:.2f} mm. "
        + (f"{fps:,.0f} frames/s{_step_note(report)}." if fps else "")
        + gave
    )


def _step_note(report: dict[str, Any]) -> str:
    """Which IK step ran, when it was not the compiled one for every step."""
    compiled, steps = int(report.get("compiled_steps", 0)), int(report["steps"])
    if compiled == steps or report.get("method") != "decoupled":
        return ""
    if compiled == 0:
        if native_available():
            return " (Python IK step: these settings are not the compiled step's)"
        return (
            " (Python IK step: the compiled one is not built or RETARGET_NATIVE=0; "
            "reinstall with a C++ compiler for ~4x the speed)"
        )
    return f" ({steps - compiled:,} of {steps:,} steps in the Python IK step)"


def run_clip(
    clip: Path,
    output_dir: Path,
    options: RunOptions,
    *,
    formats: Sequence[str] = OUTPUT_FORMATS,
    verbose: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> RetargetResult:
    """``retarget run``: load, retarget, write ``<clip>.csv``, ``.mcap``, ``.rrd``, ``.report.json``.

    Raises:
        RetargetError: bad input or options; nothing is written then.
    """
    from retarget.mocap.motion import load_motion
    from retarget.robot import load_robot
    from retarget.writers.atomic import OutputSet

    notes: list[str] = []
    robot = load_robot(options.robot, velocity_scale=options.velocity_scale, report=notes.append)
    if verbose:
        for note in notes:
            print(note, file=sys.stderr)
    motion = load_motion(
        clip,
        units=options.units,
        up_axis=options.up_axis,
        start=options.start,
        end=options.end,
        mapping_file=options.mapping_file,
    )
    outputs = OutputSet(output_dir)  # checks the directory can be written before the work
    bar = None
    if verbose and progress is None and sys.stderr.isatty():
        from tqdm import tqdm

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


def write_outputs(
    result: RetargetResult,
    robot: Any,
    output_dir: Path,
    stem: str,
    formats: Sequence[str],
    *,
    outputs: Any = None,
) -> dict[str, Path]:
    """Write the chosen formats and the report, all or nothing."""
    from retarget.writers.atomic import OutputSet

    written: dict[str, Path] = {}
    t0 = time.perf_counter()
    out = outputs if outputs is not None else OutputSet(output_dir)
    with out:
        if "csv" in formats:
            from retarget.writers.csv import write_csv

            write_csv(result.trajectory, out.path(f"{stem}.csv"))
            written["csv"] = output_dir / f"{stem}.csv"
        if "mcap" in formats:
            from retarget.writers.mcap import write_mcap

            write_mcap(
                result.trajectory,
                out.path(f"{stem}.mcap"),
                urdf_text=Path(robot.urdf_path).read_text(encoding="utf-8", errors="replace"),
                root_link=_root_link(robot),
            )
            written["mcap"] = output_dir / f"{stem}.mcap"
        if "rrd" in formats:
            from retarget.writers.rerun import write_recording

            write_recording(
                result.trajectory,
                out.path(f"{stem}.rrd"),
                urdf_path=Path(robot.urdf_path),
                targets=result.targets,
                application_id="retarget",
            )
            written["rrd"] = output_dir / f"{stem}.rrd"
        result.timings["write"] = time.perf_counter() - t0
        result.report["timings_s"] = dict(result.timings)
        report_path = out.path(f"{stem}.report.json")
        report_path.write_text(json.dumps(_jsonable(result.report), indent=2) + "\n")
        written["report"] = output_dir / f"{stem}.report.json"
    return written


def _root_link(robot: Any) -> str:
    model = robot.model.model
    if robot.model.floating_base and model.njoints > 1:
        # the first body frame attached to the free-flyer joint
        for frame in model.frames:
            if frame.parentJoint == 1 and str(frame.type).endswith("BODY"):
                return str(frame.name)
    return "base_link"


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


__all__ = [
    "OUTPUT_FORMATS",
    "RetargetResult",
    "RunOptions",
    "build_report",
    "format_summary",
    "retarget_motion",
    "run_clip",
    "solver_settings",
    "write_outputs",
]
