"""Skeleton naming conventions: which BVH joint is which semantic body.

A convention is recognised from joint names alone. Names may carry a common prefix
(``mixamorig:Hips``, ``Character1_Hips``): it is stripped before matching. A user mapping file
(TOML) overrides any entry, or provides all of them for a skeleton no convention matches::

    # retarget skeleton mapping: semantic name = "joint name in the BVH"
    [joints]
    pelvis = "Hips"
    left_hip = "LeftUpLeg"
    ...

The semantic names are the task bodies of ``retarget.body`` (pelvis, feet, hands, torso, head), the
calibration landmarks (hips, shoulders) and the extra points calibration and contacts need: toes
(the foot's heading) and elbows (the forearm's direction).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from retarget import body
from retarget.errors import MappingFileError, SkeletonConventionError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

LEFT_TOE: Final = "left_toe"
RIGHT_TOE: Final = "right_toe"
LEFT_ELBOW: Final = "left_elbow"
RIGHT_ELBOW: Final = "right_elbow"

#: Every semantic name a skeleton must map (all required).
SEMANTIC_JOINTS: Final = (
    body.PELVIS,
    body.LEFT_HIP,
    body.RIGHT_HIP,
    body.LEFT_FOOT,
    body.RIGHT_FOOT,
    LEFT_TOE,
    RIGHT_TOE,
    body.TORSO,
    body.HEAD,
    body.LEFT_SHOULDER,
    body.RIGHT_SHOULDER,
    LEFT_ELBOW,
    RIGHT_ELBOW,
    body.LEFT_HAND,
    body.RIGHT_HAND,
)

USER_CONVENTION: Final = "user"


@dataclass(frozen=True)
class Convention:
    """A named skeleton convention.

    Attributes:
        name: convention name ("lafan1", "cmu_3dsmax", ...).
        signature: joint names that must all be present for the convention to be recognised.
        joints: semantic name -> candidate joint names, the first present one is used.
    """

    name: str
    signature: frozenset[str]
    joints: dict[str, tuple[str, ...]]


def _sided(
    pelvis: str,
    torso: Sequence[str],
    head: str,
    left: dict[str, str],
    right_of: dict[str, str] | None = None,
) -> dict[str, tuple[str, ...]]:
    """Build a convention table from the left-side names and a left -> right renaming rule."""
    table: dict[str, tuple[str, ...]] = {
        body.PELVIS: (pelvis,),
        body.TORSO: tuple(torso),
        body.HEAD: (head,),
    }
    for key, name in left.items():
        table[f"left_{key}"] = (name,)
        right = name.replace("Left", "Right", 1) if right_of is None else right_of[name]
        table[f"right_{key}"] = (right,)
    return table


_LAFAN1_LEFT = {
    "hip": "LeftUpLeg",
    "foot": "LeftFoot",
    "toe": "LeftToe",
    "shoulder": "LeftArm",
    "elbow": "LeftForeArm",
    "hand": "LeftHand",
}
_MB_LEFT = {**_LAFAN1_LEFT, "toe": "LeftToeBase"}
_CMU_3DSMAX_LEFT = {
    "hip": "LeftHip",
    "foot": "LeftAnkle",
    "toe": "LeftToe",
    "shoulder": "LeftShoulder",
    "elbow": "LeftElbow",
    "hand": "LeftWrist",
}
_BANDAI_LEFT = {
    "hip": "UpperLeg_L",
    "foot": "Foot_L",
    "toe": "Toes_L",
    "shoulder": "UpperArm_L",
    "elbow": "LowerArm_L",
    "hand": "Hand_L",
}

#: Known conventions, in the order they are tried (the most specific signatures first).
CONVENTIONS: Final = (
    Convention(
        "bandai_namco",
        frozenset({"Hips", "UpperLeg_L", "Toes_L", "Chest"}),
        _sided(
            "Hips",
            ("Chest", "Spine"),
            "Head",
            _BANDAI_LEFT,
            {v: v[:-2] + "_R" for v in _BANDAI_LEFT.values()},
        ),
    ),
    Convention(
        "cmu_3dsmax",
        frozenset({"LHipJoint", "LeftHip", "LeftKnee", "LeftCollar"}),
        _sided("Hips", ("Chest2", "Chest"), "Head", _CMU_3DSMAX_LEFT),
    ),
    Convention(
        "cmu_motionbuilder",
        frozenset({"LHipJoint", "LowerBack", "LeftUpLeg", "LeftToeBase"}),
        _sided("Hips", ("Spine1", "Spine"), "Head", _MB_LEFT),
    ),
    Convention(
        "geno",
        frozenset({"Spine3", "Neck1", "LeftToeBase", "LeftHandThumb1"}),
        _sided("Hips", ("Spine3", "Spine2"), "Head", _MB_LEFT),
    ),
    Convention(
        "lafan1",
        frozenset({"Hips", "LeftUpLeg", "LeftToe", "Spine2"}),
        _sided("Hips", ("Spine2", "Spine1"), "Head", _LAFAN1_LEFT),
    ),
    Convention(
        "mixamo",
        frozenset({"Hips", "LeftUpLeg", "LeftToeBase", "LeftForeArm"}),
        _sided("Hips", ("Spine2", "Spine1", "Spine"), "Head", _MB_LEFT),
    ),
)

_PREFIX_END = re.compile(r"^(.*[:_|])")


@dataclass(frozen=True)
class SkeletonMapping:
    """The result of recognising a skeleton.

    Attributes:
        convention: convention name, or "user" when a mapping file was given.
        body_joints: semantic name -> joint name (as written in the file, prefix included).
        prefix: common joint-name prefix that was stripped for matching ("" if none).
    """

    convention: str
    body_joints: dict[str, str]
    prefix: str = ""


def common_prefix(names: Sequence[str]) -> str:
    """Prefix shared by every name, cut after its last ``:``, ``_`` or ``|`` ("" if none).

    Args:
        names: joint names.

    Returns:
        The prefix, e.g. ``"mixamorig:"`` or ``"Character1_"``.
    """
    if len(names) < 2:
        return ""
    shortest, longest = min(names), max(names)
    length = 0
    while length < len(shortest) and shortest[length] == longest[length]:
        length += 1
    match = _PREFIX_END.match(shortest[:length])
    return match.group(1) if match else ""


def _resolve(convention: Convention, names: set[str], prefix: str) -> dict[str, str] | None:
    if not convention.signature <= names:
        return None
    resolved = {}
    for semantic, candidates in convention.joints.items():
        found = next((c for c in candidates if c in names), None)
        if found is None:
            return None
        resolved[semantic] = prefix + found
    return resolved


def recognise(joint_names: Sequence[str]) -> SkeletonMapping | None:
    """Recognise a skeleton's convention from its joint names.

    Args:
        joint_names: names of the joints in the file (End Sites may be included).

    Returns:
        The mapping, or None when no convention matches.
    """
    prefix = common_prefix(joint_names)
    stripped = {n[len(prefix) :] for n in joint_names}
    for convention in CONVENTIONS:
        resolved = _resolve(convention, stripped, prefix)
        if resolved is not None:
            name = "mixamo" if prefix.lower().startswith("mixamorig") else convention.name
            return SkeletonMapping(name, resolved, prefix)
    return None


def mapping_template(joint_names: Sequence[str]) -> str:
    """A TOML mapping file to fill in for an unrecognised skeleton.

    Args:
        joint_names: names of the joints in the file.

    Returns:
        TOML text with one ``semantic = "joint"`` line per semantic name.
    """
    lines = ["# retarget skeleton mapping: semantic name = joint name in the BVH", "[joints]"]
    lines += [f'{semantic} = "<one of the joints>"' for semantic in SEMANTIC_JOINTS]
    return "\n".join(lines) + "\n"


def _key_line(text: str, key: str) -> int | None:
    pattern = re.compile(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=", re.MULTILINE)
    match = pattern.search(text)
    return None if match is None else text.count("\n", 0, match.start()) + 1


def read_mapping_file(path: Path, joint_names: Sequence[str]) -> dict[str, str]:
    """Read a user mapping file (TOML, table ``[joints]``: semantic name -> joint name).

    Args:
        path: the TOML file.
        joint_names: joints of the skeleton it applies to (checked).

    Returns:
        semantic name -> joint name, only the entries the file gives.

    Raises:
        MappingFileError: missing or malformed file, unknown semantic name or joint name.
    """
    path = Path(path)
    if not path.is_file():
        raise MappingFileError(path, "no such mapping file; check the path")
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        found = re.search(r"line (\d+)", str(error))
        line = int(found.group(1)) if found else None
        raise MappingFileError(path, f"not valid TOML ({error})", line=line) from error
    table = document.get("joints")
    if not isinstance(table, dict):
        raise MappingFileError(
            path, 'expected a [joints] table of semantic = "joint name" entries', line=1
        )
    known = set(joint_names)
    mapping: dict[str, str] = {}
    for semantic, joint in table.items():
        line = _key_line(text, semantic)
        if semantic not in SEMANTIC_JOINTS:
            raise MappingFileError(
                path,
                f"unknown semantic name '{semantic}'; use: {', '.join(SEMANTIC_JOINTS)}",
                line=line,
            )
        if not isinstance(joint, str):
            raise MappingFileError(path, f"'{semantic}' must be a joint name string", line=line)
        if joint not in known:
            raise MappingFileError(
                path,
                f"'{semantic}' names joint '{joint}', which the clip does not have; "
                f"joints: {', '.join(joint_names)}",
                line=line,
            )
        mapping[semantic] = joint
    return mapping


def map_skeleton(
    source: Path, joint_names: Sequence[str], mapping_file: Path | None = None
) -> SkeletonMapping:
    """Recognise the skeleton, then apply the user mapping file over it.

    Args:
        source: the BVH file (for error messages).
        joint_names: names of its joints (End Sites excluded).
        mapping_file: optional TOML mapping file; its entries override the recognised ones.

    Returns:
        The complete mapping.

    Raises:
        SkeletonConventionError: no convention matches and no (complete) mapping file was given.
        MappingFileError: the mapping file is unusable.
    """
    recognised = recognise(joint_names)
    if mapping_file is None:
        if recognised is None:
            raise SkeletonConventionError(
                f"{source}: skeleton not recognised (joints: {', '.join(joint_names)}); "
                "write a mapping file and pass it with --mapping FILE: a TOML [joints] table with "
                + ", ".join(f'{s} = "<joint>"' for s in SEMANTIC_JOINTS)
            )
        return recognised
    user = read_mapping_file(mapping_file, joint_names)
    merged = dict(recognised.body_joints) if recognised is not None else {}
    merged.update(user)
    missing = [s for s in SEMANTIC_JOINTS if s not in merged]
    if missing:
        raise MappingFileError(
            mapping_file,
            f"the skeleton of {source.name} is not a known convention, so the mapping must name "
            f"every semantic joint; missing: {', '.join(missing)}",
            line=1,
        )
    return SkeletonMapping(USER_CONVENTION, merged, recognised.prefix if recognised else "")
