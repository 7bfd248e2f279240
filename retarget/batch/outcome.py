"""One row of a batch: what happened to a clip, with the figures of its report."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

Status = Literal["ok", "skipped", "failed", "interrupted"]
#: Statuses that count as success (``skipped``: outputs already up to date).
SUCCESS: tuple[str, ...] = ("ok", "skipped")


@dataclass(frozen=True)
class ClipOutcome:
    """What a batch did with one clip (one row of ``batch.json`` / ``batch.csv``).

    Figures are ``None`` when the clip has no report (failed or interrupted).

    Attributes:
        clip: the clip's path relative to the library root (forward slashes).
        status: ``ok`` (converted), ``skipped`` (outputs up to date), ``failed``, ``interrupted``.
        frames_in: source frames retargeted.
        frames_out: output rows on the control grid.
        duration_in: source duration [s].
        duration_out: output duration [s].
        time_dilation: ``duration_out / duration_in`` [-].
        feet_error_max: largest level-1 (feet) position error [m].
        soft_error_max: largest level-2 position error (hands, pelvis) [m].
        limit_violations: joint position plus velocity limit violations (must be 0).
        level1_fallbacks: steps where level 1 was infeasible and fell back to a slack.
        foot_skating_mean: mean horizontal foot speed while on the ground [mm/s].
        ground_penetration: deepest sole point below the ground [m].
        seconds: wall time spent on the clip (load, retarget, write) [s]; for a skipped clip the
            time of the run that made its outputs.
        error: the one-line error of a failed clip ("" otherwise).
    """

    clip: str
    status: Status
    frames_in: int | None = None
    frames_out: int | None = None
    duration_in: float | None = None
    duration_out: float | None = None
    time_dilation: float | None = None
    feet_error_max: float | None = None
    soft_error_max: float | None = None
    limit_violations: int | None = None
    level1_fallbacks: int | None = None
    foot_skating_mean: float | None = None
    ground_penetration: float | None = None
    seconds: float | None = None
    error: str = ""

    @property
    def succeeded(self) -> bool:
        """Converted now or already up to date."""
        return self.status in SUCCESS

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON-ready)."""
        return asdict(self)

    @classmethod
    def from_report(
        cls, clip: str, status: Status, report: dict[str, Any], seconds: float | None
    ) -> ClipOutcome:
        """The row of a clip whose run wrote ``report`` (``retarget.pipeline.build_report``).

        A run that missed a hard task (``report["hard_tasks"]["met"]`` false) is ``failed``, with
        its figures and what failed where as its error.
        """
        quality = report.get("quality", {})
        errors = quality.get("task_errors", {})
        hard_tasks = report.get("hard_tasks") or {}
        missed = not hard_tasks.get("met", True)  # a hard task that failed fails the clip
        return cls(
            clip=clip,
            status="failed" if missed else status,
            frames_in=_int(report.get("frames_in")),
            frames_out=_int(report.get("frames_out")),
            duration_in=_float(report.get("duration_in")),
            duration_out=_float(report.get("duration_out")),
            time_dilation=_float(report.get("time_dilation")),
            feet_error_max=_worst_position_error(errors, level=1),
            soft_error_max=_worst_position_error(errors, level=2),
            limit_violations=_int(quality.get("limit_violations")),
            level1_fallbacks=_int(report.get("level1_fallback_steps")),
            foot_skating_mean=_float(quality.get("foot_skating_mean")),
            ground_penetration=_float(quality.get("ground_penetration")),
            seconds=seconds,
            error=one_line(str(hard_tasks.get("description", ""))) if missed else "",
        )

    @classmethod
    def failure(cls, clip: str, error: str, seconds: float | None = None) -> ClipOutcome:
        """The row of a clip that failed with the one-line ``error``."""
        return cls(clip=clip, status="failed", seconds=seconds, error=one_line(error))


def one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line (whitespace runs collapsed), cut to ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 1] + "…"


def _worst_position_error(errors: dict[str, Any], *, level: int) -> float | None:
    values = [
        float(stats["max"])
        for name, stats in errors.items()
        if name.endswith(".position")
        and stats.get("level") == level
        and stats.get("max") is not None
    ]
    return max(values) if values else None


def _int(value: Any) -> int | None:
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _float(value: Any) -> float | None:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None
