"""Fingerprints of the retargeted trajectories: store them once, compare a later code with them.

    python benchmarks/fingerprints.py store   [--dir DIR] [--robots jvrc1,g1,h1]
    python benchmarks/fingerprints.py compare [--dir DIR] [--robots jvrc1,g1,h1] [--tolerance 1e-6]

``store`` retargets every shipped clip (every BVH under ``data/``) onto each robot with the default
options (decoupled) and keeps, per run, the output rows (base pose and joints) in ``DIR/<robot>/
<clip>.npz`` (default ``DIR``: ``benchmarks/.fingerprints/``, not committed: ~40 MB). ``compare``
runs the same again and, per run, checks the row count and the largest ``|Δq|`` over every row and
column [m for the base position, quaternion units for its orientation, rad for joints], prints a
table and writes it to ``benchmarks/results/fingerprints.md``; exit status 1 where a run differs by
more than ``--tolerance`` or its row count changed.

A refactoring that keeps the maths must keep every run within 1e-6 (the issue's bar); a change that
moves a figure says which runs and why.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
DEFAULT_DIR = Path(__file__).resolve().parent / ".fingerprints"


def clips() -> list[Path]:
    """Every shipped BVH (Geno's 2-frame poses included)."""
    return sorted((ROOT / "data").rglob("*.bvh"))


def rows_of(clip: Path, robot_name: str) -> dict[str, np.ndarray]:
    """The output rows of ``retarget run CLIP --robot ROBOT`` (default options), in memory."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    robot = load_robot(robot_name)
    motion = load_motion(clip)
    trajectory = retarget_motion(motion, robot, RunOptions(robot=robot_name)).trajectory
    return {
        "times": np.asarray(trajectory.times),
        "rows": np.hstack(
            [
                np.asarray(trajectory.base_positions),
                np.asarray(trajectory.base_quaternions),
                np.asarray(trajectory.joint_positions),
            ]
        ),
    }


def _runs(robots: list[str]) -> list[tuple[str, Path]]:
    return [(robot, clip) for robot in robots for clip in clips()]


def store(directory: Path, robots: list[str]) -> None:
    """Retarget every run and keep its rows under ``directory``."""
    for robot, clip in _runs(robots):
        out = directory / robot / f"{clip.stem}.npz"
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            np.savez_compressed(out, **rows_of(clip, robot))
        except Exception as error:  # a run that fails is stored as such, and compared as such
            np.savez_compressed(out, error=np.array(f"{type(error).__name__}: {error}"))
        print(f"stored {robot:6s} {clip.name}", flush=True)


def compare(directory: Path, robots: list[str], tolerance: float) -> int:
    """Retarget every run again and compare it with the stored rows; 1 where any differs."""
    lines = [
        f"# Fingerprints: every shipped clip, now against `{directory.name}` "
        f"(tolerance {tolerance:g})",
        "",
        f"`python benchmarks/fingerprints.py compare`, {platform.machine()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}.",
        "",
        "| robot | clip | rows before | rows now | max abs diff | verdict |",
        "|---|---|---|---|---|---|",
    ]
    failures = 0
    for robot, clip in _runs(robots):
        path = directory / robot / f"{clip.stem}.npz"
        if not path.exists():
            lines.append(f"| {robot} | {clip.name} | - | - | - | not stored |")
            failures += 1
            continue
        before = np.load(path)
        try:
            now = rows_of(clip, robot)
        except Exception as error:
            same = "error" in before.files
            lines.append(
                f"| {robot} | {clip.name} | - | - | - | {'same error' if same else error} |"
            )
            failures += 0 if same else 1
            continue
        if "error" in before.files:
            lines.append(f"| {robot} | {clip.name} | error | {len(now['rows'])} | - | now runs |")
            continue
        n0, n1 = len(before["rows"]), len(now["rows"])
        if n0 != n1:
            lines.append(f"| {robot} | {clip.name} | {n0} | {n1} | - | ROW COUNT |")
            failures += 1
            continue
        diff = float(np.max(np.abs(before["rows"] - now["rows"]))) if n0 else 0.0
        ok = diff <= tolerance
        failures += 0 if ok else 1
        lines.append(
            f"| {robot} | {clip.name} | {n0} | {n1} | {diff:.2e} | {'same' if ok else 'DIFFERS'} |"
        )
        print(lines[-1], flush=True)
    lines += ["", f"{failures} run(s) differ."]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "fingerprints.md").write_text("\n".join(lines) + "\n")
    print(f"{failures} run(s) differ")
    return 1 if failures else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("store", "compare"))
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR)
    parser.add_argument("--robots", default="jvrc1,g1,h1")
    parser.add_argument("--tolerance", type=float, default=1e-6)
    args = parser.parse_args()
    robots = args.robots.split(",")
    if args.action == "store":
        store(args.dir, robots)
    else:
        sys.exit(compare(args.dir, robots, args.tolerance))


if __name__ == "__main__":
    main()
