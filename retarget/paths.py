"""Where the shipped robots live: inside the installed package, or in the source tree."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def robots_dir() -> Path:
    """The folder holding ``<name>/retarget.toml`` of every shipped robot.

    An installed ``retarget`` carries ``robots/`` as its data package ``retarget._robots``; a source
    checkout (editable install, tests) uses the repository's ``robots/`` folder.
    """
    source_tree = Path(__file__).resolve().parents[1] / "robots"
    if source_tree.is_dir():
        return source_tree
    try:
        installed = Path(str(resources.files("retarget._robots")))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - broken installation
        return source_tree
    return installed
