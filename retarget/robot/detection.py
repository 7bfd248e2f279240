"""Find a humanoid's feet, hands, pelvis (and torso, head, hips, shoulders) from its kinematic tree.

Used for a URDF that has no ``retarget.toml`` beside it. The tree is cut into *segments*: maximal
chains of joints in which every joint but the last has exactly one child joint. In the neutral pose
(root at the origin):

* **legs** are the segments that end at the two lowest leaf joints (mirror images in y, clearly
  below every other leaf); a foot is a body on the leg's last joint;
* **arms** are the longest mirror pair of the remaining segments; a hand is a body on the arm's
  last joint (where fingers branch off, or the chain ends);
* the **pelvis** is the root link; the **torso** is the joint where the two arms meet (if it is
  not the root); the **head** is a single leaf segment above the shoulders in the middle, growing
  from the torso.

Among the bodies rigidly attached to a chosen joint, a leaf link whose name says what it is
(``foot``/``ankle``/``sole``, ``hand``/``wrist``/``palm``) is preferred over the joint's own link,
so that e.g. JVRC-1's ``l_ankle`` is chosen over ``L_ANKLE_P_S`` (the same place).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import (
    HEAD,
    LEFT_FOOT,
    LEFT_HAND,
    LEFT_HIP,
    LEFT_SHOULDER,
    PELVIS,
    RIGHT_FOOT,
    RIGHT_HAND,
    RIGHT_HIP,
    RIGHT_SHOULDER,
    TORSO,
)
from retarget.errors import RobotModelError
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]

#: Two points are mirror images when they differ by less than this (y sign flipped) [m].
MIRROR_TOLERANCE: Final = 0.05
#: The feet must be at least this much lower than every other leaf joint [m].
FOOT_CLEARANCE: Final = 0.05
#: A second arm-like pair at least this fraction of the best pair's length makes the arms ambiguous.
ARM_AMBIGUITY_RATIO: Final = 0.8

_FOOT_WORDS: Final = re.compile(r"foot|ankle|sole|toe", re.IGNORECASE)
_HAND_WORDS: Final = re.compile(r"hand|wrist|palm|gripper|effector", re.IGNORECASE)

_SETTINGS_HINT: Final = (
    "write retarget.toml beside the URDF with [frames] pelvis, left_foot, right_foot, left_hand, "
    "right_hand (see robots/README.md)"
)


@dataclass(frozen=True)
class Detection:
    """What detection chose.

    Attributes:
        frames: semantic body or landmark -> frame name.
        notes: one human-readable line per choice.
    """

    frames: dict[str, str]
    notes: tuple[str, ...]


@dataclass(frozen=True)
class _Segment:
    joints: tuple[int, ...]  # pinocchio joint ids, root side first

    @property
    def start(self) -> int:
        return self.joints[0]

    @property
    def end(self) -> int:
        return self.joints[-1]


class _Tree:
    """The joint tree of a model in its neutral pose."""

    def __init__(self, model: KinematicModel) -> None:
        self.kin = model
        self.model = model.model
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, model.neutral_configuration())
        self.joint_positions = np.array(
            [data.oMi[j].translation for j in range(self.model.njoints)]
        )
        self.root = 1 if model.floating_base else 0
        self.children: dict[int, list[int]] = {j: [] for j in range(self.model.njoints)}
        for j in range(1, self.model.njoints):
            self.children[int(self.model.parents[j])].append(j)
        self.segments = self._segments()
        frame_parents = {int(f.parentFrame) for f in self.model.frames}
        self.leaf_frames = {i for i in range(len(self.model.frames)) if i not in frame_parents}

    def _segments(self) -> list[_Segment]:
        segments = []
        starts = list(self.children[self.root])
        while starts:
            joint = starts.pop(0)
            chain = [joint]
            while len(self.children[chain[-1]]) == 1:
                chain.append(self.children[chain[-1]][0])
            segments.append(_Segment(tuple(chain)))
            starts.extend(self.children[chain[-1]])
        return segments

    def position(self, joint: int) -> FloatArray:
        return np.asarray(self.joint_positions[joint])

    def length(self, segment: _Segment) -> float:
        points = self.joint_positions[list(segment.joints)]
        return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())

    def ancestors(self, joint: int) -> list[int]:
        chain = [joint]
        while chain[-1] > 0:
            chain.append(int(self.model.parents[chain[-1]]))
        return chain

    def joint_name(self, joint: int) -> str:
        return str(self.model.names[joint])

    def body_frames(self, joint: int) -> list[int]:
        """Body frames rigidly attached to a joint (its own link first)."""
        ids = [
            i
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY and f.parentJoint == joint
        ]
        own = [
            i
            for i in ids
            if self.model.frames[int(self.model.frames[i].parentFrame)].type == pin.FrameType.JOINT
        ]
        return own + [i for i in ids if i not in own]

    def pick_frame(self, joint: int, words: re.Pattern[str] | None = None) -> str:
        """The best-named body frame on ``joint`` (see module docstring)."""
        frames = self.body_frames(joint)

        def rank(i: int) -> tuple[int, int]:
            named = words is not None and bool(words.search(self.model.frames[i].name))
            leaf = i in self.leaf_frames
            return (0 if named and leaf else 1 if named else 2, frames.index(i))

        return str(self.model.frames[min(frames, key=rank)].name)


def _mirrored(a: FloatArray, b: FloatArray) -> bool:
    return bool(
        a[1] * b[1] < 0.0
        and abs(a[0] - b[0]) < MIRROR_TOLERANCE
        and abs(a[2] - b[2]) < MIRROR_TOLERANCE
        and abs(a[1] + b[1]) < MIRROR_TOLERANCE
    )


def _left_right(tree: _Tree, a: _Segment, b: _Segment) -> tuple[_Segment, _Segment]:
    return (a, b) if tree.position(a.end)[1] > tree.position(b.end)[1] else (b, a)


def _ambiguous(urdf: Path | str, what: str, candidates: list[str]) -> RobotModelError:
    listed = ", ".join(candidates) if candidates else "none"
    return RobotModelError(
        urdf, f"cannot tell the {what} (candidate frames: {listed}); {_SETTINGS_HINT}"
    )


def _find_legs(tree: _Tree, urdf: Path | str) -> tuple[_Segment, _Segment]:
    leaves = [s for s in tree.segments if not tree.children[s.end]]
    leaves.sort(key=lambda s: tree.position(s.end)[2])
    names = [tree.pick_frame(s.end, _FOOT_WORDS) for s in leaves[:4]]
    if len(leaves) < 2:
        raise _ambiguous(urdf, "feet: fewer than two leg chains", names)
    a, b = leaves[0], leaves[1]
    pa, pb = tree.position(a.end), tree.position(b.end)
    if not _mirrored(pa, pb):
        raise _ambiguous(
            urdf, "feet: the two lowest chain ends are not left/right mirror images", names
        )
    if len(leaves) > 2 and tree.position(leaves[2].end)[2] < max(pa[2], pb[2]) + FOOT_CLEARANCE:
        raise _ambiguous(urdf, "feet: more than two chain ends at the lowest level", names)
    return _left_right(tree, a, b)


def _find_arms(
    tree: _Tree, legs: tuple[_Segment, ...], urdf: Path | str
) -> tuple[_Segment, _Segment]:
    rest = [s for s in tree.segments if s not in legs and len(s.joints) >= 2]
    pairs = []
    for i, a in enumerate(rest):
        for b in rest[i + 1 :]:
            if _mirrored(tree.position(a.end), tree.position(b.end)) and _mirrored(
                tree.position(a.start), tree.position(b.start)
            ):
                pairs.append((min(tree.length(a), tree.length(b)), a, b))
    pairs.sort(key=lambda p: -p[0])
    names = [tree.pick_frame(s.end, _HAND_WORDS) for p in pairs[:3] for s in p[1:]]
    if not pairs or pairs[0][0] <= 0.0:
        raise _ambiguous(urdf, "hands: no left/right pair of arm chains", names)
    if len(pairs) > 1 and pairs[1][0] >= ARM_AMBIGUITY_RATIO * pairs[0][0]:
        raise _ambiguous(urdf, "hands: several left/right pairs of arm chains", names)
    return _left_right(tree, pairs[0][1], pairs[0][2])


def _find_head(tree: _Tree, torso: int, arms: tuple[_Segment, _Segment]) -> int | None:
    shoulder_z = max(tree.position(a.start)[2] for a in arms)
    found = [
        s.end
        for s in tree.segments
        if not tree.children[s.end]
        and torso in tree.ancestors(s.start)
        and s not in arms
        and abs(tree.position(s.end)[1]) < MIRROR_TOLERANCE / 2
        and tree.position(s.end)[2] > shoulder_z
    ]
    return found[0] if len(found) == 1 else None


def detect_frames(model: KinematicModel) -> Detection:
    """Choose the frames of the semantic bodies from the kinematic tree of ``model``.

    Raises:
        RobotModelError: feet or hands are ambiguous or missing; the message lists the candidate
            frames and says how to write the settings file.
    """
    urdf = model.urdf_path or model.name
    tree = _Tree(model)
    left_leg, right_leg = _find_legs(tree, urdf)
    left_arm, right_arm = _find_arms(tree, (left_leg, right_leg), urdf)
    root_frames = tree.body_frames(tree.root)
    if not root_frames:
        raise RobotModelError(urdf, f"the root joint carries no link; {_SETTINGS_HINT}")
    frames = {
        PELVIS: str(tree.model.frames[root_frames[0]].name),
        LEFT_FOOT: tree.pick_frame(left_leg.end, _FOOT_WORDS),
        RIGHT_FOOT: tree.pick_frame(right_leg.end, _FOOT_WORDS),
        LEFT_HAND: tree.pick_frame(left_arm.end, _HAND_WORDS),
        RIGHT_HAND: tree.pick_frame(right_arm.end, _HAND_WORDS),
        LEFT_HIP: tree.pick_frame(left_leg.start),
        RIGHT_HIP: tree.pick_frame(right_leg.start),
        LEFT_SHOULDER: tree.pick_frame(left_arm.start),
        RIGHT_SHOULDER: tree.pick_frame(right_arm.start),
    }
    left_line = set(tree.ancestors(left_arm.start))
    common = next(j for j in tree.ancestors(right_arm.start) if j in left_line)
    if common not in (tree.root, 0):
        frames[TORSO] = tree.pick_frame(common)
        head = _find_head(tree, common, (left_arm, right_arm))
        if head is not None:
            frames[HEAD] = tree.pick_frame(head)
    notes = tuple(f"{body}: {frame}" for body, frame in frames.items())
    return Detection(frames=frames, notes=notes)


def mimic_joints(urdf_path: Path) -> dict[str, str]:
    """Joints of a URDF that mimic another: mimicking joint -> the joint it follows.

    Raises:
        RobotModelError: the URDF does not parse.
    """
    try:
        root = ET.fromstring(urdf_path.read_text(encoding="utf-8", errors="replace"))
    except (OSError, ET.ParseError) as e:
        raise RobotModelError(urdf_path, f"URDF cannot be read: {e}") from e
    found = {}
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint"):
            found[joint.get("name", "")] = str(mimic.get("joint"))
    return found
