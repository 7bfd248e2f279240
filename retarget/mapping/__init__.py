"""Performer -> robot: calibration (scales, orientation offsets), foot contacts, task targets."""

from retarget.mapping.calibration import Calibration, calibrate
from retarget.mapping.contacts import ContactSettings, detect_foot_contacts
from retarget.mapping.targets import MappingSettings, compute_targets

__all__ = [
    "Calibration",
    "ContactSettings",
    "MappingSettings",
    "calibrate",
    "compute_targets",
    "detect_foot_contacts",
]
