"""Performer -> robot: calibration (scales, orientation offsets), foot contacts, task targets.

The targets are computed by body part — ``legs`` (legs and feet), ``trunk`` (hip centre, pelvis,
torso, head), ``arms`` (arms and hands) — on the robot's rest frames (``rest``), with the
settings of ``settings``, and assembled into ``BodyTargets`` by ``targets``.
"""

from retarget.mapping.calibration import Calibration, calibrate
from retarget.mapping.contacts import ContactSettings, detect_foot_contacts
from retarget.mapping.settings import MappingSettings
from retarget.mapping.targets import compute_targets

__all__ = [
    "Calibration",
    "ContactSettings",
    "MappingSettings",
    "calibrate",
    "compute_targets",
    "detect_foot_contacts",
]
