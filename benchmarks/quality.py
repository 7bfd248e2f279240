"""Quality of `retarget run` on every shipped clip, for every shipped humanoid (SPEC §5).

    python benchmarks/quality.py [--velocity-scale 1.0] [--robots jvrc1,g1,h1] [--clips lafan1,01_01]
        [--name quality_mine]

Writes `benchmarks/results/quality[_vs<scale>].md` and `.json` (or `<name>.md`, `.json`): per clip
and robot, frames, time dilation, limit violations, level-1 fallbacks, feet (level-1) error,
hands/pelvis errors, foot skating and ground penetration, as measured by `retarget.quality` on the
output rows; pose fidelity (`retarget.quality.pose`: segment angles to the performer, mean / p95 /
unlike share, root speed and hip path against the performer's scaled ones, and the root speed
against issue 16's bar) and self-collision (`retarget.quality.self_collision`: share of rows in
contact, deepest penetration), with the time each measure took.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"


def clips(filters: tuple[str, ...] = ()) -> list[Path]:
    """Every BVH under data/ with at least 10 frames' worth of motion (Geno poses are 2 frames),
    those whose name contains one of ``filters`` if any."""
    found = sorted(p for p in (ROOT / "data").rglob("*.bvh") if "geno" not in p.parts)
    return [p for p in found if not filters or any(f in p.name for f in filters)]


def root_speed_bar(performer_hip_speed_max: float) -> float:
    """Issue 16's largest allowed root-link speed [m/s] for a performer's fastest hip speed scaled
    by leg length [m/s]: ``2 x speed + 0.2 m/s`` (the bound the solver keeps the floating base
    within, ``retarget.pipeline.solve.ROOT_SPEED_FACTOR`` and ``ROOT_SPEED_MARGIN``)."""
    from retarget.pipeline.solve import ROOT_SPEED_FACTOR, ROOT_SPEED_MARGIN

    return ROOT_SPEED_FACTOR * performer_hip_speed_max + ROOT_SPEED_MARGIN


def evaluate(clip: Path, robot_name: str, velocity_scale: float) -> dict[str, object]:
    """Retarget one clip and return its row."""
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.quality.collision_model import collision_model
    from retarget.quality.pose import measure_pose
    from retarget.quality.self_collision import measure_self_collision
    from retarget.robot import load_robot

    robot = load_robot(robot_name, velocity_scale=velocity_scale)
    motion = load_motion(clip)
    start = time.perf_counter()
    result = retarget_motion(
        motion, robot, RunOptions(robot=robot_name, velocity_scale=velocity_scale)
    )
    seconds = time.perf_counter() - start
    t0 = time.perf_counter()
    pose = measure_pose(robot, motion, result.trajectory)
    t1 = time.perf_counter()
    collision_model(robot)  # built once per robot and process: not part of the check's time
    t2 = time.perf_counter()
    contact = measure_self_collision(robot, motion, result.trajectory)
    t3 = time.perf_counter()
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
        "pose_mean_deg": pose.mean,
        "pose_p95_deg": pose.p95,
        "pose_unlike_share": pose.unlike_share,
        "pose_worst_segment": max(pose.segments, key=lambda n: pose.segments[n].mean),
        "root_speed_ratio": pose.root_speed_ratio,
        "root_speed_max_m_s": pose.root_speed_max,
        "root_speed_bar_m_s": root_speed_bar(pose.performer_hip_speed_max),
        "root_speed_ok": pose.root_speed_max <= root_speed_bar(pose.performer_hip_speed_max),
        "hip_path_ratio": pose.path_ratio,
        "contact_share": contact.contact_share,
        "contact_deepest_m": contact.deepest,
        "contact_deepest_pair": list(contact.deepest_pair or ()),
        "contact_first_row": contact.first_row_in_contact,
        "contact_pairs": len(contact.pairs),
        "pairs_checked": contact.pairs_checked,
        "capsule_contact_share": r["self_collision"]["samples_in_contact_share"],
        "capsule_first_row": r["self_collision"]["first_row_in_contact"],
        "capsule_check_seconds": r["timings_s"]["self_collision"],
        "seconds": seconds,
        "frames_per_second": r["frames_in"] / seconds,
        "pose_seconds": t1 - t0,
        "collision_model_seconds": t2 - t1,
        "self_collision_seconds": t3 - t2,
        "output_rows": result.trajectory.sample_count,
    }


def main() -> None:
    """Run the grid and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--velocity-scale", type=float, default=1.0)
    parser.add_argument("--robots", default="jvrc1,g1,h1")
    parser.add_argument(
        "--clips", default="", help="comma separated parts of clip names (default: every clip)"
    )
    parser.add_argument(
        "--name", default=None, help="results file stem (default: quality[_vs<scale>])"
    )
    args = parser.parse_args()
    filters = tuple(f for f in args.clips.split(",") if f)
    rows = [
        evaluate(clip, robot, args.velocity_scale)
        for robot in args.robots.split(",")
        for clip in clips(filters)
    ]
    suffix = "" if args.velocity_scale == 1.0 else f"_vs{args.velocity_scale:g}"
    stem = args.name or f"quality{suffix}"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{stem}.json").write_text(json.dumps(rows, indent=2) + "\n")
    header = (
        "| robot | clip | frames | dilation | pos/vel violations | fallbacks | feet max [mm] | "
        "hands mean [mm] | pelvis mean [mm] | skating [mm/s] | penetration [mm] | frames/s | "
        "pose mean / p95 [deg] | unlike | root speed | root max / bar [m/s] | hip path | "
        "in contact | deepest [mm] | capsules in contact |"
    )
    lines = [
        f"# Quality on every shipped clip (velocity scale {args.velocity_scale:g})",
        "",
        f"Command: `python benchmarks/quality.py --velocity-scale {args.velocity_scale:g} "
        f"--robots {args.robots}{' --clips ' + args.clips if args.clips else ''}` — "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {platform.machine()}, Python "
        f"{platform.python_version()} (2-core machine, other work running).",
        "",
        "Pose: angle between each robot segment (thighs, shins, upper arms, forearms, trunk) and "
        "the performer's at the same source time, every 20 ms of robot time; *unlike*: some limb "
        "> 45 deg or the trunk > 30 deg; root speed: the root link's fastest speed / the "
        "performer's fastest hip speed scaled by leg length; root max / bar: the root link's fastest "
        "speed against issue 16's bar, 2 x the performer's fastest scaled hip speed + 0.2 m/s "
        "(**over**: above it); hip path: the hip centre's path / the "
        "performer's scaled path (`retarget.quality.pose`). In contact: share of output rows where "
        "two links' exact shapes intersect; deepest: the deepest penetration, on the meshes (the "
        "deepest triangle of each inside the other's convex piece, the smaller) at each pair's "
        "deepest overlaps (`retarget.quality.self_collision`). Capsules in contact: the check of "
        "every run (`retarget.quality.capsule_check`, the report's `self_collision`).",
        "",
        header,
        "|" + "---|" * 20,
    ]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['clip']} | {r['frames']} | {r['time_dilation']:.3f} | "
            f"{r['position_violations']}/{r['velocity_violations']} | {r['fallback_steps']} | "
            f"{r['feet_error_max_m'] * 1e3:.4g} | {r['hands_error_mean_m'] * 1e3:.1f} | "
            f"{r['pelvis_error_mean_m'] * 1e3:.1f} | {r['skate_mean_mm_s']:.2f} | "
            f"{r['penetration_max_m'] * 1e3:.2f} | {r['frames_per_second']:.0f} | "
            f"{r['pose_mean_deg']:.1f} / {r['pose_p95_deg']:.1f} | "
            f"{r['pose_unlike_share'] * 100:.1f} % | {r['root_speed_ratio']:.1f}x | "
            f"{r['root_speed_max_m_s']:.2f} / {r['root_speed_bar_m_s']:.2f}"
            f"{'' if r['root_speed_ok'] else ' **over**'} | "
            f"{r['hip_path_ratio']:.2f}x | {r['contact_share'] * 100:.1f} % | "
            f"{r['contact_deepest_m'] * 1e3:.0f} | {r['capsule_contact_share'] * 100:.1f} % |"
        )
    lines += ["", *_robot_summary(rows)]
    text = "\n".join(lines) + "\n"
    (RESULTS / f"{stem}.md").write_text(text)
    print(text)


def _robot_summary(rows: list[dict[str, object]]) -> list[str]:
    """Per robot: mean of the pose means, unlike range, contact share over all rows, deepest, and
    the measures' time against the retargeting time."""
    out = [
        "| robot | pose mean of means [deg] | unlike [%] min-max | rows in contact (all clips) | "
        "clips with contact | deepest [mm] | retarget [s] | pose [s] | self-collision [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for robot in sorted({str(r["robot"]) for r in rows}):
        mine = [r for r in rows if r["robot"] == robot]

        def total(key: str, of: list[dict[str, object]] = mine) -> float:
            return sum(float(r[key]) for r in of)  # type: ignore[arg-type]

        unlike = [float(r["pose_unlike_share"]) * 100 for r in mine]  # type: ignore[arg-type]
        rows_in_contact = sum(
            float(r["contact_share"]) * float(r["output_rows"])  # type: ignore[arg-type]
            for r in mine
        )
        out.append(
            f"| {robot} | {total('pose_mean_deg') / len(mine):.1f} | "
            f"{min(unlike):.0f}-{max(unlike):.0f} | "
            f"{rows_in_contact / total('output_rows') * 100:.1f} % | "
            f"{sum(1 for r in mine if float(r['contact_share']) > 0)} / {len(mine)} | "  # type: ignore[arg-type]
            f"{max(float(r['contact_deepest_m']) for r in mine) * 1e3:.0f} | "  # type: ignore[arg-type]
            f"{total('seconds'):.1f} | {total('pose_seconds'):.1f} | "
            f"{total('self_collision_seconds'):.1f} |"
        )
    return out


if __name__ == "__main__":
    main()
