"""What a clip's outputs were made from, and whether they are still up to date (batch resume).

A clip's *fingerprint* is three content hashes: the clip file, the run options (plus the package
version and a hash of the package's own source files, so outputs made by other code are redone),
and the robot files (URDF and settings file) together with any user mapping file. It is
stored in the clip's report (``<stem>.report.json``, key ``"batch"``), which the pipeline publishes
atomically together with the other outputs, so a report that exists always describes outputs that
exist. A second batch run skips a clip when its report carries the same fingerprint and every
requested output file is there.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from retarget.errors import RetargetError
from retarget.writers.outputs import output_suffix, parse_format

#: Key of the fingerprint block inside a clip's report.
REPORT_KEY = "batch"
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Fingerprint:
    """Content hashes a clip's outputs depend on (hex SHA-256).

    Attributes:
        clip: the clip file's bytes.
        options: the run options' signature and the package version.
        robot: the robot's URDF and settings file, and the user mapping file if any.
    """

    clip: str
    options: str
    robot: str

    def as_dict(self) -> dict[str, str]:
        """Plain-data form, as stored in the report."""
        return asdict(self)


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as stream:
        for chunk in iter(lambda: stream.read(_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


def files_sha256(paths: Iterable[Path | None]) -> str:
    """One SHA-256 over several files' names and bytes (``None`` entries are skipped)."""
    digest = hashlib.sha256()
    for path in paths:
        if path is None:
            continue
        digest.update(Path(path).name.encode())
        digest.update(bytes.fromhex(file_sha256(path)))
    return digest.hexdigest()


@functools.cache
def code_sha256() -> str:
    """SHA-256 of the ``retarget`` package's Python sources (their paths and bytes), computed once.

    The version number alone would let a resumed batch keep outputs made by older code of the same
    version (any development install); this changes with any edit of the code.
    """
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def options_sha256(signature: dict[str, Any], version: str) -> str:
    """SHA-256 of the options' signature (``RunOptions.signature()``) and the package version."""
    text = json.dumps({"options": signature, "version": version}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def is_up_to_date(report_path: Path, fingerprint: Fingerprint, formats: Sequence[str]) -> bool:
    """Whether a clip's published outputs were made from the same inputs and are all there.

    Args:
        report_path: the clip's ``<stem>.report.json``.
        fingerprint: the fingerprint the outputs must have been made from.
        formats: output formats whose files must exist beside the report (``csv``, ``rrd:50``).

    Returns:
        True when the report exists, parses, carries ``fingerprint``, was written with every
        requested format at the requested rate (``csv`` and ``csv:all`` differ: its ``formats``)
        and every requested ``<stem>.<format>`` file exists.
    """
    report = read_report(report_path)
    made = report.get(REPORT_KEY, {}) if report is not None else {}
    if made.get("fingerprint") != fingerprint.as_dict():
        return False
    try:
        written = {parse_format(f) for f in made.get("formats", ())}
        if not all(parse_format(f) in written for f in formats):
            return False
    except (RetargetError, TypeError, AttributeError):  # a report not written by this code
        return False
    stem = report_path.name.removesuffix(".report.json")
    return all((report_path.parent / f"{stem}.{output_suffix(f)}").is_file() for f in formats)


def read_report(report_path: Path) -> dict[str, Any] | None:
    """A clip's report, or ``None`` when it is missing or not a JSON object."""
    try:
        report = json.loads(Path(report_path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return report if isinstance(report, dict) else None
