"""The run's report (SPEC §4): built from the stages' results, summarised, written as JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from retarget.body import BodyTargets
from retarget.ik.tracking import PathSolution
from retarget.mocap.motion import Motion
from retarget.pipeline.hard_tasks import HardTaskCheck
from retarget.pipeline.options import RunOptions
from retarget.quality import PoseMeasure, QualityMetrics, soft_task_give_way
from retarget.quality.capsule_check import CapsuleContacts
from retarget.robot import Robot
from retarget.trajectory import Trajectory
from retarget.writers.outputs import jsonable

#: The report: a JSON document (str keys; numbers, strings, lists and nested reports as values).
Report = dict[str, Any]


def build_report(
    motion: Motion,
    robot: Robot,
    targets: BodyTargets,
    trajectory: Trajectory,
    solution: PathSolution,
    quality: QualityMetrics,
    options: RunOptions,
    timings: dict[str, float],
    *,
    step_min_durations: np.ndarray | None = None,
    compiled_steps: int = 0,
    hard_tasks: HardTaskCheck | None = None,
    pose: PoseMeasure | str | None = None,
    self_collision: CapsuleContacts | None = None,
) -> Report:
    """The report (SPEC §4): frames, durations, dilation, errors, violations, fallbacks, skating.

    ``compiled_steps``: how many steps the compiled step solved (``retarget.ik.native_step``; the
    others ran in Python). ``hard_tasks``: the hard-task verdict (``hard_tasks``: ``met``, what
    failed at which source frames). ``self_collision``: the capsule check of every output row
    (``retarget.quality.capsule_check``: pairs in contact, samples, deepest, each pair's least
    clearance).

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
        "first_frame": int(motion.start_frame),
        "leading_poses_skipped": int(motion.leading_poses_skipped),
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
        "convention": motion.convention,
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
        "hard_tasks": hard_tasks.as_dict() if hard_tasks is not None else None,
        "pose": _pose_section(pose),
        "self_collision": self_collision.to_report() if self_collision is not None else None,
    }


def _pose_section(pose: PoseMeasure | str | None) -> dict[str, object] | None:
    """The report's ``pose`` section: the measure, or ``{"not_measured": why}``."""
    if pose is None:
        return None
    if isinstance(pose, str):
        return {"not_measured": pose}
    return pose.to_report()


def format_summary(report: Report) -> str:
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
        f"{report['control_period'] * 1e3:g} ms{_csv_note(report)} ({report['duration_out']:.2f} s, "
        "time dilation "
        f"{report['time_dilation']:.3f}, {report['slowed_steps']} steps slowed, up to "
        f"{report['max_step_dilation']:.2f}x). Worst errors: feet {worst(1, 'position')}, "
        f"soft tasks {worst(2, 'position')}. Limit violations: {q['position_violations']} position, "
        f"{q['velocity_violations']} velocity (max speed/limit {q['worst_velocity_ratio']:.3f}). "
        f"Level-1 fallbacks: {report['level1_fallback_steps']}. Foot skating "
        f"{q['foot_skating_mean']:.2f} mm/s mean, ground penetration "
        f"{q['ground_penetration'] * 1e3:.2f} mm. "
        + (f"{fps:,.0f} frames/s." if fps else "")
        + _pose_note(report)
        + _self_collision_note(report)
        + gave
        + _hard_task_note(report)
    )


def _csv_note(report: Report) -> str:
    """`` (the CSV every 20 ms)`` when the CSV's grid is coarser than the control grid."""
    period = report.get("csv_period")
    if not period or period <= report["control_period"] * (1 + 1e-9):
        return ""
    return f" (the CSV every {period * 1e3:g} ms)"


def _pose_note(report: Report) -> str:
    """`` Pose: 12.3 deg mean off the performer ...`` (SPEC §5 pose fidelity), when measured."""
    pose = report.get("pose") or {}
    if "mean_deg" not in pose:
        return ""
    worst = max(pose["segments"].items(), key=lambda item: item[1]["mean_deg"])
    return (
        f" Pose: {pose['mean_deg']:.1f} deg mean, {pose['p95_deg']:.1f} deg p95 off the "
        f"performer, {pose['unlike_share'] * 100:.0f} % of samples unlike (worst {worst[0]} "
        f"{worst[1]['mean_deg']:.1f} deg mean; report: pose)."
    )


def _self_collision_note(report: Report) -> str:
    """`` Self-collision: ...`` (the capsule check of every output row), when checked."""
    check = report.get("self_collision") or {}
    if "pairs_checked" not in check:
        return ""
    if not check["pairs_in_contact"]:
        return f" Self-collision: none ({check['pairs_checked']} capsule pairs, every row)."
    a, b = check["deepest_pair"]
    return (
        f" Self-collision: {check['samples_in_contact_share'] * 100:.1f} % of rows, "
        f"{check['pairs_in_contact']} of {check['pairs_checked']} capsule pairs in contact; "
        f"deepest {check['deepest_mm']:.0f} mm ({a} / {b})"
        + ("; the first row in contact" if check["first_row_in_contact"] else "")
        + " (report: self_collision)."
    )


def _hard_task_note(report: Report) -> str:
    """`` FAILED: hard tasks failed: ...`` when the run missed a hard task; else nothing."""
    verdict = report.get("hard_tasks") or {}
    if verdict.get("met", True):
        return ""
    return f" FAILED: {verdict['description']}."


def report_json(report: Report) -> str:
    """The report as indented JSON text (numpy values as plain numbers, NaN and inf as null)."""
    return json.dumps(jsonable(report), indent=2) + "\n"
