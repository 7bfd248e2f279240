"""Quality of `retarget run` on every shipped clip, for every shipped humanoid (SPEC §5).

    python benchmarks/quality.py [--velocity-scale 1.0] [--robots jvrc1,g1,h1]

Writes `benchmarks/results/quality[_vs<scale>].md` and `.json`: per clip and robot, frames, time
dilation, limit violations, level-1 fallbacks, feet (level-1) error, hands/pelvis errors, foot skating
and ground penetration, as measured by `retarget.quality` on the output rows.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"


def clips() -> list[Path]:
    """Every BVH under data/ with at least 10 frames' worth of motion (Geno poses are 2 frames)."""
    return sorted(p for p in (ROOT / "data").rglob("*.bvh") if "geno" not in p.parts)


def evaluate(clip: Path, robot_name: str, velocity_scale: float) -> dict[str, object]:
    """Retarget one clip and return its row."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    robot = load_robot(robot_name, velocity_scale=velocity_scale)
    motion = load_motion(clip)
    start = time.perf_counter()
    result = retarget_motion(
        motion, robot, RunOptions(robot=robot_name, velocity_scale=velocity_scale)
    )
    seconds = time.perf_counter() - start
    r = result.report
    q = r["quality"]
    errors = q["task_errors"]

    def worst(level: int, suffix: str) -> float:
        values = [v["max"] for k, v in errors.items() if v["level"] == level and k.endswith(suffix)]
        return max(values, default=0.0)

    def mean(names: tuple[str, ...]) -> float:
        values = [errors[n]["mean"] for n in names if n in errors]
        return sum(values) / len(values) if values else 0.0

    return {
        "clip": clip.name,
        "robot": robot_name,
        "frames": r["frames_in"],
        "time_dilation": r["time_dilation"],
        "position_violations": q["position_violations"],
        "velocity_violations": q["velocity_violations"],
        "fallback_steps": r["level1_fallback_steps"],
        "feet_error_max_m": worst(1, "position"),
        "hands_error_mean_m": mean(("left_hand.position", "right_hand.position")),
        "pelvis_error_mean_m": mean(("pelvis.position",)),
        "skate_mean_mm_s": q["foot_skating_mean"],
        "penetration_max_m": q["ground_penetration"],
        "seconds": seconds,
        "frames_per_second": r["frames_in"] / seconds,
    }


def main() -> None:
    """Run the grid and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--velocity-scale", type=float, default=1.0)
    parser.add_argument("--robots", default="jvrc1,g1,h1")
    args = parser.parse_args()
    rows = [
        evaluate(clip, robot, args.velocity_scale)
        for robot in args.robots.split(",")
        for clip in clips()
    ]
    suffix = "" if args.velocity_scale == 1.0 else f"_vs{args.velocity_scale:g}"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"quality{suffix}.json").write_text(json.dumps(rows, indent=2) + "\n")
    header = (
        "| robot | clip | frames | dilation | pos/vel violations | fallbacks | feet max [mm] | "
        "hands mean [mm] | pelvis mean [mm] | skating [mm/s] | penetration [mm] | frames/s |"
    )
    lines = [
        f"# Quality on every shipped clip (velocity scale {args.velocity_scale:g})",
        "",
        f"Command: `python benchmarks/quality.py --velocity-scale {args.velocity_scale:g}` — "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {platform.machine()}, Python "
        f"{platform.python_version()} (2-core machine, other work running).",
        "",
        header,
        "|" + "---|" * 12,
    ]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['clip']} | {r['frames']} | {r['time_dilation']:.3f} | "
            f"{r['position_violations']}/{r['velocity_violations']} | {r['fallback_steps']} | "
            f"{r['feet_error_max_m'] * 1e3:.4g} | {r['hands_error_mean_m'] * 1e3:.1f} | "
            f"{r['pelvis_error_mean_m'] * 1e3:.1f} | {r['skate_mean_mm_s']:.2f} | "
            f"{r['penetration_max_m'] * 1e3:.2f} | {r['frames_per_second']:.0f} |"
        )
    text = "\n".join(lines) + "\n"
    (RESULTS / f"quality{suffix}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
