"""Benchmark: ``retarget batch`` throughput with 1 and with 2 worker processes (target: ~2x), and
the Ray engine against the local one.

Run (from the repository root)::

    python benchmarks/batch.py                      # data/ onto g1
    python benchmarks/batch.py /path/to/library --robot g1 --repeats 2
    python benchmarks/batch.py --robot jvrc1 --engines local,ray --jobs 2

With ``--engines local,ray`` each repeat converts the library with both engines, interleaved; the
Ray instance is started once in this process first (its start-up is timed and printed apart: the
command pays it once per batch when no ``--address`` is given) and the batch then runs on it as
``retarget batch --engine ray --address auto`` would on a running cluster.

Each configuration converts the whole library into a fresh temporary folder (nothing skipped),
through ``retarget.batch.run_batch`` exactly as the command does; the wall time includes starting
the workers and loading the robot in each. Prints a Markdown table for ``benchmarks/results/``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import resource
import statistics
import tempfile
import time
from pathlib import Path

from retarget.batch import run_batch
from retarget.pipeline import RunOptions

DATA = Path(__file__).resolve().parents[1] / "data"


def convert(
    library: Path, robot: str, jobs: int, formats: tuple[str, ...], engine: str = "local"
) -> dict[str, float]:
    """Convert the library once with ``jobs`` workers.

    Returns:
        wall time [s], frames, summed per-clip times [s], clips, and the CPU time of the worker
        processes (they are joined at the end of the batch, so ``RUSAGE_CHILDREN`` counts them) [s].
    """
    with tempfile.TemporaryDirectory(prefix="retarget-bench-") as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        summary = run_batch(
            library,
            Path(out),
            RunOptions(robot=robot),
            formats=formats,
            jobs=jobs,
            engine=engine,
            progress=False,
        )
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if not summary.all_succeeded:
        failed = [o.clip for o in summary.outcomes if not o.succeeded]
        raise SystemExit(f"benchmark clips failed: {failed}")
    return {
        "wall": wall,
        "frames": float(summary.frames_converted),
        "clip_seconds": sum(o.seconds or 0.0 for o in summary.outcomes),
        "clips": float(len(summary.outcomes)),
        "worker_cpu": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
    }


def spin(count: int) -> float:
    """A CPU-bound pure-Python loop; its CPU time [s]."""
    started = time.process_time()
    total = 0
    for i in range(count):
        total += i * i
    return time.process_time() - started


def machine_ceiling(count: int = 20_000_000) -> float:
    """Best speed-up two processes can get here: ``2 * t_alone / t_two_at_once`` on ``spin``.

    On a VM whose two vCPUs slow each other down (shared caches, memory bandwidth, a busy host),
    this is below 2 whatever the batch does.
    """
    alone = min(spin(count) for _ in range(2))
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        together = min(max(pool.map(spin, [count, count])) for _ in range(2))
    return 2.0 * alone / together


def main() -> None:
    """Parse the arguments, run each configuration ``--repeats`` times, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("library", nargs="?", type=Path, default=DATA)
    parser.add_argument("--robot", default="g1")
    parser.add_argument("--format", default="csv,mcap,rrd")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--jobs", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--engines", default=None, help="e.g. local,ray: compare the engines")
    args = parser.parse_args()
    formats = tuple(args.format.split(","))
    if args.engines:
        compare_engines(args.library, args.robot, formats, args)
        return
    runs: dict[int, list[dict[str, float]]] = {}
    for _ in range(args.repeats):  # interleaved, so load from others hits both alike
        for jobs in (int(j) for j in args.jobs.split(",")):
            runs.setdefault(jobs, []).append(convert(args.library, args.robot, jobs, formats))
    ceiling = machine_ceiling()
    base = min(r["wall"] for r in runs[min(runs)])
    first = runs[min(runs)][0]
    print(f"library: {args.library} ({first['clips']:.0f} clips, {first['frames']:.0f} frames)")
    print(f"robot: {args.robot}, formats: {','.join(formats)}, repeats: {args.repeats}")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}"
    )
    print(
        f"machine ceiling for 2 processes (pure-Python loop, 2 x alone / together): {ceiling:.2f}x"
    )
    print()
    print(
        "| jobs | wall [s] (best; all) | frames/s (best) | speed-up | worker CPU [s] | "
        "cores busy | sum of clip times [s] |"
    )
    print("|---|---|---|---|---|---|---|")
    for jobs, results in sorted(runs.items()):
        walls = [r["wall"] for r in results]
        best_run = min(results, key=lambda r: r["wall"])
        best = best_run["wall"]
        fps = best_run["frames"] / best
        clip_time = statistics.median(r["clip_seconds"] for r in results)
        listed = ", ".join(f"{w:.1f}" for w in walls)
        print(
            f"| {jobs} | {best:.1f} ({listed}) | {fps:,.0f} | {base / best:.2f}x | "
            f"{best_run['worker_cpu']:.1f} | {best_run['worker_cpu'] / best:.2f} | {clip_time:.1f} |"
        )


def compare_engines(
    library: Path, robot: str, formats: tuple[str, ...], args: argparse.Namespace
) -> None:
    """Convert the library with each engine of ``--engines`` (``--jobs`` workers / Ray CPUs)."""
    engines = args.engines.split(",")
    jobs = int(args.jobs.split(",")[-1])
    ray_start = None
    if "ray" in engines:
        import ray

        started = time.perf_counter()
        ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        ray_start = time.perf_counter() - started
    runs: dict[str, list[dict[str, float]]] = {}
    for _ in range(args.repeats):
        for engine in engines:
            runs.setdefault(engine, []).append(convert(library, robot, jobs, formats, engine))
    print(f"library: {library}, robot: {robot}, formats: {','.join(formats)}, {jobs} CPUs")
    print(f"load average {os.getloadavg()[0]:.2f}; Python {platform.python_version()}")
    if ray_start is not None:
        print(f"Ray local instance start-up (once, not in the walls below): {ray_start:.1f} s")
    print()
    print("| engine | wall [s] (best; all) | frames/s (best) | against local |")
    print("|---|---|---|---|")
    local_best = min(r["wall"] for r in runs.get("local", runs[engines[0]]))
    for engine, results in runs.items():
        best_run = min(results, key=lambda r: r["wall"])
        listed = ", ".join(f"{r['wall']:.1f}" for r in results)
        print(
            f"| {engine} | {best_run['wall']:.1f} ({listed}) | "
            f"{best_run['frames'] / best_run['wall']:,.0f} | {local_best / best_run['wall']:.2f}x |"
        )


if __name__ == "__main__":
    main()
