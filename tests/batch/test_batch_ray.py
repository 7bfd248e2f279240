"""``--engine ray``: a local Ray instance converts a few clips as ``retarget run`` does."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from batch_library import GENO, RUN, kill_own_process, truncated_copy

from retarget.batch import CLIP_READERS, ClipReader, run_batch
from retarget.pipeline import RunOptions, run_clip

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'retarget[ray]')")


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    # the Ray workers import this folder's test readers as plug-in readers would be imported
    here = str(Path(__file__).resolve().parent)
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": here}},
    )
    yield
    ray.shutdown()


def test_ray_converts_the_clips_like_retarget_run(local_ray: None, tmp_path: Path) -> None:
    library = tmp_path / "lib"
    truncated_copy(RUN, library / "run.bvh", 16)
    truncated_copy(GENO, library / "sub" / "geno.bvh", 2)
    (library / "sub" / "bad.bvh").write_text("garbage\n")
    options = RunOptions(robot="g1")
    on_ray = run_batch(
        library, tmp_path / "ray", options, formats=("csv",), engine="ray", progress=False
    )
    assert {o.clip: o.status for o in on_ray.outcomes} == {
        "run.bvh": "ok",
        "sub/bad.bvh": "failed",
        "sub/geno.bvh": "ok",
    }
    assert on_ray.engine == "ray" and ray.is_initialized()  # the caller's instance is kept
    frames = {o.clip: o.frames_in for o in on_ray.outcomes}
    for name in ("run", "sub/geno"):
        alone = run_clip(
            library / f"{name}.bvh", tmp_path / "alone", options, formats=("csv",), verbose=False
        )
        batched = (tmp_path / "ray" / f"{name}.csv").read_bytes()
        assert batched == (tmp_path / "alone" / f"{Path(name).name}.csv").read_bytes()
        assert frames[f"{name}.bvh"] == alone.report["frames_in"]
    again = run_batch(
        library, tmp_path / "ray", options, formats=("csv",), engine="ray", progress=False
    )
    assert {o.clip: o.status for o in again.outcomes}["run.bvh"] == "skipped"


def test_a_ray_worker_that_dies_fails_only_its_clip(local_ray: None, tmp_path: Path) -> None:
    library = tmp_path / "lib"
    truncated_copy(GENO, library / "geno.bvh", 2)
    (library / "killer.crash").write_text("kills its worker\n")
    readers = {**CLIP_READERS, ".crash": ClipReader("crash", kill_own_process)}
    summary = run_batch(
        library,
        tmp_path / "out",
        RunOptions(robot="g1"),
        formats=("csv",),
        engine="ray",
        readers=readers,
        progress=False,
    )
    rows = {o.clip: o for o in summary.outcomes}
    assert rows["geno.bvh"].status == "ok"
    assert rows["killer.crash"].status == "failed"
    assert rows["killer.crash"].error.startswith("Ray: WorkerCrashedError: The worker died")
