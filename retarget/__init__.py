"""retarget: human motion capture to admissible humanoid motion.

Time-space decoupled prioritized inverse kinematics (the step duration ``T`` is a QP variable),
run offline, frame after frame, on a floating-base pinocchio model.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("retarget")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+local"

__all__ = ["__version__"]
