"""Results of the peer benchmark: ``peers.json``, the markdown section ``peers.md``, ``peers.png``.

Every number in the markdown comes from the rows; nothing is typed by hand. Where a peer does better
than our default method (``decoupled``) on a figure, the section lists it.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import math
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final, Protocol

import numpy as np

from peers_lib.metrics import FIDELITY_KEYS, BenchmarkRow

#: Packages whose versions the section states.
PACKAGES: Final = (
    "retarget",
    "numpy",
    "pin",
    "qpsolvers",
    "daqp",
    "pin-pink",
    "mink",
    "mujoco",
    "placo",
)
#: Figures compared between a peer and ours: attribute, label, True if higher is better.
FIGURES: Final = (
    ("frames_per_second", "frames/s", True),
    ("position_violations", "position violations", False),
    ("velocity_violations", "velocity violations", False),
    ("feet_error_max_m", "feet error max", False),
    ("hands_error_mean_m", "hands error mean", False),
    ("pelvis_error_mean_m", "pelvis error mean", False),
    ("skate_mean_mm_s", "foot skating", False),
)
REFERENCE_METHOD: Final = "decoupled"


class Clip(Protocol):
    """What the report needs of a clip."""

    @property
    def label(self) -> str: ...

    def describe(self) -> str: ...


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def write_json(rows: Sequence[BenchmarkRow], path: Path) -> Path:
    """``peers.json``: a list of objects with exactly the issue's keys."""
    data = [{k: _jsonable(v) for k, v in row.as_json().items()} for row in rows]
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path


def versions() -> dict[str, str]:
    """Installed version of each of ``PACKAGES`` ("not installed" when missing)."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> str:
    """CPU model, core count, OS and Python."""
    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    import os

    return (
        f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def _mm(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value * 1e3:.3g}"


def _table(rows: Sequence[BenchmarkRow]) -> list[str]:
    lines = [
        "| robot | clip | method | frames | frames/s | position violations | velocity violations "
        "| feet error max [mm] | hands error mean [mm] | pelvis error mean [mm] "
        "| foot skating [mm/s] | time dilation |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.robot} | {r.clip} | {r.method} | {r.frames} | {r.frames_per_second:,.0f} "
            f"| {r.position_violations} | {r.velocity_violations} | {_mm(r.feet_error_max_m)} "
            f"| {_mm(r.hands_error_mean_m)} | {_mm(r.pelvis_error_mean_m)} "
            f"| {r.skate_mean_mm_s:.3g} | {r.time_dilation:.3f} |"
        )
    return lines


def _format(attribute: str, value: float) -> str:
    if attribute.endswith("_m"):
        return f"{_mm(value)} mm"
    if attribute == "frames_per_second":
        return f"{value:,.0f}"
    if attribute == "skate_mean_mm_s":
        return f"{value:.3g} mm/s"
    return f"{value:g}"


def peer_wins(rows: Sequence[BenchmarkRow], reference: str = REFERENCE_METHOD) -> list[str]:
    """One line per (robot, clip, figure) where a peer does better than ``reference``.

    Errors count as better when lower by more than 1 % (and 1 µm); speeds when higher by more than
    1 %; violation counts when lower.
    """
    lines = []
    cases = sorted({(r.robot, r.clip) for r in rows})
    for robot, clip in cases:
        here = {r.method: r for r in rows if r.robot == robot and r.clip == clip}
        if reference not in here:
            continue
        ours = here[reference]
        for attribute, label, higher in FIGURES:
            mine = float(getattr(ours, attribute))
            for method, row in here.items():
                if method in ("decoupled", "conventional"):
                    continue
                theirs = float(getattr(row, attribute))
                if not (math.isfinite(theirs) and math.isfinite(mine)):
                    continue
                if higher:
                    better = theirs > 1.01 * mine
                elif attribute.endswith("_violations"):
                    better = theirs < mine
                else:
                    better = theirs < 0.99 * mine and mine - theirs > 1e-6
                if better:
                    failures = int(row.extras.get("qp_failures", 0))
                    caveat = f" (that run had {failures} QP failures)" if failures else ""
                    lines.append(
                        f"- {robot} / {clip}: **{method}** beats {reference} on {label}: "
                        f"{_format(attribute, theirs)} vs {_format(attribute, mine)}{caveat}"
                    )
    return lines


def _medians(rows: Sequence[BenchmarkRow]) -> list[str]:
    methods = list(dict.fromkeys(r.method for r in rows))
    lines = [
        "| method | runs | median frames/s | total position / velocity violations "
        "| median feet error max [mm] | median hands error mean [mm] "
        "| median pelvis error mean [mm] | median foot skating [mm/s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method in methods:
        mine = [r for r in rows if r.method == method]

        def median(attribute: str, group: list[BenchmarkRow] = mine) -> float:
            return float(np.median([float(getattr(r, attribute)) for r in group]))

        lines.append(
            f"| {method} | {len(mine)} | {median('frames_per_second'):,.0f} "
            f"| {sum(r.position_violations for r in mine)} / "
            f"{sum(r.velocity_violations for r in mine)} | {_mm(median('feet_error_max_m'))} "
            f"| {_mm(median('hands_error_mean_m'))} | {_mm(median('pelvis_error_mean_m'))} "
            f"| {median('skate_mean_mm_s'):.3g} |"
        )
    return lines


def _extras(rows: Sequence[BenchmarkRow]) -> list[str]:
    lines = []
    for r in rows:
        if "velocity_violations_at_clip_rate" in r.extras:
            lines.append(
                f"- {r.robot} / {r.clip} / {r.method}: "
                f"{int(r.extras['velocity_violations_at_clip_rate'])} velocity violations with the "
                f"output resampled at the clip's frame rate (worst speed/limit "
                f"{r.extras['worst_velocity_ratio_at_clip_rate']:.3f}; on the grid "
                f"{r.extras['worst_velocity_ratio']:.3f}); level-1 fallback steps "
                f"{int(r.extras['level1_fallback_steps'])}"
            )
        elif "qp_failures" in r.extras:
            lines.append(
                f"- {r.robot} / {r.clip} / {r.method}: {int(r.extras['qp_failures'])} QP failures, "
                f"worst speed/limit {r.extras['worst_velocity_ratio']:.3f}"
            )
    return lines


def _fidelity_table(rows: Sequence[BenchmarkRow]) -> list[str]:
    """Pose fidelity and self-collision per run, where they were measured."""
    measured = [r for r in rows if all(key in r.extras for key, *_ in FIDELITY_KEYS)]
    if not measured:
        return []
    lines = [
        "| robot | clip | method | " + " | ".join(label for _, label, _, _ in FIDELITY_KEYS) + " |",
        "|---|---|---|" + "---|" * len(FIDELITY_KEYS),
    ]
    for r in measured:
        cells = [f"{r.extras[key] * scale:{fmt}}" for key, _, scale, fmt in FIDELITY_KEYS]
        lines.append(f"| {r.robot} | {r.clip} | {r.method} | " + " | ".join(cells) + " |")
    return [
        "### Pose fidelity and self-collision",
        "",
        "Measured alike on every method's output (`retarget.quality.pose`, "
        "`retarget.quality.self_collision`): the angle between each robot segment (thighs, shins, "
        "upper arms, forearms, trunk) and the performer's at the same source time, every 20 ms of "
        "robot time (a peer's every frame); unlike = some limb > 45 deg or the trunk > 30 deg; root "
        "speed = the root link's fastest speed / the performer's fastest hip speed scaled by leg "
        "length; hip path = the hip centre's path / the performer's scaled path; rows in contact = "
        "share of output rows where two links' exact shapes intersect; deepest = the deepest "
        "penetration on the meshes (the deepest triangle of each inside the other's convex "
        "piece, the smaller) at each pair's deepest overlaps.",
        "",
        *lines,
        "",
    ]


def markdown(
    rows: Sequence[BenchmarkRow],
    *,
    command: str,
    clips: Sequence[Clip],
    notes: Mapping[str, str],
    when: datetime.datetime | None = None,
) -> str:
    """The ``peers.md`` section."""
    when = when or datetime.datetime.now(datetime.timezone.utc)
    v = versions()
    wins = peer_wins(rows)
    lines = [
        "## Against the peers: pink, mink, placo",
        "",
        f"Command (from the repository root, extra `bench` installed): `{command}`",
        "",
        f"Date: {when:%Y-%m-%d %H:%M} UTC. Machine: {machine()}; {notes.get('cpu', '')}.",
        "",
        "Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()) + ".",
        "",
        "Clips (a few hundred frames of each, to keep the run short): "
        + "; ".join(f"{c.label} = {c.describe()}" for c in clips)
        + ".",
        "",
        "Every method gets the same per-frame targets (`retarget.mapping.compute_targets`), the "
        "same robot limits and the same start (the standing reference under frame 0's pelvis; "
        "peers warm up on frame 0 first, as our pipeline settles). Everything is measured by "
        "`retarget.quality.evaluate_trajectory` on the output: a peer's output has one row per "
        "source frame (times = k x frame period), ours has rows on the 5 ms control grid. frames/s "
        "= source frames / IK wall time (warm-up or settling included, model building and target "
        "computation excluded), one core. Errors are position errors at each source frame's "
        "instant against that frame's target. pink and placo run 3 QP solves per frame, mink up to "
        "10 (until the error falls by less than 1 mm, as the most used retargeting tool does); "
        "each solve's velocity limit is `v_max x frame period`, so several solves per frame can "
        "exceed the limit between frames. pink and mink have no hard tasks: the feet weigh 100x "
        "the pelvis; placo's feet are hard.",
        "",
    ]
    if "skipped" in notes:
        lines += [f"**{notes['skipped']}**", ""]
    lines += _table(rows)
    lines += ["", "Medians over the robots and clips:", ""]
    lines += _medians(rows)
    lines += ["", f"### Where a peer beats `{REFERENCE_METHOD}`", ""]
    lines += wins if wins else ["No peer beats it on any figure of any run."]
    lines += ["", *_fidelity_table(rows)]
    lines += ["### Further figures", ""]
    lines += _extras(rows)
    lines += ["", "Plot: `benchmarks/results/peers.png` (speed and errors per method).", ""]
    return "\n".join(lines)


def plot(rows: Sequence[BenchmarkRow], path: Path) -> Path:
    """``peers.png``: frames/s and the three errors per method, one point per robot and clip."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(r.method for r in rows))
    panels = (
        ("frames_per_second", "frames/s (one core)", 1.0),
        ("feet_error_max_m", "feet error max [mm]", 1e3),
        ("hands_error_mean_m", "hands error mean [mm]", 1e3),
        ("pelvis_error_mean_m", "pelvis error mean [mm]", 1e3),
        ("velocity_violations", "velocity violations", 1.0),
    )
    cases = sorted({(r.robot, r.clip) for r in rows})
    markers = "osD^v<>"
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 4.2))
    for ax, (attribute, label, scale) in zip(axes, panels, strict=True):
        for j, case in enumerate(cases):
            xs, ys = [], []
            for i, method in enumerate(methods):
                for r in rows:
                    if r.method == method and (r.robot, r.clip) == case:
                        xs.append(i + 0.08 * (j - len(cases) / 2))
                        ys.append(max(float(getattr(r, attribute)) * scale, 1e-6))
            ax.scatter(xs, ys, marker=markers[j % len(markers)], label=f"{case[0]} {case[1]}")
        ax.set_xticks(range(len(methods)), methods, rotation=30)
        ax.set_yscale("log" if attribute != "velocity_violations" else "symlog")
        ax.set_title(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_results(
    rows: Sequence[BenchmarkRow],
    directory: Path,
    *,
    command: str,
    clips: Sequence[Clip],
    notes: Mapping[str, str],
) -> list[Path]:
    """Write ``peers.json``, ``peers.md`` and ``peers.png`` into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    md = directory / "peers.md"
    md.write_text(markdown(rows, command=command, clips=clips, notes=notes), encoding="utf-8")
    return [write_json(rows, directory / "peers.json"), md, plot(rows, directory / "peers.png")]
