"""The batch's result: the summary table, and ``OUT/batch.json`` + ``OUT/batch.csv``."""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from retarget.batch.outcome import ClipOutcome

#: Rows shown in the terminal table; beyond that only failures are listed (all rows are in the CSV).
TABLE_ROW_LIMIT = 40
JSON_NAME = "batch.json"
CSV_NAME = "batch.csv"


@dataclass(frozen=True)
class BatchSummary:
    """What a batch run did.

    Attributes:
        outcomes: one per clip, in library order.
        output_dir: the batch's output folder.
        seconds: wall time of the run [s].
        engine: ``local`` or ``ray``.
        jobs: worker processes (local engine; 0 for Ray).
        settings: run options, formats and robot, as written to ``batch.json``.
    """

    outcomes: tuple[ClipOutcome, ...]
    output_dir: Path
    seconds: float
    engine: str
    jobs: int
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def all_succeeded(self) -> bool:
        """Every clip was converted or already up to date."""
        return all(outcome.succeeded for outcome in self.outcomes)

    @property
    def counts(self) -> dict[str, int]:
        """Status -> number of clips."""
        return dict(Counter(outcome.status for outcome in self.outcomes))

    @property
    def frames_converted(self) -> int:
        """Source frames retargeted by this run (``ok`` clips only)."""
        return sum(o.frames_in or 0 for o in self.outcomes if o.status == "ok")

    @property
    def frames_per_second(self) -> float | None:
        """Throughput of this run: source frames retargeted per wall-clock second."""
        if self.seconds <= 0 or not self.frames_converted:
            return None
        return self.frames_converted / self.seconds

    @property
    def text(self) -> str:
        """The table printed at the end of ``retarget batch``, then one line of totals."""
        rows = list(self.outcomes)
        note = ""
        if len(rows) > TABLE_ROW_LIMIT:
            rows = [o for o in rows if not o.succeeded]
            note = (
                f"({len(self.outcomes) - len(rows)} successful clips not shown; every clip is in "
                f"{self.output_dir / CSV_NAME})\n"
            )
        return (format_table(rows) + "\n" if rows else "") + note + self.totals_line()

    def totals_line(self) -> str:
        """``12 clips: 10 ok, 1 skipped, 1 failed in 42.0 s (2 jobs), 812 frames/s.``"""
        order = ("ok", "skipped", "failed", "interrupted")
        counts = self.counts
        parts = ", ".join(f"{counts[s]} {s}" for s in order if counts.get(s))
        fps = self.frames_per_second
        workers = f"{self.jobs} jobs" if self.engine == "local" else "ray"
        return (
            f"{len(self.outcomes)} clips: {parts or 'none'} in {self.seconds:.1f} s ({workers})"
            + (f", {fps:,.0f} frames/s" if fps else "")
            + f". Results: {self.output_dir / JSON_NAME}, {self.output_dir / CSV_NAME}."
        )

    def as_dict(self) -> dict[str, Any]:
        """The content of ``batch.json``."""
        return {
            "output_dir": str(self.output_dir),
            "engine": self.engine,
            "jobs": self.jobs,
            "seconds": self.seconds,
            "counts": self.counts,
            "all_succeeded": self.all_succeeded,
            "frames_converted": self.frames_converted,
            "frames_per_second": self.frames_per_second,
            **self.settings,
            "clips": [o.as_dict() for o in self.outcomes],
        }

    def write(self, json_path: Path, csv_path: Path) -> None:
        """Write ``batch.json`` and ``batch.csv`` (one row per clip) to the given paths."""
        json_path.write_text(json.dumps(_finite(self.as_dict()), indent=2) + "\n")
        names = [f.name for f in fields(ClipOutcome)]
        with csv_path.open("w", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=names)
            writer.writeheader()
            for outcome in self.outcomes:
                writer.writerow({k: _cell(v) for k, v in outcome.as_dict().items()})


_COLUMNS: tuple[tuple[str, str, Callable[[ClipOutcome], Any], str], ...] = (
    # header, unit, value, format
    ("clip", "", lambda o: o.clip, "s"),
    ("status", "", lambda o: o.status, "s"),
    ("frames", "", lambda o: o.frames_in, "d"),
    ("in", "s", lambda o: o.duration_in, ".2f"),
    ("out", "s", lambda o: o.duration_out, ".2f"),
    ("dilation", "", lambda o: o.time_dilation, ".3f"),
    ("feet err", "mm", lambda o: _scaled(o.feet_error_max, 1e3), ".3g"),
    ("soft err", "mm", lambda o: _scaled(o.soft_error_max, 1e3), ".3g"),
    ("violations", "", lambda o: o.limit_violations, "d"),
    ("skating", "mm/s", lambda o: o.foot_skating_mean, ".1f"),
    ("time", "s", lambda o: o.seconds, ".1f"),
    ("error", "", lambda o: o.error, "s"),
)


def format_table(outcomes: list[ClipOutcome]) -> str:
    """A fixed-width text table of the outcomes (missing figures shown as ``-``)."""
    header = [f"{name} [{unit}]" if unit else name for name, unit, _, _ in _COLUMNS]
    body = [[_text(value(o), spec) for _, _, value, spec in _COLUMNS] for o in outcomes]
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    numeric = [spec not in ("s",) for _, _, _, spec in _COLUMNS]

    def line(cells: list[str]) -> str:
        padded = [
            c.rjust(w) if num else c.ljust(w)
            for c, w, num in zip(cells, widths, numeric, strict=True)
        ]
        return "  ".join(padded).rstrip()

    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, body)])


def _text(value: Any, spec: str) -> str:
    if value is None or value == "":
        return "-" if spec != "s" or value is None else ""
    return format(value, spec)


def _scaled(value: float | None, factor: float) -> float | None:
    return None if value is None else value * factor


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return value


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
