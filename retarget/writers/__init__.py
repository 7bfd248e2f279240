"""Output writers, one format each: CSV, MCAP (ROS 2 messages), rerun recording; ``OutputSet`` makes
a run's outputs appear together (or, for an interruption, not at all); ``outputs`` runs the chosen
writers side by side so one failing writer loses only its own file.

Nothing is imported here: the format modules are imported on use (``from retarget.writers.mcap
import write_mcap``), so that writing a CSV does not load rerun or mcap, and the CLI's start-up
(``retarget.writers.atomic``) does not load numpy. ``OutputSet``, ``read_csv`` and ``write_csv`` are
also reachable from this package, loaded when first asked for.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "OutputSet": "retarget.writers.atomic",
    "read_csv": "retarget.writers.csv",
    "write_csv": "retarget.writers.csv",
}

__all__ = ["OutputSet", "read_csv", "write_csv"]


def __getattr__(name: str) -> Any:
    """Load ``OutputSet``, ``read_csv`` and ``write_csv`` on first use (PEP 562)."""
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
