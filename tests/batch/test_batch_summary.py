"""The summary of a large batch: the terminal shows failures only; the files list every clip."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from retarget.batch import BatchSummary, ClipOutcome, write_summary
from retarget.batch.summary import TABLE_ROW_LIMIT


def _library_of(count: int) -> tuple[ClipOutcome, ...]:
    report = {
        "frames_in": 100,
        "frames_out": 700,
        "duration_in": 3.3,
        "duration_out": 3.5,
        "time_dilation": 3.5 / 3.3,
        "level1_fallback_steps": 0,
        "quality": {
            "limit_violations": 0,
            "foot_skating_mean": 1.5,
            "ground_penetration": 0.0,
            "task_errors": {
                "left_foot.position": {"level": 1, "max": 2e-6},
                "left_foot.orientation": {"level": 1, "max": 9.0},  # rad: not a position
                "left_hand.position": {"level": 2, "max": 0.03},
            },
        },
    }
    rows = [ClipOutcome.from_report(f"clips/{i:03d}.bvh", "ok", report, 1.0) for i in range(count)]
    rows.append(ClipOutcome.failure("clips/bad.bvh", "clips/bad.bvh:3: broken\n  twice"))
    return tuple(rows)


def test_a_long_table_lists_only_failures_and_the_files_have_every_row(tmp_path: Path) -> None:
    outcomes = _library_of(TABLE_ROW_LIMIT + 5)
    summary = BatchSummary(outcomes, tmp_path, seconds=10.0, engine="local", jobs=2)
    lines = summary.text.splitlines()
    assert len(lines) == 2 + 1 + 1 + 1  # header, rule, the failure, the note, the totals
    assert lines[2].startswith("clips/bad.bvh") and lines[2].endswith("broken twice")
    assert lines[3].startswith(f"({TABLE_ROW_LIMIT + 5} successful clips not shown")
    assert lines[4].startswith(f"{TABLE_ROW_LIMIT + 6} clips: {TABLE_ROW_LIMIT + 5} ok, 1 failed")
    assert f"{(TABLE_ROW_LIMIT + 5) * 100 / 10.0:,.0f} frames/s" in lines[4]

    write_summary(summary)
    with (tmp_path / "batch.csv").open(newline="") as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == TABLE_ROW_LIMIT + 6
    assert float(table[0]["feet_error_max"]) == 2e-6  # the worst level-1 *position* error
    assert float(table[0]["soft_error_max"]) == 0.03
    assert table[-1]["frames_in"] == "" and table[-1]["error"] == "clips/bad.bvh:3: broken twice"
    data = json.loads((tmp_path / "batch.json").read_text())
    assert data["counts"] == {"ok": TABLE_ROW_LIMIT + 5, "failed": 1}
    assert data["all_succeeded"] is False
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
