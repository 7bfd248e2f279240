"""Make a URDF that pinocchio can load out of one with off-spec details that do not touch kinematics.

Real exports carry details urdfdom (inside pinocchio) rejects or mis-reads although the kinematic
tree is intact. Each is repaired in a copy of the text (the file is left alone) with a note:

* a ``<material>`` without a ``name`` (urdfdom drops every ``<visual>`` of the file): removed;
* a ``<texture>`` without a ``filename``: removed;
* a top-level ``<sensor>`` with a ``<parent joint=...>`` (a Gazebo/SDF sensor): left to pinocchio,
  which ignores sensors, with a warning (the structure check reads joints' parents only);
* a ``floating`` joint from a root link without mass or geometry (``world``): the joint and that
  link are removed, so that the robot's own root is the free flyer the IK adds;
* a ``continuous`` joint: made a revolute joint with the range ``±CONTINUOUS_RANGE`` (pinocchio
  models a continuous joint with 2 configuration variables, the IK needs 1); the loader locks the
  ones that are not on a body chain (``CleanedUrdf.continuous``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from retarget.errors import RobotModelError

#: Range given to a continuous joint made revolute [rad] (one turn each way).
CONTINUOUS_RANGE: Final = 2.0 * math.pi


@dataclass(frozen=True)
class CleanedUrdf:
    """A URDF's text with its off-spec details repaired.

    Attributes:
        text: the repaired text, or ``None`` when nothing needed repair (use the file as it is).
        notes: one line per kind of repair, saying what and how many.
        continuous: names of the joints that were continuous (now revolute).
        free_flyer_link: the root link removed with its floating joint, or ``None``.
    """

    text: str | None
    notes: tuple[str, ...]
    continuous: tuple[str, ...]
    free_flyer_link: str | None


def _is_empty_link(link: ET.Element) -> bool:
    """A link with no inertial, visual or collision element (a ``world`` placeholder)."""
    return all(link.find(tag) is None for tag in ("inertial", "visual", "collision"))


def _named(names: list[str], most: int = 4) -> str:
    shown = ", ".join(names[:most])
    return shown + (f" (and {len(names) - most} more)" if len(names) > most else "")


def read_urdf_root(path: Path) -> ET.Element:
    """The root element of the URDF at ``path`` (undecodable bytes replaced).

    Raises:
        RobotModelError: the file cannot be read or parsed.
    """
    try:
        return ET.fromstring(path.read_text(encoding="utf-8", errors="replace"))
    except (OSError, ET.ParseError) as e:
        raise RobotModelError(path, f"URDF cannot be read: {e}") from e


def remove_empty_textures(root: ET.Element) -> int:
    """Remove every ``<texture>`` without a ``filename`` below ``root`` in place; returns how many."""
    removed = 0
    for parent in root.iter():
        for texture in parent.findall("texture"):
            if not texture.get("filename"):
                parent.remove(texture)
                removed += 1
    return removed


def clean_urdf(path: Path) -> CleanedUrdf:
    """Read the URDF at ``path`` and repair its off-spec details (module docstring).

    Raises:
        RobotModelError: the file cannot be read or parsed, or a floating joint is not the root's.
    """
    root = read_urdf_root(path)
    notes: list[str] = []
    changed = False

    unnamed = 0
    for parent in root.iter():
        for material in parent.findall("material"):
            if parent is not root and "name" not in material.attrib:
                parent.remove(material)
                unnamed += 1
    if unnamed:
        changed = True
        notes.append(f"warning: ignored {unnamed} <material> without a name (visual only)")

    textures = remove_empty_textures(root)
    if textures:
        changed = True
        notes.append(f"warning: ignored {textures} empty <texture> (visual only)")

    # pinocchio ignores sensors; only the structure check had to learn that a sensor's <parent>
    # is not a joint's (retarget.robot.structure): say so for the off-spec ones only
    sensors = [
        sensor
        for sensor in root.findall("sensor")
        if sensor.find("parent") is not None and sensor.find("parent").get("joint")  # type: ignore[union-attr]
    ]
    if sensors:
        names = [s.get("name", "?") for s in sensors]
        notes.append(
            f"warning: ignored {len(sensors)} top-level <sensor> with a <parent joint=...> "
            f"({_named(names)})"
        )

    free_flyer_link = _remove_world_link(path, root, notes)
    changed |= free_flyer_link is not None

    continuous = []
    for joint in root.findall("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.set("lower", f"{-CONTINUOUS_RANGE!r}")
        limit.set("upper", f"{CONTINUOUS_RANGE!r}")
        continuous.append(joint.get("name", ""))
    if continuous:
        changed = True
        notes.append(
            f"continuous joints {_named(continuous)}: revolute within ±{CONTINUOUS_RANGE:.2f} rad"
        )
    text = ET.tostring(root, encoding="unicode") if changed else None
    return CleanedUrdf(text, tuple(notes), tuple(continuous), free_flyer_link)


def _remove_world_link(path: Path, root: ET.Element, notes: list[str]) -> str | None:
    """Remove a massless root link and the floating joint from it; its name, or ``None``."""
    floating = [j for j in root.findall("joint") if j.get("type") == "floating"]
    if not floating:
        return None
    links = {link.get("name", ""): link for link in root.findall("link")}
    children = {
        (j.find("child").get("link", "") if j.find("child") is not None else "")  # type: ignore[union-attr]
        for j in root.findall("joint")
    }
    joint = floating[0]
    parent_element = joint.find("parent")
    parent = parent_element.get("link", "") if parent_element is not None else ""
    from_parent = [
        j
        for j in root.findall("joint")
        if j.find("parent") is not None and j.find("parent").get("link") == parent  # type: ignore[union-attr]
    ]
    if (
        len(floating) > 1
        or parent in children
        or parent not in links
        or not _is_empty_link(links[parent])
        or len(from_parent) != 1
    ):
        name = joint.get("name", "?")
        raise RobotModelError(
            path,
            f"floating joint '{name}' is not the only joint from a massless root link; only such "
            "a joint (e.g. from a 'world' link) can be the robot's free flyer",
        )
    root.remove(joint)
    root.remove(links[parent])
    notes.append(
        f"the floating joint '{joint.get('name', '?')}' from link '{parent}' is the free flyer "
        "(both removed)"
    )
    return parent
