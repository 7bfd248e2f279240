"""CPU seconds of each stage of ``retarget_motion`` (best of several runs), for A/B on a busy machine.

    python benchmarks/stage_cpu.py [--robot jvrc1] [--runs 3] [--clip PATH]

Wall times on a shared machine measure the other processes more than the code; the CPU time of this
process (``time.process_time``, pinned to one core) leaves out the time spent waiting for a core.
Prints one line: every pipeline stage's CPU seconds (best of ``--runs``), then targets + solve +
quality (the trajectory sampled and measured) as frames/s. Run it from each tree in turn
(``cd TREE && PYTHONPATH=$PWD python .../stage_cpu.py``), interleaved.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
#: the functions of ``retarget.pipeline.run`` timed, in the order they run
STAGES = (
    "body_targets",
    "robot_problem",
    "solve_problem",
    "sample_trajectory",
    "measure",
    "check_hard_tasks",
    "measure_pose_fidelity",
    "check_capsule_contacts",
    "build_report",
)
#: the stages whose sum is "retargeting" (targets + solve + quality, as the report's timings)
RETARGETING = ("body_targets", "solve_problem", "sample_trajectory", "measure", "check_hard_tasks")


def main() -> None:
    """Parse arguments, run, print the line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--clip", type=Path, default=LAFAN)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    import retarget.pipeline.run as run
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    seconds: dict[str, float] = {}

    def timed(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def call(*a: Any, **k: Any) -> Any:
            t = time.process_time()
            try:
                return function(*a, **k)
            finally:
                seconds[name] = seconds.get(name, 0.0) + time.process_time() - t

        return call

    for name in STAGES:
        setattr(run, name, timed(name, getattr(run, name)))
    robot = load_robot(args.robot)
    motion = load_motion(args.clip)
    best: dict[str, float] = {}
    for _ in range(args.runs):
        seconds.clear()
        t = time.process_time()
        retarget_motion(motion, robot, RunOptions(robot=args.robot))
        seconds["total"] = time.process_time() - t
        for name, value in seconds.items():
            best[name] = min(best.get(name, float("inf")), value)
    retargeting = sum(best[name] for name in RETARGETING)
    print(
        " ".join(f"{name} {value:.3f}" for name, value in best.items())
        + f" | retargeting {retargeting:.3f} s = {motion.frame_count / retargeting:,.0f} frames/s"
    )


if __name__ == "__main__":
    main()
