"""Small mocap libraries for the batch tests, derived at run time from the shipped clips.

The shipped clips stay unchanged (their licences forbid modified copies); the truncated variants
live in pytest's temporary folders only. The readers here are module-level functions, so worker
processes (spawned) import them by reference like any plug-in reader.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

DATA = Path(__file__).resolve().parents[2] / "data"
RUN = DATA / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh"
WALK = DATA / "bandai_namco" / "dataset-1" / "dataset-1_walk_normal_001.bvh"
CMU = DATA / "cmu" / "bvh11_3dsmax_friendly" / "131_01.bvh"
GENO = DATA / "geno" / "Geno_stance.bvh"
LAFAN = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


def truncated_copy(source: Path, target: Path, frames: int) -> Path:
    """Write the first ``frames`` frames of the BVH ``source`` to ``target`` (folders created)."""
    lines = source.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frames:"))
    # the "Frame Time:" line follows "Frames:"; the motion data follows it
    kept = [*lines[:header], f"Frames: {frames}", lines[header + 1]]
    kept += lines[header + 2 : header + 2 + frames]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(kept) + "\n")
    return target


def make_library(root: Path, frames: int = 24) -> dict[str, Path]:
    """Three short good clips in nested folders and one broken file; clip name -> path."""
    clips = {
        "bandai/run.bvh": truncated_copy(RUN, root / "bandai" / "run.bvh", frames),
        "bandai/deep/walk.bvh": truncated_copy(WALK, root / "bandai" / "deep" / "walk.bvh", frames),
        "cmu_131.bvh": truncated_copy(CMU, root / "cmu_131.bvh", frames),
    }
    broken = root / "broken" / "not_a_clip.bvh"
    broken.parent.mkdir(parents=True, exist_ok=True)
    broken.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    clips["broken/not_a_clip.bvh"] = broken
    return clips


def kill_own_process(path: Path, options: Any) -> Any:
    """A reader that kills the worker process it runs in (as a segfault or the OOM killer would)."""
    os.kill(os.getpid(), signal.SIGKILL)
    raise AssertionError("unreachable")


def raise_internal_error(path: Path, options: Any) -> Any:
    """A reader with a bug: raises an exception that is not a ``RetargetError``."""
    raise ZeroDivisionError(f"reader bug on {path.name}")
