"""Every robot of ../shared/data/robots, given as a bare URDF path, on the shipped clips (issue 19).

    python benchmarks/robots.py [--robots-dir ../shared/data/robots] [--clips lafan1,walk,...]
    python benchmarks/robots.py --all-clips --output benchmarks/results/robots_all.md
    python benchmarks/robots.py --no-meshes alone     # -> results/robots_no_meshes.md
    python benchmarks/robots.py --no-meshes stripped  # -> results/robots_stripped.md
    python benchmarks/robots.py --urdf /tmp/urdf_zoo/*.urdf --output results/robots_zoo.md

``--urdf PATH...`` runs any other URDFs as they are given (each named by its file stem; no true
sole columns: the real soles are unknown without meshes), instead of the training robots.

``--no-meshes`` gives each robot (the training ones and the shipped jvrc1, g1, h1) as the robots
kept aside are given: ``alone``, its .urdf copied alone into an empty folder (every ``<mesh>``
names a file that is not there); ``stripped``, with every ``<visual>``/``<collision>`` whose
geometry is a ``<mesh>`` removed (only primitive shapes left). Soles, hand points and everything
else are then found from what remains; the *true sole* columns say where the real soles (measured
from the meshes, as the with-mesh run takes them) are in the output: the lowest corner of the
lower foot per output row, median and minimum [mm] (0 = on the ground, < 0 under it).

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
import shutil
import tempfile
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
#: The shipped robots, as bare URDFs (their settings are not beside the URDF): name -> URDF under
#: robots/. Part of the ``--no-meshes`` grid.
SHIPPED = {
    "jvrc1": "jvrc1/jvrc_description/urdf/jvrc1.urdf",
    "g1": "g1/example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "h1": "h1/h1_description/urdf/h1.urdf",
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


def shipped_clips() -> list[Path]:
    """Every shipped motion clip (not Geno's poses), sorted."""
    return sorted(p for p in (ROOT / "data").rglob("*.bvh") if "geno" not in p.parts)


def clip_path(name: str) -> Path:
    """The clip ``name``: a key of ``CLIPS`` or a shipped clip's file name without ``.bvh``."""
    if name in CLIPS:
        return ROOT / "data" / CLIPS[name]
    found = [p for p in shipped_clips() if p.stem == name]
    if not found:
        raise SystemExit(f"error: no shipped clip '{name}' (of {', '.join(CLIPS)} or a file stem)")
    return found[0]


def evaluate(urdf: Path, clip: Path, true_soles: dict[str, Any] | None = None) -> dict[str, Any]:
    """Retarget one clip onto one bare URDF; the row (``error`` set where the run stopped).

    ``true_soles``: foot frame -> the real sole (``retarget.robot.Sole``) to follow in the output
    (``true_sole_median_m``, ``true_sole_min_m``); None: the robot's own soles.
    """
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
    own = {robot.frames[f]: robot.soles[f] for f in robot.soles}
    median, lowest = _true_sole_heights(robot, result.trajectory, true_soles or own)
    row.update(
        frames=report["frames_in"],
        position_violations=quality["position_violations"],
        velocity_violations=quality["velocity_violations"],
        fallback_steps=report["level1_fallback_steps"],
        fallback_frames=report.get("level1_fallback_frames", []),
        feet_error_max_m=max(feet, default=0.0),
        penetration_max_m=quality["ground_penetration"],
        true_sole_median_m=median,
        true_sole_min_m=lowest,
        sole_offset_z_m={f: float(robot.soles[f].offset[2]) for f in robot.soles},
        hands_error_mean_m=mean(("left_hand.position", "right_hand.position")),
        pose_mean_deg=(report.get("pose") or {}).get("mean_deg"),
        pose_unlike=(report.get("pose") or {}).get("unlike_share"),
        seconds=time.perf_counter() - start,
    )
    return row


def _true_sole_heights(robot: Any, trajectory: Any, soles: dict[str, Any]) -> tuple[float, float]:
    """Median and minimum over output rows (every 5th) of the lowest corner [m] of the given
    soles (foot frame -> ``Sole``) in the world: where the real soles stand."""
    import numpy as np

    model = robot.model
    ids = {frame: model.frame_id(frame) for frame in soles}
    columns = [trajectory.joint_names.index(n) for n in model.joint_names]
    lows = []
    for k in range(0, len(trajectory.times), 5):
        q = model.neutral_configuration()
        q[:3] = trajectory.base_positions[k]
        q[3:7] = trajectory.base_quaternions[k]
        q[model.joint_q_index] = trajectory.joint_positions[k, columns]
        model.update_placements(q)
        low = min(
            float(min(model.frame_pose(ids[f]).act(c)[2] for c in soles[f].corners()))
            for f in soles
        )
        lows.append(low)
    return float(np.median(lows)), float(min(lows))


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
        "feet max [mm] | penetration [mm] | true sole median / min [mm] | hands mean [mm] | "
        "pose mean [deg] | unlike | bars |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(
                f"| {r['robot']} | {r['clip']} | - | - | - | - | - | - | - | - | - | {r['error']} |"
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
            f"{r['feet_error_max_m'] * 1e3:.3f} | {r['penetration_max_m'] * 1e3:.2f} | "
            f"{r['true_sole_median_m'] * 1e3:+.1f} / {r['true_sole_min_m'] * 1e3:+.1f} | {hands} | "
            f"{_pose(r)} | {'pass' if _passes(r) else 'FAIL'} |"
        )
    return "\n".join(lines)


def without_meshes(urdf: Path, folder: Path, variant: str) -> Path:
    """A copy of ``urdf`` in ``folder`` as a robot kept aside is given (module docstring:
    ``alone`` or ``stripped``); its path."""
    import xml.etree.ElementTree as ET

    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / urdf.name
    if variant == "alone":
        shutil.copyfile(urdf, copy)
        return copy
    root = ET.fromstring(urdf.read_text(encoding="utf-8", errors="replace"))
    for link in root.iter("link"):
        for element in [*link.findall("visual"), *link.findall("collision")]:
            if element.find("geometry/mesh") is not None:
                link.remove(element)
    copy.write_text(ET.tostring(root, encoding="unicode"), encoding="utf-8")
    return copy


def main() -> None:
    """Run the grid and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    shared = next(
        (d / "shared" / "data" / "robots" for d in ROOT.parents if (d / "shared").is_dir()),
        ROOT.parent / "shared" / "data" / "robots",
    )
    parser.add_argument("--robots-dir", type=Path, default=shared, help="(../shared/data/robots)")
    parser.add_argument(
        "--robots",
        default=None,
        help=f"comma-separated, of {', '.join([*ROBOTS, *SHIPPED])} (default: the training "
        "robots; with --no-meshes the shipped ones too)",
    )
    parser.add_argument(
        "--clips",
        default=",".join(CLIPS),
        help=f"of {', '.join(CLIPS)}, or any shipped clip's file name without .bvh",
    )
    parser.add_argument(
        "--all-clips", action="store_true", help="every shipped motion clip (not Geno's poses)"
    )
    parser.add_argument(
        "--no-meshes",
        choices=("alone", "stripped"),
        default=None,
        help="give each URDF without its meshes (module docstring)",
    )
    parser.add_argument(
        "--urdf",
        type=Path,
        nargs="+",
        default=None,
        metavar="PATH",
        help="any other URDFs, run as given (named by file stem) instead of the training robots",
    )
    parser.add_argument("--output", type=Path, default=None, help="(results/robots*.md)")
    args = parser.parse_args()
    from retarget.robot import load_robot

    given_paths = {p.stem: p.resolve() for p in args.urdf or ()}
    names = (
        list(given_paths)
        if given_paths
        else args.robots.split(",")
        if args.robots
        else [*ROBOTS, *(SHIPPED if args.no_meshes else ())]
    )
    output = args.output or RESULTS / (
        {"alone": "robots_no_meshes.md", "stripped": "robots_stripped.md"}.get(
            args.no_meshes or "", "robots.md"
        )
    )
    rows = []
    with tempfile.TemporaryDirectory(prefix="robots_no_meshes_") as scratch:
        for name in names:
            urdf = (
                given_paths[name]
                if name in given_paths
                else ROOT / "robots" / SHIPPED[name]
                if name in SHIPPED
                else (args.robots_dir / name / ROBOTS[name])
            )
            true_soles = None
            if args.no_meshes and name not in given_paths:
                with_meshes = load_robot(urdf)
                true_soles = {
                    with_meshes.frames[f]: with_meshes.soles[f] for f in with_meshes.soles
                }
                urdf = without_meshes(urdf, Path(scratch) / name, args.no_meshes)
            clips = (
                shipped_clips() if args.all_clips else [clip_path(c) for c in args.clips.split(",")]
            )
            for clip in clips:
                row = {"robot": name, **evaluate(urdf, clip, true_soles)}
                rows.append(row)
                print(table([row]).splitlines()[-1], flush=True)
    passed = sum(_passes(r) for r in rows)
    given = {
        None: "Each robot given as a bare URDF path (no settings file)",
        "alone": "Each robot given as a bare URDF path copied alone into an empty folder (no "
        "settings file, every mesh file missing)",
        "stripped": "Each robot given as a bare URDF path with every mesh element removed (no "
        "settings file, primitive shapes only)",
    }[args.no_meshes]
    command = (
        "python benchmarks/robots.py"
        + (f" --urdf {' '.join(str(p) for p in given_paths.values())}" if given_paths else "")
        + (" --all-clips" if args.all_clips else "")
        + (f" --no-meshes {args.no_meshes}" if args.no_meshes else "")
    )
    text = "\n".join(
        [
            f"# Bare URDFs on the shipped clips (issue 19){' without meshes' if args.no_meshes else ''}",
            "",
            f"`{command}` on "
            f"{platform.machine()}, Python {platform.python_version()}, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. {given}: frames detected, "
            "soles measured or found, reference pose found. Bars: the run "
            "finishes, 0 position/velocity violations, 0 level-1 fallbacks, penetration <= 5 mm, "
            "pose fidelity mean <= 15 deg and unlike <= 10 % (`retarget.quality.pose`). True "
            "sole: the lowest corner of the lower foot's real sole (from the meshes) per output "
            "row, median / minimum over the run (0 = on the ground).",
            "",
            f"**{passed} of {len(rows)} runs meet the bars.**",
            "",
            table(rows),
            "",
        ]
    )
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    output.with_suffix(".json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
    print(f"{passed} of {len(rows)} runs meet the bars; wrote {output}")


if __name__ == "__main__":
    main()
