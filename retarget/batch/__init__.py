"""Whole mocap libraries: every clip of a folder onto one robot, in parallel and resumably.

``run_batch(library, out, options, jobs=2)`` converts each clip below ``library`` with the
single-clip pipeline in worker processes (or on a Ray cluster with ``engine="ray"``), skips clips
whose outputs are up to date, isolates failures, and writes ``out/batch.json`` and
``out/batch.csv``.

Modules: ``discovery`` (clips and their readers), ``fingerprint`` (resume hashes), ``worker`` (one
clip in a worker), ``local`` / ``ray_engine`` (engines), ``outcome`` and ``summary`` (rows, table,
files), ``runner`` (``run_batch``).
"""

from retarget.batch.discovery import (
    CLIP_READERS,
    ClipReader,
    LibraryClip,
    find_clips,
    read_bvh_motion,
    register_reader,
)
from retarget.batch.fingerprint import Fingerprint, is_up_to_date
from retarget.batch.outcome import ClipOutcome
from retarget.batch.runner import ENGINES, default_jobs, plan, prepare, run_batch, write_summary
from retarget.batch.summary import BatchSummary, format_table
from retarget.batch.worker import ClipTask, convert_clip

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
