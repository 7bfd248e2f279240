"""The ``RetargetError`` tree.

Every error a user can cause (a bad file, a bad option, an unknown frame) is a ``RetargetError``.
The CLI prints ``str(error)`` on one line and exits with status 2; nothing else is caught there, so
a bug still shows its traceback.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class RetargetError(Exception):
    """Base of every error caused by the user's input; the message is one line that says what to do."""


class InputFileError(RetargetError):
    """A file the user gave is missing, unreadable or malformed.

    Args:
        path: the file.
        message: what is wrong (and, where it helps, what to do).
        line: 1-based line number in the file, when known.
    """

    def __init__(self, path: str | Path, message: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.line = line
        self.message = message
        where = f"{self.path}" if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")


class BVHError(InputFileError):
    """A BVH file that cannot be read."""


class MappingFileError(InputFileError):
    """A user skeleton mapping file (TOML) that cannot be used."""


class SkeletonConventionError(RetargetError):
    """A skeleton whose joint names match no known convention and no mapping file was given."""


class RobotModelError(InputFileError):
    """A URDF or robot settings file that cannot be used."""


class UnknownRobotError(RetargetError):
    """A robot name that is neither a shipped robot nor a path to a URDF."""


class UnknownNameError(RetargetError):
    """A frame or joint name that the model does not have; the message lists the ones it has."""

    def __init__(self, kind: str, name: str, available: Iterable[str], where: str = "") -> None:
        self.kind = kind
        self.name = name
        self.available = sorted(available)
        place = f" in {where}" if where else ""
        listed = ", ".join(self.available)
        super().__init__(f"unknown {kind} '{name}'{place}; available {kind}s: {listed}")


class ConfigurationError(RetargetError):
    """An option or parameter value that is out of range or inconsistent (e.g. ``T_s <= 0``)."""


class SolverError(RetargetError):
    """A QP backend that is unknown or not installed, or that failed in a way the solver cannot absorb."""


class OutputError(RetargetError):
    """An output location that cannot be written."""
