"""retarget: human motion capture to admissible humanoid motion.

Time-space decoupled prioritized inverse kinematics (the step duration ``T`` is a QP variable),
run offline, frame after frame, on a floating-base pinocchio model.

``__version__`` is read from the installed package metadata when first asked for (importing
``importlib.metadata`` costs ~25 ms of every command's start-up).
"""

from __future__ import annotations

import functools

__all__ = ["__version__"]


@functools.cache
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("retarget")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0.0.0+local"


def __getattr__(name: str) -> str:
    """``__version__``, read on first use (PEP 562)."""
    if name == "__version__":
        return _version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
