"""Generated BVH skeletons and motions (hypothesis strategies), their text, and a reference FK.

The reference forward kinematics composes scipy ``Rotation`` objects joint by joint, independently
of ``retarget.mocap.skeleton`` (which multiplies numpy matrices over frames).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

FloatArray = npt.NDArray[np.float64]

ROTATION_ORDERS = tuple("".join(p) for p in itertools.permutations("XYZ"))
_NAME_WORD = st.text(
    alphabet="abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_:-.",
    min_size=1,
    max_size=8,
)


@dataclass(frozen=True)
class GeneratedJoint:
    """A joint of a generated skeleton (``channels`` empty and ``end_site`` True for End Sites)."""

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    end_site: bool = False


@dataclass(frozen=True)
class GeneratedClip:
    """A generated skeleton (joints in file order) and its motion (frames x channels)."""

    joints: tuple[GeneratedJoint, ...]
    frame_period: float
    values: FloatArray

    @property
    def channel_count(self) -> int:
        return sum(len(j.channels) for j in self.joints)


@dataclass(frozen=True)
class TextStyle:
    """How a clip is written: indentation, separators, line ends, blank lines, CHANNELS case."""

    indent: str = "\t"
    separator: str = " "
    newline: str = "\n"
    blank_lines: bool = False
    lower_case_channels: bool = False


def _channels(is_root: bool) -> st.SearchStrategy[tuple[str, ...]]:
    rotations = st.sampled_from(ROTATION_ORDERS).map(lambda o: tuple(f"{a}rotation" for a in o))
    positions = st.permutations(["Xposition", "Yposition", "Zposition"]).map(tuple)
    six = st.tuples(positions, rotations).map(lambda pr: pr[0] + pr[1])
    if is_root:
        return six
    some = st.lists(
        st.sampled_from(
            ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
        ),
        unique=True,
        max_size=6,
    ).map(tuple)
    return st.one_of(rotations, rotations, six, some)


finite = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)
angles = st.floats(min_value=-720.0, max_value=720.0, allow_nan=False, allow_infinity=False)


@st.composite
def generated_clips(draw: st.DrawFn, max_joints: int = 10, max_frames: int = 6) -> GeneratedClip:
    """A random tree of joints (every leaf closed by an End Site) and random channel values."""
    count = draw(st.integers(1, max_joints))
    parents = [-1] + [draw(st.integers(0, i - 1)) for i in range(1, count)]
    words = draw(
        st.lists(
            st.lists(_NAME_WORD, min_size=1, max_size=2),
            min_size=count,
            max_size=count,
            unique_by=lambda w: " ".join(w),
        )
    )
    names = [" ".join(w) for w in words]
    offsets = [(draw(finite), draw(finite), draw(finite)) for _ in range(count)]
    channels = [draw(_channels(i == 0)) for i in range(count)]
    children: dict[int, list[int]] = {i: [] for i in range(count)}
    for i, p in enumerate(parents[1:], start=1):
        children[p].append(i)
    joints: list[GeneratedJoint] = []

    def visit(i: int, parent_index: int) -> None:
        index = len(joints)
        joints.append(GeneratedJoint(names[i], parent_index, offsets[i], channels[i]))
        for child in children[i]:
            visit(child, index)
        if not children[i] or draw(st.booleans()):
            end = (draw(finite), draw(finite), draw(finite))
            joints.append(GeneratedJoint(names[i] + "_EndSite", index, end, (), end_site=True))

    visit(0, -1)
    frames = draw(st.integers(1, max_frames))
    width = sum(len(c) for c in channels)
    values = draw(arrays(np.float64, (frames, width), elements=st.one_of(finite, angles)))
    period = draw(st.floats(min_value=1e-4, max_value=1.0, allow_nan=False))
    return GeneratedClip(tuple(joints), period, values)


text_styles = st.builds(
    TextStyle,
    indent=st.sampled_from(["\t", "  ", "    ", " \t"]),
    separator=st.sampled_from([" ", "\t", "  ", " \t "]),
    newline=st.sampled_from(["\n", "\r\n"]),
    blank_lines=st.booleans(),
    lower_case_channels=st.booleans(),
)


def bvh_text(clip: GeneratedClip, style: TextStyle = TextStyle()) -> str:
    """The BVH file of ``clip`` (values written with ``repr``, so they read back exactly)."""
    lines: list[str] = ["HIERARCHY"]
    children: dict[int, list[int]] = {i: [] for i in range(len(clip.joints))}
    for i, joint in enumerate(clip.joints):
        if joint.parent >= 0:
            children[joint.parent].append(i)
    sep = style.separator

    def emit(i: int, depth: int) -> None:
        joint = clip.joints[i]
        pad = style.indent * depth
        offset = sep.join(repr(float(v)) for v in joint.offset)
        if joint.end_site:
            lines.extend(
                [
                    f"{pad}End Site",
                    f"{pad}{{",
                    f"{pad}{style.indent}OFFSET{sep}{offset}",
                    f"{pad}}}",
                ]
            )
            return
        keyword = "ROOT" if joint.parent < 0 else "JOINT"
        names = [c.lower() if style.lower_case_channels else c for c in joint.channels]
        lines.extend(
            [
                f"{pad}{keyword} {joint.name}",
                f"{pad}{{",
                f"{pad}{style.indent}OFFSET{sep}{offset}",
                f"{pad}{style.indent}CHANNELS{sep}{len(names)}{sep}{sep.join(names)}".rstrip(),
            ]
        )
        if style.blank_lines:
            lines.append("")
        for child in children[i]:
            emit(child, depth + 1)
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines.extend(
        ["MOTION", f"Frames:{sep}{clip.values.shape[0]}", f"Frame Time:{sep}{clip.frame_period!r}"]
    )
    for row in clip.values:
        lines.append(sep.join(repr(float(v)) for v in row))
        if style.blank_lines:
            lines.append("")
    return style.newline.join(lines) + style.newline


def reference_world_poses(clip: GeneratedClip) -> tuple[FloatArray, FloatArray]:
    """World positions (N, J, 3) and rotations (N, J, 3, 3) by composing scipy rotations.

    Local rotation: the rotation channels as intrinsic Euler angles in file order (scipy's
    upper-case sequence, e.g. ``"ZXY"`` = ``Rz @ Rx @ Ry``); local translation: the OFFSET with each
    position channel replacing its component.
    """
    frames = clip.values.shape[0]
    count = len(clip.joints)
    positions = np.zeros((frames, count, 3))
    rotations = np.zeros((frames, count, 3, 3))
    for n in range(frames):
        column = 0
        world: list[tuple[Rotation, FloatArray]] = []
        for j, joint in enumerate(clip.joints):
            translation = np.array(joint.offset, dtype=float)
            axes, angles_deg = "", []
            for channel in joint.channels:
                value = clip.values[n, column]
                column += 1
                if channel.endswith("position"):
                    translation["XYZ".index(channel[0])] = value
                else:
                    axes += channel[0]
                    angles_deg.append(value)
            local = (
                Rotation.from_euler(axes, angles_deg, degrees=True) if axes else Rotation.identity()
            )
            if joint.parent < 0:
                pose = (local, translation)
            else:
                parent_rotation, parent_position = world[joint.parent]
                pose = (
                    parent_rotation * local,
                    parent_position + parent_rotation.apply(translation),
                )
            world.append(pose)
            rotations[n, j] = pose[0].as_matrix()
            positions[n, j] = pose[1]
    return positions, rotations
