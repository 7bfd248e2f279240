"""How robust is a run to a tiny change? The same clip from start poses 1e-9 rad apart.

    python benchmarks/perturbation.py [--clip PATH | --all-clips] [--robots jvrc1,g1,h1]
                                      [--seeds 20] [--velocity-scales 1,0.2] [-j 2]

A long, fast clip retargeted step by step is chaotic: differences of 1e-10 in one step (a
different summation order, the compiled step against the Python one) grow until the runs visibly
differ, and one run meeting every bar says little about the next. This retargets the clip
``--seeds`` times per robot and velocity scale, the settled start pose's joints moved by normal
noise of 1e-9 rad (seed 0: unmoved), and counts the runs with level-1 fallbacks and their worst
figures (``--all-clips``: every shipped motion clip, one row per clip, robot and scale). Appends
a table to ``benchmarks/results/perturbation.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from results_log import print_and_append

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RESULTS = Path(__file__).resolve().parent / "results" / "perturbation.md"
#: Standard deviation of the joint noise added to the settled start pose [rad].
NOISE = 1e-9


def run_one(clip: Path, robot_name: str, scale: float, seed: int) -> dict[str, object]:
    """One run with the start pose moved by seed ``seed``'s noise; its figures."""
    import numpy as np

    import retarget.pipeline.solve as solve_stage
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    settle = solve_stage.settle
    rng = np.random.default_rng(seed)

    def moved(*args, **kwargs):  # type: ignore[no-untyped-def]
        q = settle(*args, **kwargs).copy()
        if seed:
            q[7:] += rng.normal(0.0, NOISE, q.size - 7)
        return q

    solve_stage.settle = moved  # type: ignore[assignment]
    try:
        robot = load_robot(robot_name, velocity_scale=scale)
        result = retarget_motion(
            load_motion(clip), robot, RunOptions(robot=robot_name, velocity_scale=scale)
        )
    finally:
        solve_stage.settle = settle  # type: ignore[assignment]
    r, q = result.report, result.report["quality"]
    return {
        "clip": clip.name,
        "robot": robot_name,
        "scale": scale,
        "seed": seed,
        "fallbacks": r["level1_fallback_steps"],
        "frames": r["level1_fallback_frames"][:4],
        "feet_mm": q["level1_error_max"] * 1e3,
        "skating": q["foot_skating_mean"],
        "violations": q["position_violations"] + q["velocity_violations"],
        "dilation": r["time_dilation"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clip", type=Path, default=LAFAN)
    parser.add_argument("--all-clips", action="store_true", help="every shipped motion clip")
    parser.add_argument("--robots", default="jvrc1,g1,h1")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--velocity-scales", default="1,0.2")
    parser.add_argument("-j", "--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = parser.parse_args()
    robots = args.robots.split(",")
    scales = [float(s) for s in args.velocity_scales.split(",")]
    if args.all_clips:
        from quality import clips  # benchmarks/quality.py: the shipped motion clips

        chosen = clips()
    else:
        chosen = [args.clip]
    work = [
        (c, r, s, seed)
        for c in chosen
        for r in robots
        for s in scales
        for seed in range(args.seeds)
    ]
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(run_one, *zip(*work, strict=True)))
    elapsed = time.perf_counter() - start
    lines = [
        f"## {'every shipped clip' if args.all_clips else args.clip.name}, {args.seeds} start poses "
        f"per row — {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `python benchmarks/perturbation.py{' --all-clips' if args.all_clips else ''} "
        f"--robots {args.robots} --seeds {args.seeds} "
        f"--velocity-scales {args.velocity_scales}`; {platform.machine()}, Python "
        f"{platform.python_version()}, {args.jobs} processes, {elapsed:.0f} s. Joint noise "
        f"{NOISE:g} rad on the settled start pose (seed 0: none).",
        "",
        "| clip | robot | velocity scale | runs with fallbacks | worst feet error [mm] | skating "
        "max [mm/s] | violations | dilation range | fallback frames seen |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for clip, robot, scale in dict.fromkeys((c.name, r, s) for c, r, s, _ in work):
        rows = [x for x in runs if (x["clip"], x["robot"], x["scale"]) == (clip, robot, scale)]
        bad = [x for x in rows if x["fallbacks"]]
        frames = sorted({f for x in bad for f in x["frames"]})  # type: ignore[attr-defined]
        dil = [float(x["dilation"]) for x in rows]  # type: ignore[arg-type]
        lines.append(
            f"| {clip} | {robot} | {scale:g} | {len(bad)} of {len(rows)} | "
            f"{max(float(x['feet_mm']) for x in rows):.4g} | "  # type: ignore[arg-type]
            f"{max(float(x['skating']) for x in rows):.2f} | "  # type: ignore[arg-type]
            f"{sum(int(x['violations']) for x in rows)} | "  # type: ignore[call-overload]
            f"{min(dil):.3f}-{max(dil):.3f} | {frames} |"
        )
    text = "\n".join(lines) + "\n"
    print_and_append(text, RESULTS)


if __name__ == "__main__":
    main()
