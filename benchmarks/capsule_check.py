"""Cost of the self-collision check of every run (``retarget.quality.capsule_check``): compiled
(``retarget/ik/native/clearance.cpp``) against the numpy reference, interleaved, on one retargeted
clip; and whether the two report sections agree.

    PYTHONPATH=$PWD python benchmarks/capsule_check.py --robot jvrc1 --repeats 5

Prints wall and CPU (process) time per check [s], best of the repeats: on a loaded machine the
CPU time is the closer one to an idle core's wall time.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path

from retarget.capsules import checked_pairs
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality.capsule_check import CapsuleContacts, check_capsule_contacts
from retarget.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT / "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"


def _differences(ours: object, theirs: object, where: str = "") -> list[str]:
    """Where two JSON-like report sections differ; floats compared to 1e-9 (mm, s)."""
    if isinstance(ours, dict) and isinstance(theirs, dict):
        if ours.keys() != theirs.keys():
            return [f"{where}: keys"]
        return [d for k in ours for d in _differences(ours[k], theirs[k], f"{where}.{k}")]
    if isinstance(ours, list) and isinstance(theirs, list):
        if len(ours) != len(theirs):
            return [f"{where}: length {len(ours)} != {len(theirs)}"]
        return [
            d
            for i, (a, b) in enumerate(zip(ours, theirs, strict=True))
            for d in _differences(a, b, f"{where}[{i}]")
        ]
    if isinstance(ours, float) and isinstance(theirs, float):
        return (
            []
            if math.isclose(ours, theirs, rel_tol=0.0, abs_tol=1e-9)
            else [f"{where}: {ours} != {theirs}"]
        )
    return [] if ours == theirs else [f"{where}: {ours!r} != {theirs!r}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--clip", type=Path, default=CLIP)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    robot = load_robot(args.robot)
    trajectory = retarget_motion(
        load_motion(args.clip), robot, RunOptions(robot=args.robot)
    ).trajectory
    checked = checked_pairs(robot)
    links = {name for pair in checked.pairs for name in pair}
    print(
        f"{args.clip.name} -> {args.robot}: {trajectory.times.size} rows, "
        f"{len(checked.pairs)} pairs, {len(links)} links"
    )
    runs: dict[str, Callable[[], CapsuleContacts]] = {
        "compiled": lambda: check_capsule_contacts(robot, trajectory),
        "numpy": lambda: check_capsule_contacts(robot, trajectory, compiled=False),
    }
    best = {name: (math.inf, math.inf) for name in runs}
    results: dict[str, CapsuleContacts] = {}
    for _ in range(args.repeats):
        for name, run in runs.items():  # interleaved
            wall, cpu = time.perf_counter(), time.process_time()
            results[name] = run()
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    for name, (wall, cpu) in best.items():
        print(f"  {name:8s}: {wall:.3f} s wall, {cpu:.3f} s CPU (best of {args.repeats})")
    differences = _differences(results["compiled"].to_report(), results["numpy"].to_report())
    print(
        "  report sections: "
        + ("the same (floats to 1e-9)" if not differences else "; ".join(differences[:5]))
    )


if __name__ == "__main__":
    main()
