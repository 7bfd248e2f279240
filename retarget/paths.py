"""Where the shipped robots live: inside the installed package, or in the source tree."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def robots_dir() -> Path:
    """The folder holding ``<name>/retarget.toml`` of every shipped robot.

    An installed ``retarget`` carries the repository's ``robots/`` as its data package
    ``retarget/_robots``; a source checkout (editable install, tests) uses ``robots/`` itself.
    """
    installed = _PACKAGE / "_robots"
    if installed.is_dir():
        return installed
    return _PACKAGE.parent / "robots"
