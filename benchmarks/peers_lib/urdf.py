"""A kinematics-only copy of a robot's URDF for the peers that load the file themselves.

mink (through MuJoCo) and placo read the URDF, not our pinocchio model. They get a temporary copy
with every ``<visual>`` and ``<collision>`` removed (no mesh is needed for kinematics, and MuJoCo
would otherwise try to load them) and with the robot's locked joints made ``fixed``, so that every
solver sees the same actuated joints as ours. The shipped ``robots/`` files are never modified.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from retarget.errors import ConfigurationError
from retarget.robot import Robot


def kinematic_urdf_text(robot: Robot) -> str:
    """The robot's URDF without geometry, its locked joints turned into fixed joints.

    Args:
        robot: a loaded robot.

    Raises:
        ConfigurationError: a joint is locked at a non-zero position (a fixed joint cannot carry it
            without rewriting its origin; no shipped robot does this).
    """
    tree = ET.parse(robot.urdf_path)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    locked = dict(robot.settings.locked_joints)
    for joint in root.iter("joint"):
        name = joint.get("name", "")
        if name not in locked:
            continue
        if abs(locked[name]) > 1e-12:
            raise ConfigurationError(
                f"{robot.urdf_path}: joint '{name}' is locked at {locked[name]} rad; the peer "
                "benchmark can only lock joints at 0"
            )
        joint.set("type", "fixed")
        for tag in ("limit", "mimic", "axis", "dynamics", "safety_controller"):
            for element in joint.findall(tag):
                joint.remove(element)
    return ET.tostring(root, encoding="unicode")


def write_kinematic_urdf(robot: Robot, directory: Path) -> Path:
    """Write :func:`kinematic_urdf_text` to ``directory/<robot>.urdf`` and return the path."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{robot.name}.urdf"
    path.write_text(kinematic_urdf_text(robot), encoding="utf-8")
    return path
