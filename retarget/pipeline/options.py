"""The options of one run (``retarget run`` and ``retarget batch``), validated once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from retarget.defaults import DEFAULT_DEVIATION_COST
from retarget.errors import ConfigurationError
from retarget.mocap.motion import ClipBound, parse_clip_bound


@dataclass(frozen=True)
class RunOptions:
    """Options of ``retarget run`` (and ``batch``), validated.

    Attributes:
        robot: shipped robot name or URDF path.
        method: ``decoupled`` or ``conventional``.
        qp_solver: QP backend.
        output_period: the output grid ``T_s`` [s]; None: the robot's control period
            (``RobotSettings.control_period``, its controller's period).
        velocity_scale: factor on every velocity limit, ``0 < s ≤ 1``.
        as_fast_as_possible: ``ε = T_s`` instead of the source frame period.
        deviation_cost: ``α/β``, the cost of leaving a soft task's path relative to slowing down.
        units, up_axis: BVH overrides (None: detected).
        mapping_file: user skeleton mapping (TOML).
        start, end: clip bounds (frame or seconds, see ``retarget.mocap.motion.parse_clip_bound``).
    """

    robot: str = "jvrc1"
    method: str = "decoupled"
    qp_solver: str = "daqp"
    output_period: float | None = None
    velocity_scale: float = 1.0
    as_fast_as_possible: bool = False
    deviation_cost: float = DEFAULT_DEVIATION_COST
    units: str | None = None
    up_axis: str | None = None
    mapping_file: Path | None = None
    start: ClipBound | int | None = None
    end: ClipBound | int | None = None

    def __post_init__(self) -> None:
        if self.output_period is not None and not (
            math.isfinite(self.output_period) and self.output_period > 0.0
        ):
            raise ConfigurationError(
                f"--output-period must be a positive number of seconds, got {self.output_period}"
            )
        if not (math.isfinite(self.velocity_scale) and 0.0 < self.velocity_scale <= 1.0):
            raise ConfigurationError(
                f"--velocity-scale must be in (0, 1], got {self.velocity_scale}"
            )
        if not (math.isfinite(self.deviation_cost) and self.deviation_cost > 0.0):
            raise ConfigurationError(f"--deviation-cost must be > 0, got {self.deviation_cost}")
        if self.method not in ("decoupled", "conventional"):
            raise ConfigurationError(
                f"--method must be decoupled or conventional, got {self.method}"
            )

    @classmethod
    def from_cli(cls, *, start: str | None, end: str | None, **options: object) -> RunOptions:
        """Build from CLI strings (clip bounds parsed here)."""
        return cls(
            start=parse_clip_bound(start) if start is not None else None,
            end=parse_clip_bound(end) if end is not None else None,
            **options,  # type: ignore[arg-type]
        )

    def signature(self) -> dict[str, object]:
        """Plain-data form, for reports and batch resume hashes."""
        return {
            k: (str(v) if isinstance(v, Path) else v if not hasattr(v, "__dict__") else repr(v))
            for k, v in self.__dict__.items()
        }
