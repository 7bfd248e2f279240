"""Whole mocap libraries: every clip of a folder onto one robot, in parallel and resumably.

``run_batch(library, out, options, jobs=2)`` converts each clip below ``library`` with the
single-clip pipeline in worker processes (or on a Ray cluster with ``engine="ray"``), skips clips
whose outputs are up to date, isolates failures, and writes ``out/batch.json`` and
``out/batch.csv``.

Modules: ``discovery`` (clips and their readers), ``fingerprint`` (resume hashes), ``worker`` (one
clip in a worker), ``local`` / ``ray_engine`` (engines), ``outcome`` and ``summary`` (rows, table,
files), ``runner`` (``run_batch``).
"""

from __future__ import annotations

import importlib
from typing import Any

#: Where each public name lives; loaded on first use (PEP 562), so that the command line can start
#: the workers' fork server (``retarget.batch.local``) before the pipeline is imported here.
_LAZY = {
    "CLIP_READERS": "retarget.batch.discovery",
    "ClipReader": "retarget.batch.discovery",
    "LibraryClip": "retarget.batch.discovery",
    "find_clips": "retarget.batch.discovery",
    "read_bvh_motion": "retarget.batch.discovery",
    "register_reader": "retarget.batch.discovery",
    "Fingerprint": "retarget.batch.fingerprint",
    "is_up_to_date": "retarget.batch.fingerprint",
    "ClipOutcome": "retarget.batch.outcome",
    "ENGINES": "retarget.batch.runner",
    "default_jobs": "retarget.batch.runner",
    "plan": "retarget.batch.runner",
    "prepare": "retarget.batch.runner",
    "run_batch": "retarget.batch.runner",
    "write_summary": "retarget.batch.runner",
    "BatchSummary": "retarget.batch.summary",
    "format_table": "retarget.batch.summary",
    "ClipTask": "retarget.batch.worker",
    "convert_clip": "retarget.batch.worker",
}


def __getattr__(name: str) -> Any:
    """Load a public name of the package on first use."""
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CLIP_READERS",
    "ENGINES",
    "BatchSummary",
    "ClipOutcome",
    "ClipReader",
    "ClipTask",
    "Fingerprint",
    "LibraryClip",
    "convert_clip",
    "default_jobs",
    "find_clips",
    "format_table",
    "is_up_to_date",
    "plan",
    "prepare",
    "read_bvh_motion",
    "register_reader",
    "run_batch",
    "write_summary",
]
