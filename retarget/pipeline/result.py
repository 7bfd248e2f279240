"""What one retargeting produced, in memory (before any file is written)."""

from __future__ import annotations

from dataclasses import dataclass, field

from retarget.body import BodyTargets
from retarget.pipeline.hard_tasks import HardTaskCheck
from retarget.pipeline.report import Report, format_summary
from retarget.quality import PoseMeasure, QualityMetrics
from retarget.quality.capsule_check import CapsuleContacts
from retarget.trajectory import Trajectory


@dataclass
class RetargetResult:
    """Everything one retargeting produced (in memory).

    Attributes:
        trajectory: the robot's motion on the output grid.
        targets: the body targets it followed.
        quality: its SPEC §5 figures.
        hard_tasks: whether it met its hard tasks on every frame (else: a failed run).
        report: the SPEC §4 report (JSON document).
        timings: stage name -> wall time [s].
        pose: its pose fidelity against the performer (SPEC §5), or why it was not measured.
        self_collision: the capsule check of every output row (None: not checked).
    """

    trajectory: Trajectory
    targets: BodyTargets
    quality: QualityMetrics
    hard_tasks: HardTaskCheck
    report: Report
    timings: dict[str, float] = field(default_factory=dict)
    pose: PoseMeasure | str | None = None
    self_collision: CapsuleContacts | None = None

    @property
    def summary(self) -> str:
        """The one-paragraph summary printed at the end of ``retarget run``."""
        return format_summary(self.report)
