"""Benchmark: read the 3945-frame LAFAN1 clip and compute its targets (target: < 0.5 s).

Run: ``/work/venv/bin/python benchmarks/mocap.py`` (from the repository root).
"""

from __future__ import annotations

import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.targets import compute_targets
from retarget.mocap.bvh import read_bvh
from retarget.mocap.motion import load_motion
from retarget.mocap.skeleton import forward_kinematics

CLIP = (
    Path(__file__).resolve().parents[1]
    / "data"
    / "lafan1"
    / "lafan1_clip_3945f__bvhtools_test2.bvh"
)


def benchmark_robot() -> RobotBodyDimensions:
    """A JVRC-1-sized humanoid (leg 0.7 m), built by hand: the benchmark does not need a URDF."""

    def pose(x: float, y: float, z: float) -> np.ndarray:
        transform = np.eye(4)
        transform[:3, 3] = (x, y, z)
        return transform

    rest = {
        body.PELVIS: pose(0, 0, 0.85),
        body.LEFT_HIP: pose(0, 0.09, 0.8),
        body.RIGHT_HIP: pose(0, -0.09, 0.8),
        body.LEFT_FOOT: pose(0, 0.09, 0.1),
        body.RIGHT_FOOT: pose(0, -0.09, 0.1),
        body.LEFT_SHOULDER: pose(0, 0.2, 1.25),
        body.RIGHT_SHOULDER: pose(0, -0.2, 1.25),
        body.LEFT_HAND: pose(0, 0.2, 0.75),
        body.RIGHT_HAND: pose(0, -0.2, 0.75),
        body.TORSO: pose(0, 0, 1.1),
        body.HEAD: pose(0, 0, 1.45),
    }
    return RobotBodyDimensions(rest, 0.7, 0.5, 0.85, {f: 0.1 for f in body.FEET})


def timed(function, repeats: int) -> float:  # type: ignore[no-untyped-def]
    """Median wall time of ``function()`` over ``repeats`` runs [s]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(repeats: int = 10) -> None:
    """Print the timings of the mocap-in stages on the LAFAN1 clip."""
    robot = benchmark_robot()
    clip = read_bvh(CLIP)
    motion = load_motion(CLIP)
    parse = timed(lambda: read_bvh(CLIP), repeats)
    fk = timed(lambda: forward_kinematics(clip), repeats)
    load = timed(lambda: load_motion(CLIP), repeats)
    targets = timed(lambda: compute_targets(motion, robot), repeats)
    total = timed(lambda: compute_targets(load_motion(CLIP), robot), repeats)
    print(
        f"python {sys.version.split()[0]}, numpy {np.__version__}, "
        f"{platform.processor() or platform.machine()}"
    )
    print(f"clip: {CLIP.name}, {motion.frame_count} frames, {len(motion.joint_names)} joints")
    print(f"median of {repeats} runs:")
    print(f"  parse (read_bvh)          {parse * 1e3:7.1f} ms")
    print(f"  forward kinematics        {fk * 1e3:7.1f} ms")
    print(f"  load_motion (all of it)   {load * 1e3:7.1f} ms")
    print(f"  compute_targets           {targets * 1e3:7.1f} ms")
    print(f"  load + targets            {total * 1e3:7.1f} ms   (target < 500 ms)")


if __name__ == "__main__":
    main()
