"""Find a humanoid's feet, hands, pelvis (and torso, head, hips, shoulders) from its kinematic tree.

Used for a URDF that has no ``retarget.toml`` beside it; every choice comes from the geometry in the
neutral pose (root at the origin, its z up), not from names or conventions. The tree is cut into
*segments*: maximal chains of joints in which every joint but the last has exactly one child joint
(a stub beside it aside: a leaf joint within ``STUB_REACH``, such as a drive gear).

* **legs** are the chains down to the two lowest leaf joints (mirror images in y, clearly below
  every other leaf) from where they part; **forward** comes from their knees (a joint in the
  middle third of the leg with a horizontal axis and a one-sided range: bending it swings the
  foot backwards), so a root facing -x is recognised; **left** is up x forward;
* a **foot** is, among the bodies on the leg's last joint, the lowest whose z axis points up (a
  sole; a force-sensor frame with z down is none); where none does (a CAD export's ankle link with
  z horizontal), the best-named body turned to stand level: z up, x forward
  (``Detection.foot_rotations``); a **hip** the highest joint above the knee in line with it
  (where the leg hangs);
* **arms** are the longest mirror pair of the other segments (shoulder joints on the mid-plane
  count as mirrored), each cut at the body locked fingers hang from (a thumb joint left free after
  the mimic groups are locked is no arm); no pair: a legs-only robot, without hands;
* a **hand** is a body on the arm's last joint, not one a locked finger joint carries (a
  fingertip link named "gripper" is no palm); where its origin is an elbow (its geometry, or
  without readable geometry its inertia's equivalent box, reaches farther than
  ``ELBOW_REACH_RATIO`` of the shoulder distance) the hand point is the far end of that geometry
  (``Detection.hand_points``);
* the **pelvis** is the body both legs hang from; the **torso** is the joint where the two arms
  meet (if not the pelvis's); the **head** is a single leaf segment above the shoulders in the
  middle, growing from the torso.

Among equal candidates a leaf link whose name says what it is (``foot``/``ankle``/``sole``,
``hand``/``wrist``/``palm``) is preferred over the joint's own link, so that e.g. JVRC-1's
``l_ankle`` is chosen over ``L_ANKLE_P_S`` (the same place). ``Detection.notes`` says why each
choice was made (``retarget inspect`` prints them).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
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
from retarget.robot.urdf_text import read_urdf_root

FloatArray = npt.NDArray[np.float64]

#: Two points are mirror images when they differ by less than this (y sign flipped) [m].
MIRROR_TOLERANCE: Final = 0.05
#: The feet must be at least this much lower than every other leaf joint [m].
FOOT_CLEARANCE: Final = 0.05
#: A knee's range is centred at least this far from 0 [rad] (it bends one way).
KNEE_ONE_SIDED: Final = 0.2
#: The hip joint is within this horizontal distance of the knee [m].
HIP_ALIGNMENT: Final = 0.05
#: A frame is upright when its z axis is within ~15° of the vertical (cosine).
UPRIGHT_COSINE: Final = 0.96
#: A foot frame is under the ankle when this close to it horizontally [m].
SOLE_UNDER_ANKLE: Final = 0.05
#: Upright foot frames this close in height to the lowest one are ties [m].
SOLE_HEIGHT_TIE: Final = 0.005
#: A hand frame's origin is an elbow when its geometry reaches farther than this times its
#: distance to the shoulder.
ELBOW_REACH_RATIO: Final = 0.5
#: Hand geometry reaching farther than this times the shoulder distance is none: a placeholder
#: inertia (Gepetto's simple humanoid: 1 kg m² on a 0.4 kg wrist, an equivalent box 3.4 m long)
#: or a misplaced shape.
HAND_REACH_LIMIT: Final = 2.0
#: A leaf joint whose bodies stay this near the joint it branches from is a stub (a drive gear
#: beside the joint it drives): a segment goes on past it [m].
STUB_REACH: Final = 0.05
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
        notes: one human-readable line per choice, saying why.
        forward: (3,) the robot's forward direction in the pelvis frame (unit).
        hand_points: hand body -> (3,) offset of the hand point in its frame [m], where the
            frame's origin is not at the hand (an elbow).
        foot_rotations: foot body -> (3, 3) axes, in its frame, of a level frame at its origin
            (z up, x forward in the neutral pose), where no frame on the foot has z up.
    """

    frames: dict[str, str]
    notes: tuple[str, ...]
    forward: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    hand_points: dict[str, FloatArray] = field(default_factory=dict)
    foot_rotations: dict[str, FloatArray] = field(default_factory=dict)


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
        self.rotations = np.array([data.oMi[j].rotation for j in range(self.model.njoints)])
        self.frame_positions = np.array([f.translation for f in data.oMf])
        self.frame_rotations = np.array([f.rotation for f in data.oMf])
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
            while (onward := self._onward(chain[-1])) is not None:
                chain.append(onward)
            segments.append(_Segment(tuple(chain)))
            starts.extend(self.children[chain[-1]])
        return segments

    def _onward(self, joint: int) -> int | None:
        """The child joint a segment goes on to: the only child, or the only one that is no
        *stub* (a subtree whose joints and bodies all stay within ``STUB_REACH`` of ``joint``: a
        drive gear or a linkage's crank beside the joint it drives, as ToddlerBot's); None where
        the segment ends."""
        children = self.children[joint]
        if len(children) == 1:
            return children[0]
        onward = [c for c in children if not self._stub(c, joint)]
        return onward[0] if len(onward) == 1 else None

    def _stub(self, child: int, joint: int) -> bool:
        at = self.position(joint)
        pending = [child]
        while pending:
            j = pending.pop()
            points = [self.position(j), *(self.frame_positions[i] for i in self.body_frames(j))]
            if max(float(np.linalg.norm(p - at)) for p in points) > STUB_REACH:
                return False
            pending.extend(self.children[j])
        return True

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

    def pick_frame(
        self,
        joint: int,
        words: re.Pattern[str] | None = None,
        *,
        among: list[int] | None = None,
        prefer: set[str] | None = None,
    ) -> str:
        """The best body frame on ``joint`` (of ``among``): a leaf whose name says what it is,
        else one named in ``prefer``, else the best-named (see module docstring)."""
        frames = self.body_frames(joint)
        candidates = among if among else frames

        def rank(i: int) -> tuple[int, int, int]:
            name = str(self.model.frames[i].name)
            named = words is not None and bool(words.search(name))
            leaf = i in self.leaf_frames
            preferred = 0 if prefer and name in prefer else 1
            kind = 0 if named and leaf else 1 if preferred == 0 else 2 if named else 3
            return (kind, preferred, frames.index(i))

        return str(self.model.frames[min(candidates, key=rank)].name)


def _mirrored(a: FloatArray, b: FloatArray, *, on_midplane: bool = False) -> bool:
    """Whether ``a`` and ``b`` are mirror images in y (with ``on_midplane``: or both on the
    mid-plane ``y = 0`` at the same place, as shoulder joints inside the chest may be)."""
    same = abs(a[0] - b[0]) < MIRROR_TOLERANCE and abs(a[2] - b[2]) < MIRROR_TOLERANCE
    if on_midplane and same and max(abs(a[1]), abs(b[1])) < MIRROR_TOLERANCE / 2:
        return True
    return bool(a[1] * b[1] < 0.0 and same and abs(a[1] + b[1]) < MIRROR_TOLERANCE)


def _left_right(
    tree: _Tree, a: _Segment, b: _Segment, left: FloatArray
) -> tuple[_Segment, _Segment]:
    """``(left, right)`` of two mirror chains, by their ends' side along ``left``."""
    return (a, b) if tree.position(a.end) @ left > tree.position(b.end) @ left else (b, a)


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
    return _path(tree, a.end, b.end), _path(tree, b.end, a.end)


def _path(tree: _Tree, end: int, other: int) -> _Segment:
    """The joints down to ``end`` that ``other``'s chain does not share (a whole leg, past any
    branch on the way: ToddlerBot's knee linkage)."""
    shared = set(tree.ancestors(other))
    return _Segment(tuple(reversed([j for j in tree.ancestors(end) if j not in shared])))


def _knee(tree: _Tree, leg: _Segment, *, one_way: bool = True) -> int | None:
    """A leg's knee: a joint in the middle third of the leg's height with a horizontal axis and
    (``one_way``) a range mostly on one side of 0 (it bends one way), the most one-sided; None
    if there is none."""
    hip, foot = tree.position(leg.start), tree.position(leg.end)
    span = hip[2] - foot[2]
    best: tuple[float, int] | None = None
    for joint in leg.joints:
        z = tree.position(joint)[2]
        name = tree.joint_name(joint)
        if not (foot[2] + span / 3 <= z <= hip[2] - span / 3) or name not in tree.kin.joint_names:
            continue
        axis = _joint_axis(tree, joint)
        if axis is None or abs(float(axis[2])) > 0.3:
            continue
        i = tree.kin.joint_index(name)
        low, high = float(tree.kin.limits.lower[i]), float(tree.kin.limits.upper[i])
        middle = 0.5 * (low + high)
        if (abs(middle) >= KNEE_ONE_SIDED or not one_way) and (
            best is None or abs(middle) > best[0]
        ):
            best = (abs(middle), joint)
    return None if best is None else best[1]


def knee_joint(model: KinematicModel, chain: list[int]) -> int | None:
    """The knee (:func:`_knee`: one way, else any) of a leg given as pinocchio joint ids, hip
    first."""
    tree, leg = _Tree(model), _Segment(tuple(chain))
    knee = _knee(tree, leg)
    return knee if knee is not None else _knee(tree, leg, one_way=False)


def _hip(tree: _Tree, leg: _Segment) -> tuple[int, str]:
    """The joint the leg hangs below: the highest joint above the knee that is within
    ``HIP_ALIGNMENT`` of it horizontally (the leg's first joint where no knee is found); why."""
    knee = _knee(tree, leg)
    if knee is None:
        knee = _knee(tree, leg, one_way=False)
    if knee is None:
        return leg.start, "the leg's first joint (no knee found)"
    below = tree.position(knee)
    above = [j for j in leg.joints[: leg.joints.index(knee)]]
    aligned = [
        j for j in above if float(np.linalg.norm((tree.position(j) - below)[:2])) < HIP_ALIGNMENT
    ]
    if not aligned:
        return leg.start, "the leg's first joint (no joint above the knee)"
    hip = max(aligned, key=lambda j: (round(float(tree.position(j)[2]), 4), -leg.joints.index(j)))
    return hip, f"the leg hangs below joint {tree.joint_name(hip)} (above the knee)"


def _forward(tree: _Tree, legs: tuple[_Segment, _Segment]) -> tuple[FloatArray, str]:
    """The robot's forward (a horizontal unit vector, root frame) from its knees, and why.

    Bending a knee (:func:`_knee`) to the middle of its range swings the foot backwards. Without
    knees: the root's x axis.
    """
    votes, knees = [], []
    for leg in legs:
        foot = tree.position(leg.end)
        knee = _knee(tree, leg)
        if knee is None:
            continue
        name = tree.joint_name(knee)
        i = tree.kin.joint_index(name)
        q = tree.kin.neutral_configuration()
        q[tree.kin.joint_q_index[i]] = 0.5 * (tree.kin.limits.lower[i] + tree.kin.limits.upper[i])
        data = tree.model.createData()
        pin.forwardKinematics(tree.model, data, q)
        swing = np.array(data.oMi[leg.end].translation) - foot
        swing[2] = 0.0
        if float(np.linalg.norm(swing)) > 1e-3:
            votes.append(-swing / np.linalg.norm(swing))
            knees.append(name)
    if votes:
        forward = np.sum(votes, axis=0)
        if float(np.linalg.norm(forward)) > 1e-6:
            forward = forward / np.linalg.norm(forward)
            return forward, (
                f"forward ({forward[0]:+.2f}, {forward[1]:+.2f}, {forward[2]:+.2f}) in the root "
                f"frame: the feet swing back when the knees ({', '.join(knees)}) bend"
            )
    return np.array([1.0, 0.0, 0.0]), "forward = the root's x axis (no one-way knee found)"


def _joint_axis(tree: _Tree, joint: int) -> FloatArray | None:
    """World direction of a 1-DoF revolute joint's axis in the neutral pose (None otherwise)."""
    shortname = tree.model.joints[joint].shortname()
    local: tuple[float, ...] | None = {
        "JointModelRX": (1.0, 0.0, 0.0),
        "JointModelRY": (0.0, 1.0, 0.0),
        "JointModelRZ": (0.0, 0.0, 1.0),
    }.get(shortname)
    if local is None:
        local = joint_axis_local(tree.model.joints[joint])
        if local is None:
            return None
    return np.asarray(tree.rotations[joint] @ np.asarray(local, dtype=float))


def _cut_at_hands(tree: _Tree, hand_links: set[str]) -> list[_Segment]:
    """The segments, each cut at its first joint past the first that carries a hand link (the
    body the locked fingers hang from): a finger joint left free after it is no arm."""
    cut = []
    for segment in tree.segments:
        joints = list(segment.joints)
        for k, joint in enumerate(joints[1:], start=1):
            names = {str(tree.model.frames[i].name) for i in tree.body_frames(joint)}
            if names & hand_links:
                joints = joints[: k + 1]
                break
        cut.append(_Segment(tuple(joints)))
    return cut


def _find_arms(
    tree: _Tree, segments: list[_Segment], legs: tuple[_Segment, ...], urdf: Path | str
) -> tuple[_Segment, _Segment] | None:
    """The longest mirror pair of chains that are not legs; None when there is none (no arms)."""
    on_legs = {j for leg in legs for j in leg.joints}
    rest = [s for s in segments if not on_legs & set(s.joints)]
    rest = [s for s in rest if len(s.joints) >= 2]
    pairs = []
    for i, a in enumerate(rest):
        for b in rest[i + 1 :]:
            if _mirrored(tree.position(a.end), tree.position(b.end)) and _mirrored(
                tree.position(a.start), tree.position(b.start), on_midplane=True
            ):
                pairs.append((min(tree.length(a), tree.length(b)), a, b))
    pairs.sort(key=lambda p: -p[0])
    names = [tree.pick_frame(s.end, _HAND_WORDS) for p in pairs[:3] for s in p[1:]]
    if not pairs or pairs[0][0] <= 0.0:
        return None
    if len(pairs) > 1 and pairs[1][0] >= ARM_AMBIGUITY_RATIO * pairs[0][0]:
        raise _ambiguous(urdf, "hands: several left/right pairs of arm chains", names)
    return pairs[0][1], pairs[0][2]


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


def _sole_frame(tree: _Tree, joint: int, forward: FloatArray) -> tuple[str, str, FloatArray | None]:
    """The frame of a foot: among the bodies on the leg's last joint, those whose z axis points
    up in the neutral pose (a sole's normal; a force-sensor frame with z down is not one) and,
    where some are, within ``SOLE_UNDER_ANKLE`` of the ankle horizontally (not a toe or heel),
    the lowest of them (within ``SOLE_HEIGHT_TIE``), then the best-named; why; and where none is
    upright, the axes in the best-named frame of a level frame (z up, x along the horizontal
    ``forward``) to put at its origin, else None."""
    frames = tree.body_frames(joint)
    up = {i: float(tree.frame_rotations[i][2, 2]) for i in frames}
    upright = [i for i in frames if up[i] > UPRIGHT_COSINE]
    rejected = [
        f"{tree.model.frames[i].name} (z {'down' if up[i] < -UPRIGHT_COSINE else 'not up'})"
        for i in frames
        if i not in upright
    ]
    if not upright:
        name = tree.pick_frame(joint, _FOOT_WORDS)
        up_axis = np.array([0.0, 0.0, 1.0])
        level = np.column_stack([forward, np.cross(up_axis, forward), up_axis])
        rotation = tree.frame_rotations[tree.model.getFrameId(name)].T @ level
        why = (
            f"{name}: no frame on the foot has z up ({', '.join(rejected)}); took the best-named, "
            "turned level (z up, x forward)"
        )
        return name, why, np.asarray(rotation, dtype=float)
    ankle = tree.position(joint)
    under = [
        i
        for i in upright
        if float(np.linalg.norm((tree.frame_positions[i] - ankle)[:2])) < SOLE_UNDER_ANKLE
    ]
    upright = under or upright  # a toe or heel frame is no foot frame
    lowest = min(float(tree.frame_positions[i][2]) for i in upright)
    low = [i for i in upright if float(tree.frame_positions[i][2]) < lowest + SOLE_HEIGHT_TIE]
    name = tree.pick_frame(joint, _FOOT_WORDS, among=low)
    why = f"{name}: z up, the lowest of {len(upright)} upright frames on the foot"
    if rejected:
        why += "; not " + ", ".join(rejected)
    return name, why, None


def _hand_point(tree: _Tree, frame: str, shoulder: FloatArray) -> tuple[FloatArray | None, str]:
    """Where a hand frame's origin is at the elbow (its link's geometry reaches farther from it
    than ``ELBOW_REACH_RATIO`` times the shoulder-to-origin distance): the offset of the far end
    of that geometry in the frame [m]; else None. And why."""
    from retarget.robot.geometry import link_points  # geometry imports the model only

    origin = tree.frame_positions[tree.model.getFrameId(frame)]
    span = float(np.linalg.norm(origin - shoulder))
    ignored = []
    for kind in ("visual", "collision", "inertial"):  # inertial: meshes missing
        points, _ = link_points(tree.kin, frame, kind=kind)  # type: ignore[arg-type]
        if points.shape[0] < 3:
            continue
        reach = np.linalg.norm(points, axis=1)
        far = float(reach.max())
        what = "inertia's equivalent box" if kind == "inertial" else f"{kind} geometry"
        if far > HAND_REACH_LIMIT * span:
            ignored.append(f"its {what} reaches {far:.3f} m, no hand's")
            continue
        if far <= ELBOW_REACH_RATIO * span:
            return None, f"{frame}: its {what} reaches {far:.3f} m (a hand)"
        tip = points[reach >= 0.9 * far].mean(axis=0)
        return np.asarray(tip, dtype=float), (
            f"{frame}: its origin is an elbow ({span:.3f} m from the shoulder, its {what} "
            f"reaches {far:.3f} m beyond): the hand point is the geometry's far end "
            f"({tip[0]:+.3f}, {tip[1]:+.3f}, {tip[2]:+.3f}) in the frame"
        )
    why = "; ".join(ignored) if ignored else "no readable geometry or inertia"
    return None, f"{frame}: {why} (the frame origin is the hand)"


def joint_axis_local(joint: pin.JointModel) -> tuple[float, ...] | None:
    """The axis of a revolute pinocchio joint in its own frame (any variant), else None."""
    concrete = joint.extract() if hasattr(joint, "extract") else joint
    if "Revolute" not in concrete.shortname() and not hasattr(concrete, "axis"):
        return None
    axis = getattr(concrete, "axis", None)
    return None if axis is None else tuple(float(a) for a in np.asarray(axis).ravel())


def finger_bases(urdf_path: Path, joints: set[str]) -> tuple[set[str], set[str]]:
    """The parent links of ``joints`` in a URDF (the bodies locked fingers hang from) and their
    child links (the fingers themselves).

    Raises:
        RobotModelError: the URDF does not parse.
    """
    root = read_urdf_root(urdf_path)
    bases: set[str] = set()
    fingers: set[str] = set()
    for joint in root.findall("joint"):
        if joint.get("name") not in joints:
            continue
        for tag, found in (("parent", bases), ("child", fingers)):
            element = joint.find(tag)
            if element is not None and element.get("link"):
                found.add(str(element.get("link")))
    return bases, fingers


def detect_frames(
    model: KinematicModel,
    *,
    hand_links: set[str] | None = None,
    finger_links: set[str] | None = None,
) -> Detection:
    """Choose the frames of the semantic bodies from the kinematic tree of ``model``.

    Args:
        model: the robot model (neutral pose: root at the origin).
        hand_links: links that locked finger joints hang from (the hands: an arm ends there).
        finger_links: the links those joints carry (fingers: never a hand frame).

    Raises:
        RobotModelError: feet are ambiguous or missing, or arms are ambiguous; the message lists
            the candidate frames and says how to write the settings file.
    """
    urdf = model.urdf_path or model.name
    tree = _Tree(model)
    legs = _find_legs(tree, urdf)
    forward, forward_why = _forward(tree, legs)
    left = np.cross([0.0, 0.0, 1.0], forward)
    left_leg, right_leg = _left_right(tree, legs[0], legs[1], left)
    notes = [forward_why]
    segments = _cut_at_hands(tree, hand_links or set())
    arms = _find_arms(tree, segments, (left_leg, right_leg), urdf)
    leg_line = set(tree.ancestors(left_leg.start))
    hips = next(j for j in tree.ancestors(right_leg.start) if j in leg_line)
    body = tree.body_frames(hips)
    if not body:
        raise RobotModelError(
            urdf, f"the joint the legs hang from carries no link; {_SETTINGS_HINT}"
        )
    frames = {PELVIS: str(tree.model.frames[body[0]].name)}
    notes.append(f"pelvis: {frames[PELVIS]} (the body both legs hang from)")
    foot_rotations: dict[str, FloatArray] = {}
    for side, leg in ((LEFT_FOOT, left_leg), (RIGHT_FOOT, right_leg)):
        frames[side], why, rotation = _sole_frame(tree, leg.end, forward)
        if rotation is not None:
            foot_rotations[side] = rotation
        notes.append(f"{side}: {why}")
    for hip_body, leg in ((LEFT_HIP, left_leg), (RIGHT_HIP, right_leg)):
        joint, why = _hip(tree, leg)
        frames[hip_body] = tree.pick_frame(joint)
        notes.append(f"{hip_body}: {frames[hip_body]} ({why})")
    hand_points: dict[str, FloatArray] = {}
    if arms is None:
        notes.append("no arms: no left/right pair of movable chains besides the legs")
        spine = [
            seg
            for seg in tree.segments
            if seg.start not in {leg.start for leg in legs}
            and int(tree.model.parents[seg.start]) == hips
            and abs(float(tree.position(seg.start)[1])) < MIRROR_TOLERANCE / 2
            and tree.position(seg.start)[2] > tree.position(hips)[2]
        ]
        if len(spine) == 1:
            frames[TORSO] = tree.pick_frame(spine[0].start)
            notes.append(f"torso: {frames[TORSO]} (the one chain up the middle from the pelvis)")
    else:
        left_arm, right_arm = _left_right(tree, arms[0], arms[1], left)
        for side, shoulder, arm in (
            (LEFT_HAND, LEFT_SHOULDER, left_arm),
            (RIGHT_HAND, RIGHT_SHOULDER, right_arm),
        ):
            frames[shoulder] = tree.pick_frame(arm.start)
            palm = [
                i
                for i in tree.body_frames(arm.end)
                if str(tree.model.frames[i].name) not in (finger_links or set())
            ]
            frames[side] = tree.pick_frame(arm.end, _HAND_WORDS, among=palm, prefer=hand_links)
            point, why = _hand_point(tree, frames[side], tree.position(arm.start))
            if point is not None:
                hand_points[side] = point
            ends = (
                "where the fingers hang" if hand_links and arm != _whole(tree, arm) else "its end"
            )
            notes.append(f"{side}: {frames[side]} on the arm chain's last joint ({ends}); {why}")
        arm_line = set(tree.ancestors(left_arm.start))
        common = next(j for j in tree.ancestors(right_arm.start) if j in arm_line)
        if common not in (hips, 0):
            frames[TORSO] = tree.pick_frame(common)
            notes.append(f"torso: {frames[TORSO]} (where the arms meet)")
            head = _find_head(tree, common, (left_arm, right_arm))
            if head is not None:
                frames[HEAD] = tree.pick_frame(head)
                notes.append(f"head: {frames[HEAD]} (the one chain above the shoulders)")
    forward_in_pelvis = tree.frame_rotations[body[0]].T @ forward
    return Detection(
        frames=frames,
        notes=tuple(notes),
        forward=np.asarray(forward_in_pelvis, dtype=float),
        hand_points=hand_points,
        foot_rotations=foot_rotations,
    )


def _whole(tree: _Tree, segment: _Segment) -> _Segment:
    """The uncut segment that starts where ``segment`` starts."""
    return next((s for s in tree.segments if s.start == segment.start), segment)


def mimic_joints(urdf_path: Path) -> dict[str, str]:
    """Joints of a URDF that mimic another: mimicking joint -> the joint it follows.

    Raises:
        RobotModelError: the URDF does not parse.
    """
    root = read_urdf_root(urdf_path)
    found = {}
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint"):
            found[joint.get("name", "")] = str(mimic.get("joint"))
    return found
