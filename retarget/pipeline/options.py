"""The options of one run (``retarget run`` and ``retarget batch``), validated once."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from retarget.errors import ConfigurationError
from retarget.mocap.motion import ClipBound, parse_clip_bound

#: The output formats ``retarget run`` writes (besides the report).
OUTPUT_FORMATS: tuple[str, ...] = ("csv", "mcap", "rrd")
#: Default α/β: leaving a soft task's path costs 10⁴ times more than slowing down (SPEC §1).
DEFAULT_DEVIATION_COST = 1e4


@dataclass(frozen=True)
class RunOptions:
    """Options of ``retarget run`` (and ``batch``), validated.

    Attributes:
        robot: shipped robot name or URDF path.
        method: ``decoupled`` or ``conventional``.
        qp_solver: QP backend.
        control_period: output grid ``T_s`` [s]; None: the robot's.
        velocity_scale: factor on every velocity limit, ``0 < s ≤ 1``.
        as_fast_as_possible: ``ε = T_s`` instead of the source frame period.
        deviation_cost: ``α/β`` (None: ``DEFAULT_DEVIATION_COST``).
        units, up_axis: BVH overrides (None: detected).
        mapping_file: user skeleton mapping (TOML).
        start, end: clip bounds (frame or seconds, see ``retarget.mocap.motion.parse_clip_bound``).
    """

    robot: str = "jvrc1"
    method: str = "decoupled"
    qp_solver: str = "daqp"
    control_period: float | None = None
    velocity_scale: float = 1.0
    as_fast_as_possible: bool = False
    deviation_cost: float | None = None
    units: str | None = None
    up_axis: str | None = None
    mapping_file: Path | None = None
    start: ClipBound | int | None = None
    end: ClipBound | int | None = None

    def __post_init__(self) -> None:
        if self.control_period is not None and not (
            math.isfinite(self.control_period) and self.control_period > 0.0
        ):
            raise ConfigurationError(
                f"--control-period must be a positive number of seconds, got {self.control_period}"
            )
        if not (math.isfinite(self.velocity_scale) and 0.0 < self.velocity_scale <= 1.0):
            raise ConfigurationError(
                f"--velocity-scale must be in (0, 1], got {self.velocity_scale}"
            )
        if self.deviation_cost is not None and not (
            math.isfinite(self.deviation_cost) and self.deviation_cost > 0.0
        ):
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
