"""Failure isolation: a killed worker, a reader bug and a bad file each fail only their clip."""

from __future__ import annotations

from pathlib import Path

import pytest
from batch_library import GENO, RUN, kill_own_process, raise_internal_error, truncated_copy

from retarget.batch import CLIP_READERS, ClipReader, run_batch
from retarget.batch.local import WORKER_DIED
from retarget.pipeline import RunOptions


def test_a_worker_killed_mid_clip_fails_that_clip_and_the_rest_go_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    library = tmp_path / "lib"
    truncated_copy(RUN, library / "a_run.bvh", 20)
    truncated_copy(GENO, library / "b_geno.bvh", 2)
    truncated_copy(RUN, library / "c_run.bvh", 16)
    (library / "d_killer.crash").write_text("kills its worker\n")
    (library / "e_bug.bug").write_text("a reader bug\n")
    (library / "f_local.local").write_text("a reader workers cannot import\n")
    readers = {
        **CLIP_READERS,
        ".crash": ClipReader("crash", kill_own_process),
        ".bug": ClipReader("bug", raise_internal_error),
        ".local": ClipReader("local", lambda path, options: None),  # not picklable
    }
    summary = run_batch(
        library,
        tmp_path / "out",
        RunOptions(robot="g1"),
        formats=("csv",),
        jobs=2,
        readers=readers,
        progress=True,
    )
    rows = {o.clip: o for o in summary.outcomes}
    assert {name: row.status for name, row in rows.items()} == {
        "a_run.bvh": "ok",
        "b_geno.bvh": "ok",
        "c_run.bvh": "ok",
        "d_killer.crash": "failed",
        "e_bug.bug": "failed",
        "f_local.local": "failed",
    }
    assert rows["d_killer.crash"].error == WORKER_DIED
    assert rows["e_bug.bug"].error == "internal error ZeroDivisionError: reader bug on e_bug.bug"
    assert rows["f_local.local"].error.startswith("internal error")
    assert "lambda" in rows["f_local.local"].error
    for stem in ("a_run", "b_geno", "c_run"):
        assert (tmp_path / "out" / f"{stem}.csv").is_file()
    assert not list((tmp_path / "out").glob(".*partial*"))
    err = capsys.readouterr().err
    assert "retarget batch" in err and "6/6 clips" in err and "frame/s" in err
    # progress over frames: 20 + 2 + 16 from the BVH headers, the mean (13) for each of the others
    assert "77/77" in err
    assert "failed: d_killer.crash:" in err
