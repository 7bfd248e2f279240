"""Speed of each writer on the real LAFAN1 run: the 3945-frame clip retargeted onto JVRC-1.

Usage (one core, as ``benchmarks/run.py``)::

    python benchmarks/writers_lafan.py [--repeat 5] [--robot jvrc1] [--clip PATH] [--all-cores]

Retargets the clip once (~5 s), then times ``write_csv``, ``write_mcap``, ``write_recording`` (at
the default 30 Hz display rate, and ``rrd:all``), the JSON report and the whole ``write_outputs``
(all formats, atomic publish) on that result, its writers one after the other and side by side in
threads (``--all-cores`` lets the threads use every core: the comparison that decides whether
``retarget.writers.outputs`` runs them concurrently). Prints
the best and median wall time and the best process CPU time [s] of ``--repeat`` runs (the machine
may be shared: CPU time counts the rerun sink's threads but not other processes).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


def _time(function: Callable[[], None], repeat: int) -> tuple[float, float, float]:
    """Best wall, median wall and best CPU time [s] of ``repeat`` calls."""
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        function()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return min(walls), statistics.median(walls), min(cpus)


def run(clip: Path, robot_name: str, repeat: int, all_cores: bool = False) -> str:
    """Retarget ``clip`` once and time the writers on the result; returns a markdown table."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot
    from retarget.writers.csv import write_csv
    from retarget.writers.mcap import write_mcap
    from retarget.writers.outputs import DISPLAY_RATE, jsonable, root_link, write_outputs
    from retarget.writers.rerun import write_recording

    if hasattr(os, "sched_setaffinity") and not all_cores:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    robot = load_robot(robot_name)
    result = retarget_motion(load_motion(clip), robot, RunOptions(robot=robot_name))
    trajectory = result.trajectory
    urdf = Path(robot.urdf_path)
    urdf_text = urdf.read_text(encoding="utf-8", errors="replace")
    lines = [
        f"{clip.name} on {robot_name}: {trajectory.sample_count} rows, "
        f"{trajectory.step_count} steps, {len(trajectory.joint_names)} joints; "
        f"best of {repeat}, {'every core' if all_cores else 'one core'}, load average "
        f"{os.getloadavg()[0]:.2f}.",
        "",
        "| writer | best wall [s] | median wall [s] | best CPU [s] | file [MB] |",
        "|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        writers: dict[str, tuple[Path | None, Callable[[], None]]] = {
            "csv": (out / "a.csv", lambda: write_csv(trajectory, out / "a.csv")),
            "mcap": (
                out / "a.mcap",
                lambda: write_mcap(
                    trajectory, out / "a.mcap", urdf_text=urdf_text, root_link=root_link(robot)
                ),
            ),
            "rrd (30 Hz display)": (
                out / "a.rrd",
                lambda: write_recording(
                    trajectory,
                    out / "a.rrd",
                    urdf_path=urdf,
                    targets=result.targets,
                    display_rate=DISPLAY_RATE,
                ),
            ),
            "rrd:all": (
                out / "b.rrd",
                lambda: write_recording(
                    trajectory, out / "b.rrd", urdf_path=urdf, targets=result.targets
                ),
            ),
            "report": (
                out / "a.json",
                lambda: (out / "a.json").write_text(
                    json.dumps(jsonable(result.report), indent=2) + "\n"
                ),
            ),
        }
        runs = iter(range(10**6))
        writers["write_outputs, one after the other"] = (
            None,
            lambda: _quiet(
                write_outputs,
                result,
                robot,
                out / f"run{next(runs)}",
                "clip",
                OUTPUTS,
                concurrent=False,
            ),
        )
        writers["write_outputs, side by side (threads)"] = (
            None,
            lambda: _quiet(write_outputs, result, robot, out / f"run{next(runs)}", "clip", OUTPUTS),
        )
        for name, (path, function) in writers.items():
            best, median, cpu = _time(function, repeat)
            size = f"{path.stat().st_size / 1e6:.1f}" if path is not None else ""
            lines.append(f"| {name} | {best:.3f} | {median:.3f} | {cpu:.3f} | {size} |")
    return "\n".join(lines)


OUTPUTS = ("csv", "mcap", "rrd")


def _quiet(function: Callable[..., object], *args: object, **kwargs: object) -> None:
    """Call ``function`` and drop its result (the timed callables return nothing)."""
    function(*args, **kwargs)


def main(argv: list[str] | None = None) -> None:
    """Command line entry: print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--clip", type=Path, default=LAFAN)
    parser.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    arguments = parser.parse_args(argv)
    print(run(arguments.clip, arguments.robot, arguments.repeat, arguments.all_cores))


if __name__ == "__main__":
    main()
