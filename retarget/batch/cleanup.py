"""Removing temporary output files that a dead worker left behind.

The pipeline writes each output to a hidden temporary file (``.<name>.partial-<pid>-<n><suffix>``,
see ``retarget.writers.atomic.OutputSet``) and renames it into place at the end, deleting it on an
error, Ctrl-C or ``SIGTERM``. A worker killed outright (``SIGKILL``, the out-of-memory killer, a
crash in native code, a signal while it publishes) cannot delete them; once no worker runs any more,
the coordinator does.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

from retarget.batch.worker import ClipTask

#: What ``OutputSet.path`` puts between an output's name and the writer's pid.
PARTIAL_MARK = ".partial-"


def remove_leftovers(tasks: Iterable[ClipTask]) -> list[Path]:
    """Delete the temporary output files of ``tasks``' clips (call when no worker runs).

    Args:
        tasks: the clips whose output folders to clean.

    Returns:
        The files removed.
    """
    prefixes: dict[Path, set[str]] = defaultdict(set)
    for task in tasks:
        prefixes[task.output_dir].update((f".{task.stem}", f".{task.stem}.report"))
    removed = []
    for directory, owned in prefixes.items():
        try:
            entries = list(os.scandir(directory))
        except OSError:  # never created: nothing left there
            continue
        for entry in entries:
            head, mark, _ = entry.name.partition(PARTIAL_MARK)
            if mark and head in owned and entry.is_file(follow_symlinks=False):
                path = Path(entry.path)
                try:
                    path.unlink()
                except FileNotFoundError:
                    continue
                removed.append(path)
    return removed
