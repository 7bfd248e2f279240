"""What the self-collision dampers and the check of every run cost: one `retarget_motion` of a clip
with and without the dampers, in instructions (callgrind) or seconds.

    python benchmarks/self_collision_cost.py [--robot jvrc1] [--clip PATH] [--callgrind]

Without ``--callgrind``: each configuration's stage seconds (``timings``: targets, solve, quality,
pose, self_collision) of one run in a child process, wall time under whatever load the machine has.
With ``--callgrind``: each child runs under ``valgrind --tool=callgrind`` (collection toggled on
``_operator_call``, i.e. the one ``retarget_motion`` call), and the inclusive instruction counts of
the whole call and of the compiled parts are read back with ``callgrind_annotate``: the step's path
loop (``rt::Native::run``), its QPs (``daqp_quadprog``), the damper rows (``capsule_pair_rows``'s
narrow phase ``capsule_pair_near``) and the check of every output row (``capsule_clearances``).
Instruction counts do not depend on the load: compare them, not the seconds, between two trees.
Appends the table to ``benchmarks/results/self_collision_cost.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_log import print_and_append

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RESULTS = Path(__file__).resolve().parent / "results" / "self_collision_cost.md"
#: Compiled functions whose inclusive instruction counts are reported (callgrind names, a part).
COUNTED = {
    "retarget_motion": "_operator_call",
    "path loop (Native::run)": "rt::Native::run(",
    "step QPs (daqp_quadprog)": "daqp_quadprog",
    "damper rows past the broad phase": "capsule_pair_near(",
    "damper rows, every call (main before round 8)": "rt::capsule_pair_rows(",
    "check of every row (capsule_clearances)": "capsule_clearances(",
}

CHILD = """
import json, operator, sys, time
from dataclasses import replace
from pathlib import Path
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.robot import load_robot
robot_name, clip, dampers, out = sys.argv[1], sys.argv[2], sys.argv[3] == "on", sys.argv[4]
robot = load_robot(robot_name)
if not dampers:
    robot = replace(robot, settings=replace(robot.settings, self_collision_dampers=False))
motion = load_motion(Path(clip))
start = time.perf_counter()
result = operator.call(retarget_motion, motion, robot, RunOptions(robot=robot_name))
wall = time.perf_counter() - start
Path(out).write_text(json.dumps({"wall": wall, "timings": result.timings,
    "steps": result.report["steps"], "rows": result.report["frames_out"]}))
"""


def run_child(robot: str, clip: Path, dampers: bool, callgrind: bool, work: Path) -> dict:
    """One configuration in a child process: its figures (and instruction counts)."""
    tag = "on" if dampers else "off"
    figures = work / f"{tag}.json"
    command = [sys.executable, "-c", CHILD, robot, str(clip), tag, str(figures)]
    profile = work / f"callgrind.{tag}"
    if callgrind:
        command = [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={profile}",
            "--toggle-collect=_operator_call*",
            *command,
        ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    subprocess.run(command, check=True, env=env, cwd=ROOT, capture_output=True)
    out = json.loads(figures.read_text())
    if callgrind:
        out["instructions"] = instruction_counts(profile)
    return out


def instruction_counts(profile: Path) -> dict[str, int]:
    """Inclusive instruction counts of :data:`COUNTED` in a callgrind profile (0: not called)."""
    text = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(profile)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    counts = {}
    for label, name in COUNTED.items():
        found = [
            int(m.group(1).replace(",", ""))
            for line in text.splitlines()
            if name in line and (m := re.match(r"\s*([\d,]+)", line))
        ]
        counts[label] = max(found, default=0)
    return counts


def table(robot: str, clip: Path, runs: dict[str, dict], callgrind: bool) -> str:
    """The markdown section of the runs."""
    lines = [
        f"## {clip.name} on {robot}, with and without the self-collision dampers — "
        f"{time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `python benchmarks/self_collision_cost.py --robot {robot}"
        f"{' --callgrind' if callgrind else ''}`; {platform.machine()}, Python "
        f"{platform.python_version()}, load average {os.getloadavg()[0]:.1f} at the end.",
        "",
        "| | with the dampers | without | difference |",
        "|---|---|---|---|",
    ]
    on, off = runs["on"], runs["off"]
    lines.append(
        f"| IK steps / output rows | {on['steps']} / {on['rows']} | "
        f"{off['steps']} / {off['rows']} | |"
    )
    if callgrind:
        for label in COUNTED:
            a, b = on["instructions"][label], off["instructions"][label]
            if a == 0 and b == 0:
                continue
            lines.append(
                f"| {label} [M instructions] | {a / 1e6:,.1f} | {b / 1e6:,.1f} | "
                f"{(a - b) / 1e6:+,.1f} |"
            )
    for stage in ("targets", "solve", "quality", "pose", "self_collision"):
        a, b = on["timings"].get(stage, 0.0), off["timings"].get(stage, 0.0)
        lines.append(f"| {stage} [s, wall] | {a:.3f} | {b:.3f} | {a - b:+.3f} |")
    lines.append(
        f"| retarget_motion [s, wall] | {on['wall']:.3f} | {off['wall']:.3f} | "
        f"{on['wall'] - off['wall']:+.3f} |"
    )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="jvrc1")
    parser.add_argument("--clip", type=Path, default=LAFAN)
    parser.add_argument("--callgrind", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        runs = {
            tag: run_child(args.robot, args.clip, tag == "on", args.callgrind, Path(work))
            for tag in ("on", "off")
        }
    print_and_append(table(args.robot, args.clip, runs, args.callgrind), RESULTS)


if __name__ == "__main__":
    main()
