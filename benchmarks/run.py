"""Throughput of the whole `retarget run` (and where the time goes), one core.

    python benchmarks/run.py [--robot jvrc1] [--clip PATH] [--profile] [--no-self-collision]

Times every stage of one run of the 3945-frame LAFAN1 clip (load, targets, solve, quality, writers)
in this process pinned to one core, prints frames/s, and with ``--profile`` the top functions by own
time; appends the figures to ``benchmarks/results/run.md``. ``--no-self-collision``: without the
self-collision dampers (the robot settings' ``[self_collision] dampers = false``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import tempfile
import time
from pathlib import Path

from results_log import print_and_append

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RESULTS = Path(__file__).resolve().parent / "results" / "run.md"


def measure(clip: Path, robot_name: str, profile: bool, self_collision: bool = True) -> str:
    """Run the pipeline once and return a markdown section with the figures."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion, write_outputs
    from retarget.robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot(robot_name)
    if not self_collision:
        from dataclasses import replace

        robot = replace(robot, settings=replace(robot.settings, self_collision_dampers=False))
    t1 = time.perf_counter()
    motion = load_motion(clip)
    t2 = time.perf_counter()
    profiler = cProfile.Profile() if profile else None
    if profiler:
        profiler.enable()
    result = retarget_motion(motion, robot, RunOptions(robot=robot_name))
    if profiler:
        profiler.disable()
    t3 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        write_outputs(result, robot, Path(out), clip.stem, ("csv", "mcap", "rrd"))
    t4 = time.perf_counter()
    frames = result.report["frames_in"]
    r = result.report
    q = r["quality"]
    lines = [
        f"## {clip.name} on {robot_name}{'' if self_collision else ' without self-collision'}"
        f" — {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `python benchmarks/run.py --robot {robot_name}"
        f"{'' if self_collision else ' --no-self-collision'}`; {platform.machine()}, "
        f"Python {platform.python_version()}, pinned to one core.",
        "",
        "| stage | seconds |",
        "|---|---|",
        f"| load robot | {t1 - t0:.3f} |",
        f"| read BVH | {t2 - t1:.3f} |",
        f"| targets | {r['timings_s']['targets']:.3f} |",
        f"| solve ({r['steps']} IK steps for {frames} frames) | {r['timings_s']['solve']:.3f} |",
        f"| quality (FK of {r['frames_out']} rows) | {r['timings_s']['quality']:.3f} |",
        f"| write CSV + MCAP + rrd + report | {t4 - t3:.3f} |",
        f"| **whole run** | **{t4 - t0:.3f}** |",
        "",
        f"Retargeting {frames / (t3 - t2):,.0f} frames/s (targets + solve + quality); solver alone "
        f"{(frames - 1) / r['timings_s']['solve']:,.0f} frames/s; whole run {frames / (t4 - t0):,.0f} "
        f"frames/s. Mean step {r['solve_time_per_step_mean_s'] * 1e3:.3f} ms of QP work; "
        f"{r.get('compiled_steps', 0):,} of {r['steps']:,} steps solved by the compiled step.",
        f"Quality: {q['position_violations']} position / {q['velocity_violations']} velocity "
        f"violations, level-1 fallbacks {r['level1_fallback_steps']}, time dilation "
        f"{r['time_dilation']:.3f}, skating {q['foot_skating_mean']:.2f} mm/s.",
        "",
    ]
    if profiler:
        stream = io.StringIO()
        pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(12)
        body = "\n".join(stream.getvalue().splitlines()[4:24])
        lines += ["Profile of `retarget_motion` (own time):", "", "```", body, "```", ""]
    return "\n".join(lines)


def main() -> None:
    """Parse arguments, measure, print and append to the results file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--clip", type=Path, default=LAFAN)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--no-self-collision", action="store_true")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        # before numpy is imported: its BLAS threads then see one core too
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    text = measure(args.clip, args.robot, args.profile, not args.no_self_collision)
    print_and_append(text, RESULTS)


if __name__ == "__main__":
    main()
