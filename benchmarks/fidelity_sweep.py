"""Sweep of the segment-direction weight: pose fidelity against hand error and time dilation.

    python benchmarks/fidelity_sweep.py [--weights 0,0.01,0.03,0.1]
        [--key segments|leg_segments|leg_reach|foot_yaw_margin] [--set leg_segments=3] [--robots jvrc1,g1,h1]
        [--clips lafan1,byebye] [-o benchmarks/results/fidelity_sweep.md]

For each weight (``[weights] segments`` of the robot settings, the arms' directions, or with
``--key leg_segments`` the thighs' and shins', ``retarget.mapping.segments.segment_weight``; 0: no
such direction tasks; with ``--key leg_reach`` the share of the legs' direction targets joining
the robot's hip and ankle targets, ``retarget.mapping.segments.target_directions``; with ``--key
foot_yaw_margin`` the margin [rad] standing feet keep inside the hip yaw range,
``retarget.mapping.settings.MappingSettings``; ``--set``:
other ``[weights]`` held fixed) retargets every shipped clip (or those whose name contains one of
``--clips``) onto each robot and measures pose fidelity (``retarget.quality.pose.measure_pose``:
mean / p95 segment angle, unlike share, root speed ratio, hip path ratio), the pelvis's and the
hands' mean error (report ``task_errors``), the time dilation, limit violations and level-1
fallbacks, the feet's skate and ground penetration. Writes a markdown table (one row per weight x
robot x clip, then per weight x robot the means over clips).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"


def clips(filters: list[str]) -> list[Path]:
    """Shipped BVH clips (Geno poses excluded), those matching a filter if any."""
    found = sorted(p for p in (ROOT / "data").rglob("*.bvh") if "geno" not in p.parts)
    return [p for p in found if not filters or any(f in p.name for f in filters)]


def evaluate(
    clip: Path,
    robot_name: str,
    weight: float,
    key: str = "segments",
    fixed: dict[str, float] | None = None,
) -> dict[str, object]:
    """Retarget one clip with a segment weight (``[weights] <key>``, and the ``fixed`` ones);
    its figures."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.quality.pose import measure_pose
    from retarget.robot import load_robot

    robot = load_robot(robot_name)
    robot.settings.weights.update(fixed or {})
    robot.settings.weights[key] = weight
    motion = load_motion(clip)
    start = time.perf_counter()
    result = retarget_motion(motion, robot, RunOptions(robot=robot_name))
    seconds = time.perf_counter() - start
    pose = measure_pose(robot, motion, result.trajectory)
    report = result.report
    errors = report["quality"]["task_errors"]
    hands = [
        errors[n]["mean"] for n in ("left_hand.position", "right_hand.position") if n in errors
    ]
    return {
        "weight": weight,
        "robot": robot_name,
        "clip": clip.name,
        "frames": report["frames_in"],
        "dilation": report["time_dilation"],
        "violations": report["quality"]["position_violations"]
        + report["quality"]["velocity_violations"],
        "fallbacks": report["level1_fallback_steps"],
        "hands_mm": 1e3 * max(hands, default=0.0),
        "pose_mean": pose.mean,
        "pose_p95": pose.p95,
        "unlike": pose.unlike_share,
        "root_speed": pose.root_speed_ratio,
        "hip_path": pose.path_ratio,
        "pelvis_mm": 1e3 * errors["pelvis.position"]["mean"]
        if "pelvis.position" in errors
        else 0.0,
        "skate_mm_s": float(report["quality"]["foot_skating_mean"]),
        "ground_mm": 1e3 * float(report["quality"]["ground_penetration"]),
        "seconds": seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="0,0.01,0.03,0.1")
    parser.add_argument(
        "--key",
        default="segments",
        choices=("segments", "leg_segments", "leg_reach", "foot_yaw_margin"),
    )
    parser.add_argument("--robots", default="jvrc1,g1,h1")
    parser.add_argument(
        "--set", default="", help="other [weights] held fixed, e.g. leg_segments=3,hands=1"
    )
    parser.add_argument("--clips", default="", help="comma-separated name parts (default: all)")
    parser.add_argument("-o", "--output", type=Path, default=RESULTS / "fidelity_sweep.md")
    args = parser.parse_args()
    weights = [float(w) for w in args.weights.split(",")]
    fixed = {k: float(v) for k, v in (kv.split("=") for kv in args.set.split(",") if kv)}
    robots = args.robots.split(",")
    chosen = clips([c for c in args.clips.split(",") if c])
    rows = []
    for weight in weights:
        for robot in robots:
            for clip in chosen:
                row = evaluate(clip, robot, weight, args.key, fixed)
                rows.append(row)
                print(
                    f"w={weight} {robot} {clip.name}: pose {row['pose_mean']:.1f} / "
                    f"{row['pose_p95']:.1f} deg, unlike {100 * float(row['unlike']):.1f} %, "  # type: ignore[arg-type]
                    f"hip path {row['hip_path']:.2f}x, pelvis {row['pelvis_mm']:.0f} mm, "
                    f"hands {row['hands_mm']:.1f} mm, dilation {row['dilation']:.3f}, "
                    f"root {row['root_speed']:.1f}x, viol {row['violations']}, "
                    f"fallbacks {row['fallbacks']}, skate {row['skate_mm_s']:.2f} mm/s, "
                    f"ground {row['ground_mm']:.2f} mm",
                    flush=True,
                )
    lines = [
        "# Segment-direction weight sweep",
        "",
        f"Command: `python benchmarks/fidelity_sweep.py --weights {args.weights} --key {args.key} "
        f"{' --set ' + args.set if args.set else ''} --robots "
        f"{args.robots}{' --clips ' + args.clips if args.clips else ''}` — "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {platform.machine()}, Python "
        f"{platform.python_version()} (2-core machine, other work running).",
        "",
        "Hands: the worse hand's mean error; pose: `retarget.quality.pose` (mean / p95 segment "
        "angle to the performer, unlike share, root speed / performer's scaled hip speed).",
        "",
        "| weight | robot | clips | pose mean [deg] | worst clip mean [deg] | unlike (mean) | "
        "worst unlike | hands (worst clip) [mm] | dilation (worst) | root speed (worst) | "
        "violations | fallbacks |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for weight in weights:
        for robot in robots:
            mine = [r for r in rows if r["weight"] == weight and r["robot"] == robot]
            if not mine:
                continue

            def values(key: str, of: list[dict[str, object]] = mine) -> list[float]:
                return [float(r[key]) for r in of]  # type: ignore[arg-type]

            lines.append(
                f"| {weight:g} | {robot} | {len(mine)} | "
                f"{sum(values('pose_mean')) / len(mine):.1f} | {max(values('pose_mean')):.1f} | "
                f"{100 * sum(values('unlike')) / len(mine):.0f} % | "
                f"{100 * max(values('unlike')):.0f} % | {max(values('hands_mm')):.1f} | "
                f"{max(values('dilation')):.3f} | {max(values('root_speed')):.1f}x | "
                f"{int(sum(values('violations')))} | {int(sum(values('fallbacks')))} |"
            )
    lines += [
        "",
        "| weight | robot | clip | pose mean / p95 [deg] | unlike | hands [mm] | dilation | "
        "root speed | hip path | pelvis mean [mm] | skate [mm/s] | ground [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['weight']:g} | {r['robot']} | {r['clip']} | {r['pose_mean']:.1f} / "
            f"{r['pose_p95']:.1f} | {100 * float(r['unlike']):.1f} % | {r['hands_mm']:.1f} | "  # type: ignore[arg-type]
            f"{r['dilation']:.3f} | {r['root_speed']:.1f}x | {r['hip_path']:.2f}x | "
            f"{r['pelvis_mm']:.0f} | {r['skate_mm_s']:.2f} | {r['ground_mm']:.2f} |"
        )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
