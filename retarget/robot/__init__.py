"""Robots: settings files, loading, frame detection, body dimensions.

``load_robot("jvrc1")`` (a shipped robot) or ``load_robot("path/to/robot.urdf")`` (any URDF, with
the ``retarget.toml`` beside it if there is one, else detection) gives a :class:`Robot`;
:func:`body_dimensions` measures it for calibration.
"""

from retarget.robot.describe import describe_robot, list_robots
from retarget.robot.detection import Detection, detect_frames
from retarget.robot.geometry import Sole, measure_sole
from retarget.robot.loading import (
    DEFAULT_ROBOT,
    ROBOTS_DIR,
    Robot,
    body_dimensions,
    load_robot,
    shipped_robots,
)
from retarget.robot.settings import SETTINGS_FILE_NAME, RobotSettings, parse_settings

__all__ = [
    "DEFAULT_ROBOT",
    "ROBOTS_DIR",
    "SETTINGS_FILE_NAME",
    "Detection",
    "Robot",
    "RobotSettings",
    "Sole",
    "body_dimensions",
    "describe_robot",
    "detect_frames",
    "list_robots",
    "load_robot",
    "measure_sole",
    "parse_settings",
    "shipped_robots",
]
