"""Run every method on every robot and clip, and write the results (``benchmarks/peers.py``)."""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from peers_lib.metrics import BenchmarkRow, ours_row, peer_row
from peers_lib.problem import PeerProblem, PeerRun, start_configuration
from peers_lib.report import write_results
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion, whole_clip
from retarget.robot import Robot, body_dimensions, load_robot

REPOSITORY: Final = Path(__file__).resolve().parents[2]
RESULTS: Final = REPOSITORY / "benchmarks" / "results"
OURS: Final = ("decoupled", "conventional")
PEERS: Final = ("pink", "mink", "placo")
#: Python module that each peer needs.
PEER_MODULES: Final = {"pink": "pink", "mink": "mink", "placo": "placo"}
ROBOTS: Final = ("g1", "jvrc1")


@dataclass(frozen=True)
class ClipSpec:
    """A clip of the benchmark: a slice of a shipped BVH file.

    Attributes:
        label: short name in the table.
        path: the BVH file, relative to the repository.
        start: first frame kept.
        end: frame to stop at (exclusive).
    """

    label: str
    path: str
    start: int
    end: int

    def describe(self) -> str:
        """``path [start, end)`` for the table's notes."""
        return f"`{self.path}` frames [{self.start}, {self.end})"


#: The clips: a few hundred frames of each keep the whole run under a minute on this machine. The
#: LAFAN1 slice is one whose foot targets our mapping makes reachable for both robots (frames
#: 900-1200 and 2000-2300 are not: every method misses the feet there by decimetres, a mapping issue
#: that says nothing about the solvers).
CLIPS: Final = (
    ClipSpec("lafan1", "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh", 150, 450),
    ClipSpec("bandai_walk", "data/bandai_namco/dataset-1/dataset-1_walk_normal_001.bvh", 0, 195),
    # frames [1, 600): frame 0 is a T-pose the performer leaves at 85 m/s, which `retarget run`
    # skips as a calibration pose (retarget.mocap.motion.MAX_JOINT_SPEED)
    ClipSpec("cmu_01_01", "data/cmu/fairmotion/01_01.bvh", 1, 600),
)


def available_peers() -> dict[str, bool]:
    """Peer name -> whether its package is installed."""
    return {
        name: importlib.util.find_spec(module) is not None for name, module in PEER_MODULES.items()
    }


def peer_solver(name: str) -> Callable[[PeerProblem], PeerRun]:
    """The adapter of a peer (imported on demand: the peer's package may be missing)."""
    if name == "pink":
        from peers_lib.pink_peer import solve_with_pink

        return solve_with_pink
    if name == "mink":
        from peers_lib.mink_peer import solve_with_mink

        return solve_with_mink
    if name == "placo":
        from peers_lib.placo_peer import solve_with_placo

        return solve_with_placo
    raise ValueError(f"unknown peer '{name}'; peers: {', '.join(PEERS)}")


def run_clip(robot: Robot, clip: ClipSpec, methods: Sequence[str]) -> list[BenchmarkRow]:
    """Every method on one robot and clip.

    Args:
        robot: the robot.
        clip: the clip slice.
        methods: methods to run (ours and peers).
    """
    motion = load_motion(REPOSITORY / clip.path, start=clip.start, end=clip.end)
    rows = []
    for method in methods:
        if method in OURS:
            result = retarget_motion(motion, robot, RunOptions(robot=robot.name, method=method))
            rows.append(ours_row(result, robot, clip.label, method, motion))
        else:
            # the targets `retarget run` uses: a slice calibrated on its whole clip
            targets = compute_targets(
                motion, body_dimensions(robot), calibration_motion=whole_clip(motion, RunOptions())
            )
            problem = PeerProblem(robot, targets, start_configuration(robot, targets))
            rows.append(peer_row(problem, peer_solver(method)(problem), clip.label, motion))
        print(_progress_line(rows[-1]), file=sys.stderr)
    return rows


def _progress_line(row: BenchmarkRow) -> str:
    return (
        f"{row.robot:6s} {row.clip:12s} {row.method:12s} {row.frames_per_second:8.0f} frames/s, "
        f"violations {row.position_violations}/{row.velocity_violations}, feet max "
        f"{row.feet_error_max_m * 1e3:.3g} mm, hands {row.hands_error_mean_m * 1e3:.3g} mm"
    )


def pin_to_one_core() -> str:
    """Run this process (and its BLAS threads) on one CPU core; returns what was done."""
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to CPU core {core} (os.sched_setaffinity)"
    return "not pinned (no sched_setaffinity on this platform)"


def run_benchmark(
    robots: Sequence[str] = ROBOTS,
    clips: Sequence[ClipSpec] = CLIPS,
    methods: Sequence[str] = OURS + PEERS,
) -> tuple[list[BenchmarkRow], dict[str, str]]:
    """Run the benchmark.

    Returns:
        The rows, and notes for the report (peers skipped, core pinning).
    """
    notes = {"cpu": pin_to_one_core()}
    installed = available_peers()
    missing = [m for m in methods if m in PEERS and not installed[m]]
    if missing:
        notes["skipped"] = (
            f"not installed, skipped: {', '.join(missing)} (pip install -e '.[bench]')"
        )
    chosen = [m for m in methods if m not in missing]
    rows: list[BenchmarkRow] = []
    for name in robots:
        robot = load_robot(name)
        for clip in clips:
            rows.extend(run_clip(robot, clip, chosen))
    return rows, notes


def main(argv: Sequence[str] | None = None) -> None:
    """``python benchmarks/peers.py [--robot R ...] [--method M ...] [--output-dir DIR]``."""
    parser = argparse.ArgumentParser(description="Benchmark retarget against pink, mink and placo")
    parser.add_argument("--robot", action="append", choices=ROBOTS, help="robot (repeatable)")
    parser.add_argument(
        "--method", action="append", choices=OURS + PEERS, help="method (repeatable)"
    )
    parser.add_argument("--output-dir", type=Path, default=RESULTS)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    robots = tuple(args.robot or ROBOTS)
    methods = tuple(args.method or OURS + PEERS)
    rows, notes = run_benchmark(robots, CLIPS, methods)
    command = "python benchmarks/peers.py" + (" " + " ".join(argv) if argv else "")
    written = write_results(rows, args.output_dir, command=command, clips=CLIPS, notes=notes)
    for path in written:
        print(path)
