"""Check that a URDF's links and joints form one tree, before a URDF parser sees it.

urdfdom (inside pinocchio) crashes the process on a cycle and prints multi-line noise for a missing
link; this check turns each such file into one ``RobotModelError`` naming the file and line.
"""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from retarget.errors import RobotModelError

#: Joint types a URDF may declare.
JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "fixed", "floating", "planar"})
#: Numeric attributes of a joint's sub-elements: element -> attribute -> number of values.
_NUMBERS = {
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "velocity": 1, "effort": 1},
}


@dataclass
class _Joint:
    name: str
    line: int
    kind: str = ""
    has_limit: bool = False
    parent: str | None = None
    child: str | None = None
    parent_line: int = 0
    child_line: int = 0


@dataclass
class _Structure:
    root_tag: str = ""
    root_line: int = 1
    links: dict[str, int] = field(default_factory=dict)
    joints: list[_Joint] = field(default_factory=list)
    duplicate_links: list[tuple[str, int]] = field(default_factory=list)


def _read_structure(path: Path, data: bytes) -> _Structure:
    """Links and joints that are direct children of ``<robot>``, with their lines."""
    parser = xml.parsers.expat.ParserCreate()
    found = _Structure()
    depth = 0
    in_joint = False  # inside a top-level <joint> (not a <sensor>, <gazebo>, <transmission>...)

    def start(tag: str, attributes: dict[str, str]) -> None:
        nonlocal depth, in_joint
        depth += 1
        line = parser.CurrentLineNumber
        if depth == 2:
            in_joint = tag == "joint"
        if depth == 1:
            found.root_tag, found.root_line = tag, line
        elif depth == 2 and tag == "link":
            name = attributes.get("name", "")
            if name in found.links:
                found.duplicate_links.append((name, line))
            found.links.setdefault(name, line)
        elif depth == 2 and tag == "joint":
            found.joints.append(
                _Joint(attributes.get("name", ""), line, attributes.get("type", ""))
            )
        elif depth == 3 and tag in _NUMBERS and in_joint:
            found.joints[-1].has_limit |= tag == "limit"
            _check_numbers(path, found.joints[-1].name, tag, attributes, line)
        elif depth == 3 and tag in ("parent", "child") and in_joint:
            joint = found.joints[-1]
            if tag == "parent":
                joint.parent, joint.parent_line = attributes.get("link"), line
            else:
                joint.child, joint.child_line = attributes.get("link"), line

    def end(tag: str) -> None:
        nonlocal depth
        depth -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as error:
        message = xml.parsers.expat.ErrorString(error.code)
        raise RobotModelError(
            path, f"URDF does not parse as XML: {message}", error.lineno
        ) from None
    return found


def _check_numbers(path: Path, joint: str, tag: str, attributes: dict[str, str], line: int) -> None:
    for name, count in _NUMBERS[tag].items():
        if name not in attributes:
            continue
        words = attributes[name].split()
        try:
            values = [float(w) for w in words]
        except ValueError:
            values = []
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise RobotModelError(
                path,
                f"joint '{joint}': <{tag} {name}=\"{attributes[name][:40]}\"> must be {count} "
                "finite number" + ("s" if count > 1 else ""),
                line,
            )


def _listed(names: list[str], most: int = 20) -> str:
    shown = ", ".join(sorted(names)[:most])
    return shown + (f" (and {len(names) - most} more)" if len(names) > most else "")


def check_urdf_tree(path: Path) -> None:
    """Check that the URDF at ``path`` is one tree of links joined by joints.

    Args:
        path: the URDF file.

    Raises:
        RobotModelError: the file is unreadable, not XML, not a ``<robot>``, or its joints name
            links it does not define, give a link two parents, form a cycle, or leave several roots.
    """
    try:
        data = path.read_bytes()
    except OSError as error:
        raise RobotModelError(path, f"URDF cannot be read ({error.strerror or error})") from None
    found = _read_structure(path, data)
    if found.root_tag != "robot":
        raise RobotModelError(
            path,
            f"not a URDF: the root element is <{found.root_tag}>, not <robot>",
            found.root_line,
        )
    if not found.links:
        raise RobotModelError(path, "URDF defines no <link>", found.root_line)
    if found.duplicate_links:
        name, line = found.duplicate_links[0]
        raise RobotModelError(path, f"link '{name}' is defined twice", line)
    parent_of: dict[str, _Joint] = {}
    for joint in found.joints:
        if joint.kind not in JOINT_TYPES:
            raise RobotModelError(
                path,
                f"joint '{joint.name}' has type '{joint.kind}'; expected one of "
                f"{', '.join(sorted(JOINT_TYPES))}",
                joint.line,
            )
        if joint.kind in ("revolute", "prismatic") and not joint.has_limit:
            raise RobotModelError(
                path, f"{joint.kind} joint '{joint.name}' needs a <limit> element", joint.line
            )
        for role, link, line in (
            ("parent", joint.parent, joint.parent_line),
            ("child", joint.child, joint.child_line),
        ):
            if link is None:
                raise RobotModelError(
                    path, f"joint '{joint.name}' has no <{role} link=...>", joint.line
                )
            if link not in found.links:
                raise RobotModelError(
                    path,
                    f"joint '{joint.name}' names {role} link '{link}', which is not defined; "
                    f"links: {_listed(list(found.links))}",
                    line,
                )
        assert joint.child is not None
        if joint.child in parent_of:
            first = parent_of[joint.child]
            raise RobotModelError(
                path,
                f"link '{joint.child}' has two parent joints, '{first.name}' (line {first.line}) "
                f"and '{joint.name}'; a URDF must be a tree (close loops are not supported)",
                joint.line,
            )
        parent_of[joint.child] = joint
    _check_single_root(path, found, parent_of)


def _check_single_root(path: Path, found: _Structure, parent_of: dict[str, _Joint]) -> None:
    roots = [link for link in found.links if link not in parent_of]
    children: dict[str, list[str]] = {}
    for child, joint in parent_of.items():
        assert joint.parent is not None
        children.setdefault(joint.parent, []).append(child)
    reached = set(roots)
    frontier = list(roots)
    while frontier:
        link = frontier.pop()
        for child in children.get(link, []):
            if child not in reached:
                reached.add(child)
                frontier.append(child)
    unreached = [link for link in found.links if link not in reached]
    if unreached:
        # every unreached link has a parent: walking up from one must enter a cycle
        link, seen = unreached[0], []
        while link not in seen:
            seen.append(link)
            parent = parent_of[link].parent
            assert parent is not None
            link = parent
        cycle = seen[seen.index(link) :]
        joints = [parent_of[name] for name in cycle]
        raise RobotModelError(
            path,
            f"joints {', '.join(j.name for j in joints)} form a cycle (link '{link}' is its own "
            "ancestor); a URDF must be a tree",
            min(j.line for j in joints),
        )
    if len(roots) > 1:
        raise RobotModelError(
            path,
            f"{len(roots)} root links ({_listed(roots)}): no joint attaches them to one another; "
            "a URDF must be one tree",
            found.links[roots[1]],
        )
