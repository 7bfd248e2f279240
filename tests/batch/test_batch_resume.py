"""Resume: up-to-date clips are skipped untouched; changed clips, options or outputs are redone."""

from __future__ import annotations

from pathlib import Path

from batch_library import GENO, RUN, WALK, truncated_copy

from retarget.batch import find_clips, is_up_to_date, plan, prepare, run_batch
from retarget.pipeline import RunOptions

OPTIONS = RunOptions(robot="g1")


def _statuses(summary) -> dict[str, str]:  # type: ignore[no-untyped-def]
    return {o.clip: o.status for o in summary.outcomes}


def _mtimes(out: Path) -> dict[str, int]:
    return {
        str(p.relative_to(out)): p.stat().st_mtime_ns
        for p in out.rglob("*")
        if p.is_file() and not p.name.startswith("batch.")
    }


def test_second_run_skips_then_redoes_exactly_what_changed(tmp_path: Path) -> None:
    library, out = tmp_path / "lib", tmp_path / "out"
    truncated_copy(RUN, library / "run.bvh", 20)
    truncated_copy(WALK, library / "sub" / "walk.bvh", 20)
    truncated_copy(GENO, library / "sub" / "geno.bvh", 2)
    first = run_batch(library, out, OPTIONS, formats=("csv",), jobs=2, progress=False)
    assert set(_statuses(first).values()) == {"ok"}
    before = _mtimes(out)

    again = run_batch(library, out, OPTIONS, formats=("csv",), jobs=2, progress=False)
    assert set(_statuses(again).values()) == {"skipped"}
    assert again.all_succeeded
    assert _mtimes(out) == before  # nothing rewritten
    # the skipped rows carry the figures of the reports that exist
    assert [o.frames_out for o in again.outcomes] == [o.frames_out for o in first.outcomes]

    truncated_copy(RUN, library / "run.bvh", 21)  # new content
    (out / "sub" / "walk.csv").unlink()  # an output lost
    third = run_batch(library, out, OPTIONS, formats=("csv",), jobs=2, progress=False)
    assert _statuses(third) == {"run.bvh": "ok", "sub/geno.bvh": "skipped", "sub/walk.bvh": "ok"}
    assert {o.clip: o.frames_in for o in third.outcomes}["run.bvh"] == 21

    report = out / "sub" / "geno.report.json"
    _, fingerprint_of = prepare(OPTIONS)
    (geno,) = [c for c in find_clips(library) if c.name == "sub/geno.bvh"]
    assert is_up_to_date(report, fingerprint_of(geno), ("csv",))
    assert is_up_to_date(report, fingerprint_of(geno), ("csv:50",))  # the default's rate
    assert not is_up_to_date(report, fingerprint_of(geno), ("csv", "mcap"))  # never written
    assert not is_up_to_date(report, fingerprint_of(geno), ("csv:all",))  # another grid

    slower, slower_fingerprint = prepare(RunOptions(robot="g1", velocity_scale=0.5))
    tasks, known = plan(find_clips(library), out, slower, ("csv",), slower_fingerprint)
    assert (len(tasks), known) == (3, {})  # other options: every clip is redone
    same, same_fingerprint = prepare(OPTIONS)
    tasks, known = plan(find_clips(library), out, same, ("csv",), same_fingerprint)
    assert (len(tasks), sorted(known)) == (0, ["run.bvh", "sub/geno.bvh", "sub/walk.bvh"])


def test_outputs_made_by_other_code_are_redone(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import retarget.batch.runner as runner

    library, out = tmp_path / "lib", tmp_path / "out"
    truncated_copy(GENO, library / "geno.bvh", 2)
    run_batch(library, out, OPTIONS, formats=("csv",), jobs=1, progress=False)
    same, same_fingerprint = prepare(OPTIONS)
    assert plan(find_clips(library), out, same, ("csv",), same_fingerprint)[0] == []
    # the same version number, but edited code: the clip is stale
    monkeypatch.setattr(runner, "code_sha256", lambda: "0" * 64)
    edited, edited_fingerprint = prepare(OPTIONS)
    assert len(plan(find_clips(library), out, edited, ("csv",), edited_fingerprint)[0]) == 1
