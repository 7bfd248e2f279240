"""Speed of the writers on a LAFAN1-sized clip: 4000 steps on JVRC-1, ~28000 grid rows at 5 ms.

Usage (one core, as the retargeting benchmark)::

    taskset -c 0 /work/venv/bin/python benchmarks/writers.py [--repeat 3] [--markdown PATH]

The trajectory is synthetic (``tests/writers/writers_trajectories.py``: smooth joint motions of the
real JVRC-1 model within its limits, 44 joints incl. the 10 mimic finger joints, task targets and a
60-joint 'performer'): the writers' cost depends on the array sizes, not on where the motion came
from. Prints a table of wall times (best and median of the repeats) and file sizes.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from retarget.writers.csv import write_csv
from retarget.writers.mcap import write_mcap
from retarget.writers.rerun import write_recording

REPOSITORY = Path(__file__).resolve().parents[1]


def _trajectories_module() -> ModuleType:
    """The test helper that builds trajectories of the shipped robots."""
    path = REPOSITORY / "tests" / "writers" / "writers_trajectories.py"
    spec = importlib.util.spec_from_file_location("writers_trajectories", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["writers_trajectories"] = module
    spec.loader.exec_module(module)
    return module


def _time(function: Callable[[], None], repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def run(repeat: int, steps: int) -> str:
    """Benchmark the three writers; returns the markdown table."""
    helpers = _trajectories_module()
    trajectory = helpers.make_trajectory("jvrc1", steps=steps, peak_slowdown=1.0)
    targets = helpers.make_targets("jvrc1", trajectory)
    urdf = helpers.URDFS["jvrc1"]
    urdf_text = urdf.read_text()
    lines = [
        f"Clip: {trajectory.step_count} steps, {trajectory.sample_count} grid rows "
        f"(T_s = {trajectory.control_period * 1e3:.0f} ms), {len(trajectory.joint_names)} joints, "
        f"{len(targets.source_positions)} performer joints, {targets.frame_count} source frames.",
        "",
        "| writer | best [s] | median [s] | rows/s (best) | file [MB] |",
        "|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as folder:
        outputs: dict[str, tuple[Path, Callable[[], None]]] = {}
        csv_path = Path(folder) / "clip.csv"
        mcap_path = Path(folder) / "clip.mcap"
        rrd_path = Path(folder) / "clip.rrd"
        outputs["csv"] = (csv_path, lambda: write_csv(trajectory, csv_path))
        outputs["mcap"] = (
            mcap_path,
            lambda: write_mcap(trajectory, mcap_path, urdf_text=urdf_text),
        )
        outputs["rrd"] = (
            rrd_path,
            lambda: write_recording(trajectory, rrd_path, urdf_path=urdf, targets=targets),
        )
        for name, (path, function) in outputs.items():
            times = _time(function, repeat)
            best = min(times)
            lines.append(
                f"| {name} | {best:.3f} | {statistics.median(times):.3f} | "
                f"{trajectory.sample_count / best:,.0f} | {path.stat().st_size / 1e6:.1f} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line entry: run the benchmark, print (and optionally save) the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--markdown", type=Path, default=None, help="also write the table here")
    arguments = parser.parse_args(argv)
    table = run(arguments.repeat, arguments.steps)
    print(table)
    if arguments.markdown is not None:
        arguments.markdown.write_text(table + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
