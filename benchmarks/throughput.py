"""Throughput of the commands as a user runs them: ``retarget batch`` and the whole ``retarget run``.

    python benchmarks/throughput.py [--repeat 3] [--jobs 2] [--skip-batch] [--skip-run]
                                    [--tree PATH]

Runs, as subprocesses of the installed command line (``python -m retarget.cli``), each
``--repeat`` times:

- ``retarget batch data -o OUT -j JOBS`` with the default outputs, and the same with
  ``--format csv``: wall time, source frames per second, bytes written per format (no CPU time:
  the batch's workers are forked by a fork server whose children's times do not reach this
  process);
- ``retarget run`` of the 3945-frame LAFAN1 clip onto JVRC-1 with the default outputs: wall time,
  CPU time (user + system, rerun's threads included: a shared machine inflates it far less than
  the wall time) and frames per second including start-up; where the time goes from the clip's report
  (``timings_s``: targets, solve, quality, each writer) and from ``python -X importtime`` (one more
  run: the imports of the command, of the pipeline and of each writer).

- start-up: ``retarget --help`` and ``retarget robots`` (``--startup-repeat`` times each, and
  ``python -c pass`` as the interpreter's own floor under the same load): min and median wall.

``--tree PATH`` measures the code of another checkout (e.g. the main branch, for an A/B on the
same data and in the same minutes: its commands run from PATH with ``PYTHONPATH=PATH``).

Prints a markdown section and appends it to ``benchmarks/results/throughput.md``. The load
average at the start and the end is printed with it: timings on a shared machine are only
comparable at a similar load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_log import print_and_append

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
LAFAN = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RESULTS = Path(__file__).resolve().parent / "results" / "throughput.md"
SUFFIXES = ("rrd", "mcap", "csv", "report.json")
#: Top-level modules whose cumulative import time is shown, in the order of a run.
IMPORTS = (
    "click",
    "retarget.pipeline",
    "retarget.robot",
    "retarget.writers.csv",
    "retarget.writers.mcap",
    "rerun",
    "retarget.writers.rerun",
)
#: The bars of issue 18.
BATCH_BAR = 5000.0  # frames/s, default outputs, 2 cores
CSV_RATIO_BAR = 0.8
SIZE_BAR = 40e6  # bytes, the 19 files' outputs
RUN_BAR = 3000.0  # frames/s, whole run including start-up
STARTUP_BAR = 0.3  # s, `retarget --help` and `retarget robots`


def _command(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "retarget.cli", *arguments]


#: The checkout whose code is measured (``--tree``; default: this one).
CODE = ROOT


def _environment() -> dict[str, str]:
    environment = dict(os.environ)
    environment["PYTHONPATH"] = str(CODE) + os.pathsep + environment.get("PYTHONPATH", "")
    return environment


def _children_cpu() -> float:
    """User + system CPU time of the finished child processes so far [s]."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


#: CPU time [s] of the last command run by :func:`_timed` (it and the children it waited for).
LAST_CPU = [0.0]


def _timed(command: list[str], *, stderr_to: list[str] | None = None) -> float:
    """Run ``command``; returns its wall time [s] (raises on a non-zero exit status); its CPU
    time is in ``LAST_CPU[0]``."""
    started = time.perf_counter()
    cpu = _children_cpu()
    done = subprocess.run(
        command, capture_output=True, text=True, env=_environment(), cwd=CODE, check=False
    )
    seconds = time.perf_counter() - started
    LAST_CPU[0] = _children_cpu() - cpu
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited {done.returncode}: {done.stderr[-2000:]}")
    if stderr_to is not None:
        stderr_to.append(done.stderr)
    return seconds


def _sizes(folder: Path) -> dict[str, int]:
    """Bytes written per output kind below ``folder``."""
    sizes = dict.fromkeys(SUFFIXES, 0)
    for path in folder.rglob("*"):
        for suffix in SUFFIXES:
            if path.is_file() and path.name.endswith(f".{suffix}"):
                sizes[suffix] += path.stat().st_size
    return sizes


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def measure_batch(repeat: int, jobs: int, formats: str | None) -> dict[str, object]:
    """Wall times, frames/s and sizes of ``retarget batch data -o OUT -j JOBS [--format ...]``."""
    walls: list[float] = []
    frames = 0
    sizes: dict[str, int] = {}
    per_clip: dict[str, float] = {}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="throughput-batch-") as folder:
            out = Path(folder) / "out"
            extra = ["--format", formats] if formats else []
            walls.append(
                _timed(_command("batch", str(DATA), "-o", str(out), "-j", str(jobs), *extra))
            )
            summary = json.loads((out / "batch.json").read_text())
            frames = int(summary["frames_converted"])
            sizes = _sizes(out)
            per_clip = {}
            for report in out.rglob("*.report.json"):
                for stage, seconds in json.loads(report.read_text())["timings_s"].items():
                    per_clip[stage] = per_clip.get(stage, 0.0) + float(seconds)
    return {"walls": walls, "frames": frames, "sizes": sizes, "stages": per_clip}


def _import_times(stderr: str) -> dict[str, float]:
    """Cumulative import time [s] of the modules of ``IMPORTS`` from ``-X importtime`` output."""
    found: dict[str, float] = {}
    pattern = re.compile(r"import time:\s+\d+ \|\s+(\d+) \|(\s*)(\S+)")
    for line in stderr.splitlines():
        match = pattern.match(line)
        if match and match.group(3) in IMPORTS:
            found.setdefault(match.group(3), int(match.group(1)) * 1e-6)
    return found


def measure_run(repeat: int, clip: Path) -> dict[str, object]:
    """Wall times of ``retarget run CLIP`` (default outputs), its report's stages, its imports."""
    walls: list[float] = []
    cpus: list[float] = []
    stages: dict[str, float] = {}
    frames = 0
    for index in range(repeat + 1):
        with tempfile.TemporaryDirectory(prefix="throughput-run-") as folder:
            out = Path(folder) / "out"
            arguments = ["run", str(clip), "-o", str(out), "--quiet"]
            if index == repeat:  # the last run only for the imports (importtime slows it)
                errors: list[str] = []
                command = [sys.executable, "-X", "importtime", *_command(*arguments)[1:]]
                _timed(command, stderr_to=errors)
                imports = _import_times(errors[0])
                continue
            walls.append(_timed(_command(*arguments)))
            cpus.append(LAST_CPU[0])
            report = json.loads(next(out.glob("*.report.json")).read_text())
            frames = int(report["frames_in"])
            stages = {k: float(v) for k, v in report["timings_s"].items()}
    return {"walls": walls, "cpus": cpus, "frames": frames, "stages": stages, "imports": imports}


def measure_startup(repeat: int) -> dict[str, list[float]]:
    """Wall times [s] of the light commands and of a bare interpreter, ``repeat`` times each."""
    commands = {
        "retarget --help": _command("--help"),
        "retarget robots": _command("robots"),
        "python -c pass": [sys.executable, "-c", "pass"],
    }
    walls: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeat):
        for name, command in commands.items():
            walls[name].append(_timed(command))
    return walls


def _mb(value: float) -> str:
    return f"{value / 1e6:.1f}"


def report(
    batch: dict | None,
    csv_batch: dict | None,
    run: dict | None,
    startup: dict[str, list[float]] | None,
    jobs: int,
) -> str:
    """The markdown section of one measurement."""
    lines = [
        f"## Throughput — {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        "Command: `python benchmarks/throughput.py"
        + (f" --tree {CODE}" if CODE != ROOT else "")
        + f"` (code of `{CODE}`); {platform.machine()}, Python "
        f"{platform.python_version()}, {os.cpu_count()} cores; load average at start "
        f"{LOAD_AT_START}, at end {_load()} (1, 5, 15 min: other work was running when these "
        "are well above 0).",
        "",
    ]
    if batch is not None:
        walls = batch["walls"]
        frames = batch["frames"]
        best = frames / min(walls)
        sizes = batch["sizes"]
        total = sum(sizes.values())
        lines += [
            f"### `retarget batch data -o OUT -j {jobs}` ({frames:,} source frames, 19 files)",
            "",
            "| outputs | wall [s] (runs) | frames/s (best) | written [MB] |",
            "|---|---|---|---|",
            f"| default (csv, mcap, rrd) | {', '.join(f'{w:.2f}' for w in walls)} | {best:,.0f} | "
            f"{_mb(total)} (rrd {_mb(sizes['rrd'])}, mcap {_mb(sizes['mcap'])}, "
            f"csv {_mb(sizes['csv'])}, reports {_mb(sizes['report.json'])}) |",
        ]
        if csv_batch is not None:
            csv_best = csv_batch["frames"] / min(csv_batch["walls"])
            lines.append(
                f"| `--format csv` | {', '.join(f'{w:.2f}' for w in csv_batch['walls'])} | "
                f"{csv_best:,.0f} | {_mb(sum(csv_batch['sizes'].values()))} |"
            )
            lines += ["", f"Default / csv only: {best / csv_best:.2f} (bar {CSV_RATIO_BAR})."]
        stages = batch["stages"]
        lines += [
            "",
            f"Bars: {best:,.0f} frames/s against {BATCH_BAR:,.0f}; {_mb(total)} MB against "
            f"{_mb(SIZE_BAR)} MB.",
            "",
            "Where the time goes, summed over the clips' reports (wall time inside the workers, "
            "both workers; `write` is all writers of a clip and its report): "
            + ", ".join(f"{k} {v:.2f} s" for k, v in sorted(stages.items())),
            "",
        ]
    if run is not None:
        walls = run["walls"]
        frames = run["frames"]
        stages = run["stages"]
        imports = run["imports"]
        retargeting = sum(stages.get(k, 0.0) for k in ("targets", "solve", "quality"))
        lines += [
            f"### `retarget run {LAFAN.relative_to(ROOT)}` (JVRC-1, default outputs, {frames:,} "
            "frames)",
            "",
            f"Wall (runs): {', '.join(f'{w:.2f}' for w in walls)} s (CPU "
            f"{', '.join(f'{c:.2f}' for c in run['cpus'])} s); best "
            f"**{frames / min(walls):,.0f} frames/s** including start-up (bar {RUN_BAR:,.0f}).",
            "",
            "| where | seconds |",
            "|---|---|",
        ]
        lines += [f"| import {name} (cumulative) | {imports[name]:.3f} |" for name in imports]
        lines += [
            f"| {name} | {stages[name]:.3f} |"
            for name in ("targets", "solve", "quality", "write_csv", "write_mcap", "write_rrd")
            if name in stages
        ]
        lines += [
            f"| all writers (+ report) | {stages.get('write', 0.0):.3f} |",
            f"| retargeting (targets + solve + quality) | {retargeting:.3f} |",
            "",
            "Imports from one more run under `python -X importtime` (nested: `retarget.writers."
            "rerun` includes `rerun`); stages from the last timed run's report.",
            "",
        ]
    if startup is not None:
        lines += [
            f"### Start-up ({len(next(iter(startup.values())))} runs each; bar {STARTUP_BAR} s)",
            "",
            "| command | min [s] | median [s] |",
            "|---|---|---|",
        ]
        lines += [
            f"| `{name}` | {min(walls):.3f} | {statistics.median(walls):.3f} |"
            for name, walls in startup.items()
        ]
        lines.append("")
    return "\n".join(lines)


LOAD_AT_START = _load()


def main() -> None:
    """Parse arguments, measure, print and append to the results file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--skip-batch", action="store_true")
    parser.add_argument("--skip-run", action="store_true")
    parser.add_argument("--clip", type=Path, default=LAFAN)
    parser.add_argument("--startup-repeat", type=int, default=10)
    parser.add_argument("--tree", type=Path, default=ROOT, help="checkout whose code is measured")
    args = parser.parse_args()
    global CODE
    CODE = args.tree.resolve()
    batch = csv_batch = run = startup = None
    if not args.skip_batch:
        batch = measure_batch(args.repeat, args.jobs, None)
        csv_batch = measure_batch(args.repeat, args.jobs, "csv")
    if not args.skip_run:
        run = measure_run(args.repeat, args.clip)
    if args.startup_repeat > 0:
        startup = measure_startup(args.startup_repeat)
    text = report(batch, csv_batch, run, startup, args.jobs)
    print_and_append(text, RESULTS)


if __name__ == "__main__":
    main()
