"""Every robot of ../shared/data/robots, given as a bare URDF path, on the shipped clips (issue 19).

    python benchmarks/robots.py [--robots-dir ../shared/data/robots] [--clips lafan1,walk,...]
    python benchmarks/robots.py --all-clips --output benchmarks/results/robots_all.md

Each robot is loaded as a new user gives it (``load_robot(path)``: no settings file, every frame
detected, the reference pose found) and retargeted as ``retarget run`` does (``retarget_motion``)
on LAFAN1, a Bandai walk, the bye-bye wave and CMU 01_01 (``--all-clips``: every shipped motion
clip). Per run: whether it finished (the error
line where it did not), limit violations, level-1 fallbacks (steps, and the source frames where
they happen), feet (level-1) error, ground penetration, hands error, pose fidelity. The bars
(issue 19): finished, 0 violations, 0 fallbacks, penetration <= 5 mm, pose mean <= 15 deg and
unlike <= 10 %. Writes ``benchmarks/results/robots.md`` and
``.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
#: The training robots (../shared/data/robots): folder -> URDF inside it.
ROBOTS = {
    "unitree_h1_2": "h1_2_description/h1_2.urdf",
    "unitree_g1_23": "g1_description/g1_23dof.urdf",
    "booster_t1": "T1/T1_serial.urdf",
    "hightorque_hi": "hightorque_hi/hi_25dof.urdf",
    "icub": "example-robot-data/robots/icub_description/robots/icub.urdf",
}
#: Clip name -> path under data/.
CLIPS = {
    "lafan1": "lafan1/lafan1_clip_3945f__bvhtools_test2.bvh",
    "walk": "bandai_namco/dataset-2/dataset-2_walk_normal_001.bvh",
    "bye-bye": "bandai_namco/dataset-1/dataset-1_byebye_normal_001.bvh",
    "cmu_01_01": "cmu/fairmotion/01_01.bvh",
}
#: Bars of issue 19.
PENETRATION_BAR = 0.005
POSE_MEAN_BAR = 15.0  # [deg]
UNLIKE_BAR = 0.10


def evaluate(urdf: Path, clip: Path) -> dict[str, Any]:
    """Retarget one clip onto one bare URDF; the row (``error`` set where the run stopped)."""
    from retarget.errors import RetargetError
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    row: dict[str, Any] = {"clip": clip.name}
    start = time.perf_counter()
    try:
        robot = load_robot(urdf)
        result = retarget_motion(load_motion(clip), robot, RunOptions(robot=str(urdf)))
    except (RetargetError, Exception) as e:  # noqa: BLE001 - every stop is a row of the table
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        row["error"] = f"{type(e).__name__}: {first}"[:300]
        return row
    report = result.report
    quality = report["quality"]
    errors = quality["task_errors"]

    def mean(names: tuple[str, ...]) -> float | None:
        values = [errors[n]["mean"] for n in names if n in errors]
        return sum(values) / len(values) if values else None

    feet = [v["max"] for k, v in errors.items() if v["level"] == 1 and k.endswith("position")]
    row.update(
        frames=report["frames_in"],
        position_violations=quality["position_violations"],
        velocity_violations=quality["velocity_violations"],
        fallback_steps=report["level1_fallback_steps"],
        fallback_frames=report.get("level1_fallback_frames", []),
        feet_error_max_m=max(feet, default=0.0),
        penetration_max_m=quality["ground_penetration"],
        hands_error_mean_m=mean(("left_hand.position", "right_hand.position")),
        pose_mean_deg=(report.get("pose") or {}).get("mean_deg"),
        pose_unlike=(report.get("pose") or {}).get("unlike_share"),
        seconds=time.perf_counter() - start,
    )
    return row


def _frames(frames: list[int], most: int = 8) -> str:
    shown = ", ".join(str(f) for f in frames[:most])
    return shown + (f" (+{len(frames) - most})" if len(frames) > most else "")


def _passes(row: dict[str, Any]) -> bool:
    return "error" not in row and (
        row["position_violations"] == 0
        and row["velocity_violations"] == 0
        and row["fallback_steps"] == 0
        and row["penetration_max_m"] <= PENETRATION_BAR
        and row.get("pose_mean_deg") is not None
        and row["pose_mean_deg"] <= POSE_MEAN_BAR
        and row["pose_unlike"] <= UNLIKE_BAR
    )


def _pose(row: dict[str, Any]) -> str:
    if row.get("pose_mean_deg") is None:
        return "not measured | -"
    return f"{row['pose_mean_deg']:.1f} | {100 * row['pose_unlike']:.0f} %"


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table of the rows."""
    lines = [
        "| robot | clip | frames | pos/vel violations | fallback steps (source frames) | "
        "feet max [mm] | penetration [mm] | hands mean [mm] | pose mean [deg] | unlike | bars |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(
                f"| {r['robot']} | {r['clip']} | - | - | - | - | - | - | - | - | {r['error']} |"
            )
            continue
        hands = (
            "no hands"
            if r["hands_error_mean_m"] is None
            else f"{r['hands_error_mean_m'] * 1e3:.1f}"
        )
        fallbacks = str(r["fallback_steps"])
        if r["fallback_steps"]:
            fallbacks += f" ({_frames(r['fallback_frames'])})"
        lines.append(
            f"| {r['robot']} | {r['clip']} | {r['frames']} | "
            f"{r['position_violations']}/{r['velocity_violations']} | {fallbacks} | "
            f"{r['feet_error_max_m'] * 1e3:.3f} | {r['penetration_max_m'] * 1e3:.2f} | {hands} | "
            f"{_pose(r)} | {'pass' if _passes(r) else 'FAIL'} |"
        )
    return "\n".join(lines)


def main() -> None:
    """Run the grid and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    shared = next(
        (d / "shared" / "data" / "robots" for d in ROOT.parents if (d / "shared").is_dir()),
        ROOT.parent / "shared" / "data" / "robots",
    )
    parser.add_argument("--robots-dir", type=Path, default=shared, help="(../shared/data/robots)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated folders")
    parser.add_argument("--clips", default=",".join(CLIPS), help=f"of {', '.join(CLIPS)}")
    parser.add_argument(
        "--all-clips", action="store_true", help="every shipped motion clip (not Geno's poses)"
    )
    parser.add_argument("--output", type=Path, default=RESULTS / "robots.md")
    args = parser.parse_args()
    rows = []
    for name in args.robots.split(","):
        urdf = args.robots_dir / name / ROBOTS[name]
        clips = (
            sorted(p for p in (ROOT / "data").rglob("*.bvh") if "geno" not in p.parts)
            if args.all_clips
            else [ROOT / "data" / CLIPS[c] for c in args.clips.split(",")]
        )
        for clip in clips:
            row = {"robot": name, **evaluate(urdf, clip)}
            rows.append(row)
            print(table([row]).splitlines()[-1], flush=True)
    passed = sum(_passes(r) for r in rows)
    text = "\n".join(
        [
            "# Bare URDFs of ../shared/data/robots on the shipped clips (issue 19)",
            "",
            "`python benchmarks/robots.py` on "
            f"{platform.machine()}, Python {platform.python_version()}, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Each robot given as a bare "
            "URDF path (no settings file): frames detected, reference pose found. Bars: the run "
            "finishes, 0 position/velocity violations, 0 level-1 fallbacks, penetration <= 5 mm, "
            "pose fidelity mean <= 15 deg and unlike <= 10 % (`retarget.quality.pose`).",
            "",
            f"**{passed} of {len(rows)} runs meet the bars.**",
            "",
            table(rows),
            "",
        ]
    )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    args.output.with_suffix(".json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
    print(f"{passed} of {len(rows)} runs meet the bars; wrote {args.output}")


if __name__ == "__main__":
    main()
