"""A batch over a small library: rows, mirrored outputs equal to ``retarget run``'s, the files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from batch_library import make_library

from retarget.batch import BatchSummary, ClipOutcome, run_batch
from retarget.pipeline import RunOptions, run_clip

OPTIONS = RunOptions(robot="g1")
GOOD = ("bandai/deep/walk.bvh", "bandai/run.bvh", "cmu_131.bvh")
BROKEN = "broken/not_a_clip.bvh"


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return make_library(tmp_path_factory.mktemp("library"))


@pytest.fixture(scope="module")
def batch(library: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> BatchSummary:
    root = library[BROKEN].parents[1]
    out = tmp_path_factory.mktemp("out")
    return run_batch(root, out, OPTIONS, formats=("csv",), jobs=2, progress=False)


def _rows(summary: BatchSummary) -> dict[str, ClipOutcome]:
    return {o.clip: o for o in summary.outcomes}


def test_every_clip_has_a_row_and_only_the_broken_one_failed(batch: BatchSummary) -> None:
    rows = _rows(batch)
    assert sorted(rows) == sorted([*GOOD, BROKEN])
    assert [rows[name].status for name in GOOD] == ["ok", "ok", "ok"]
    assert rows[BROKEN].status == "failed"
    assert "not_a_clip.bvh:" in rows[BROKEN].error and "\n" not in rows[BROKEN].error
    assert not batch.all_succeeded
    assert batch.counts == {"ok": 3, "failed": 1}
    assert batch.frames_converted == 3 * 24
    for name in GOOD:
        assert rows[name].frames_in == 24
        assert rows[name].limit_violations == 0
        dilation = rows[name].time_dilation
        assert dilation is not None and dilation >= 1.0 - 1e-9


def test_outputs_mirror_the_library_and_equal_what_run_writes(
    batch: BatchSummary, library: dict[str, Path], tmp_path: Path
) -> None:
    for name in GOOD:
        mirrored = batch.output_dir / Path(name).parent
        stem = Path(name).stem
        assert sorted(p.name for p in mirrored.glob(f"{stem}.*")) == [
            f"{stem}.csv",
            f"{stem}.report.json",
        ]
        alone = run_clip(library[name], tmp_path / stem, OPTIONS, formats=("csv",), verbose=False)
        assert (mirrored / f"{stem}.csv").read_bytes() == (
            tmp_path / stem / f"{stem}.csv"
        ).read_bytes()
        report = json.loads((mirrored / f"{stem}.report.json").read_text())
        assert report["frames_out"] == alone.report["frames_out"]
        assert set(report["batch"]["fingerprint"]) == {"clip", "options", "robot"}
    assert not (batch.output_dir / "broken").exists() or not any(
        (batch.output_dir / "broken").iterdir()
    )


def test_batch_json_and_csv_have_one_row_per_clip_with_the_report_figures(
    batch: BatchSummary,
) -> None:
    data = json.loads((batch.output_dir / "batch.json").read_text())
    assert data["counts"] == {"ok": 3, "failed": 1}
    assert data["robot"] == "g1" and data["formats"] == ["csv"] and data["jobs"] == 2
    assert [row["clip"] for row in data["clips"]] == [o.clip for o in batch.outcomes]
    with (batch.output_dir / "batch.csv").open(newline="") as stream:
        table = list(csv.DictReader(stream))
    assert [row["clip"] for row in table] == [o.clip for o in batch.outcomes]
    for row in table:
        if row["status"] != "ok":
            assert row["frames_in"] == "" and row["error"]
            continue
        stem = Path(row["clip"])
        report = json.loads(
            (batch.output_dir / stem.parent / f"{stem.stem}.report.json").read_text()
        )
        assert int(row["frames_in"]) == report["frames_in"]
        assert int(row["frames_out"]) == report["frames_out"]
        assert float(row["duration_out"]) == pytest.approx(report["duration_out"], rel=1e-12)
        assert float(row["time_dilation"]) == pytest.approx(report["time_dilation"], rel=1e-12)
        assert int(row["limit_violations"]) == report["quality"]["limit_violations"]
        assert float(row["foot_skating_mean"]) == pytest.approx(
            report["quality"]["foot_skating_mean"], rel=1e-12
        )
        feet = max(
            s["max"]
            for n, s in report["quality"]["task_errors"].items()
            if s["level"] == 1 and n.endswith(".position")
        )
        assert float(row["feet_error_max"]) == pytest.approx(feet, rel=1e-12)
        assert float(row["seconds"]) > 0.0


def test_summary_text_is_a_table_with_totals(batch: BatchSummary) -> None:
    lines = batch.text.splitlines()
    assert lines[0].split()[:3] == ["clip", "status", "frames"]
    assert len(lines) == 2 + 4 + 1
    assert lines[-1].startswith("4 clips: 3 ok, 1 failed in ")
    assert "frames/s" in lines[-1] and "batch.csv" in lines[-1]


def test_a_clip_over_the_time_limit_fails_alone_and_writes_nothing(tmp_path: Path) -> None:
    from batch_library import GENO, LAFAN, truncated_copy

    library, out = tmp_path / "lib", tmp_path / "out"
    truncated_copy(LAFAN, library / "long.bvh", 3000)  # ~1 s of solving, far over the limit
    truncated_copy(GENO, library / "short.bvh", 2)  # 1 IK step: done before any check
    summary = run_batch(
        library, out, RunOptions(robot="jvrc1"), formats=("csv",), jobs=1, timeout=0.2
    )
    outcomes = {o.clip: o for o in summary.outcomes}
    assert outcomes["short.bvh"].status == "ok"
    long = outcomes["long.bvh"]
    assert long.status == "failed"
    assert "timed out after 0.2 s" in (long.error or "") and "--timeout" in (long.error or "")
    assert not list(out.glob("long*"))  # no output, no partial file
    assert (out / "short.csv").is_file()
