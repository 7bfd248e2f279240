"""The performer's motion, normalised: what the rest of the pipeline reads from a BVH file.

``load_motion`` = parse (``bvh``) -> forward kinematics (``skeleton``) -> recognise the naming
convention (``conventions``) -> detect units and up-axis (``normalize``) -> metres, Z up -> select
frames (``--start/--end``).

The world frame of a ``Motion``: metres, Z up, right-handed, the file's floor (its vertical origin,
which is the floor in every shipped clip) at ``z = 0``. A Y-up file's forward ``+Z`` becomes ``+X``;
the performer's own heading is kept (nothing is yawed or re-centred).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.errors import ConfigurationError
from retarget.mocap import conventions, normalize
from retarget.mocap.bvh import BVHClip, read_bvh
from retarget.mocap.skeleton import forward_kinematics

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ClipBound:
    """A bound of a clip selection: a frame index or a time.

    Attributes:
        value: frame index (``unit == "frame"``) or time [s] (``unit == "s"``), from the file's
            first frame.
        unit: "frame" or "s".
    """

    value: float
    unit: Literal["frame", "s"] = "frame"

    def frame_index(self, frame_period: float) -> int:
        """First frame at or after this bound.

        Args:
            frame_period: time between frames [s].

        Returns:
            The frame index.
        """
        if self.unit == "frame":
            return int(self.value)
        frames = self.value / frame_period
        # Frame times in files are rounded (0.033333 s): a time within 5 % of a frame is that frame.
        nearest = round(frames)
        return int(nearest) if abs(frames - nearest) < 0.05 else int(math.ceil(frames))

    def __str__(self) -> str:
        return f"{int(self.value)}" if self.unit == "frame" else f"{self.value:g}s"


_BOUND_RE = re.compile(r"^\s*(?P<number>[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(?P<unit>s?)\s*$")


def parse_clip_bound(text: str) -> ClipBound:
    """Parse a ``--start``/``--end`` value: ``"120"`` is frame 120, ``"4.5s"`` is 4.5 seconds.

    Args:
        text: the option value.

    Returns:
        The bound.

    Raises:
        ConfigurationError: not a non-negative whole frame number or a time in seconds.
    """
    match = _BOUND_RE.match(text)
    if match is None:
        raise ConfigurationError(
            f"clip bound '{text}' is neither a frame number (e.g. 120) nor a time (e.g. 4.5s)"
        )
    number = float(match.group("number"))
    if match.group("unit") == "s":
        return ClipBound(number, "s")
    if not number.is_integer():
        raise ConfigurationError(
            f"clip bound '{text}': a frame number must be whole; "
            f"write '{text.strip()}s' for seconds"
        )
    return ClipBound(number, "frame")


@dataclass(frozen=True)
class Motion:
    """A performer's motion: world pose of every joint for every frame, normalised.

    Attributes:
        source: the BVH file.
        joint_names: joint names as in the file (End Sites included, named ``<parent>_EndSite``).
        parents: parent index of each joint, -1 for the root.
        world_positions: (N, J, 3) joint positions [m], Z up.
        world_rotations: (N, J, 3, 3) world-from-joint rotations (joint-local axes as in the file).
        frame_period: time between frames [s].
        convention: "lafan1", "cmu_3dsmax", "cmu_motionbuilder", "bandai_namco", "geno", "mixamo"
            or "user".
        body_joints: semantic name (``conventions.SEMANTIC_JOINTS``) -> joint name.
        units: length unit of the file ("cm", "cmu", ...), detected or given.
        unit_scale: metres per file unit.
        up_axis: the file's up-axis ("y", ...), detected or given.
        start_frame: index in the file of this motion's first frame.
        file_frame_count: number of frames in the file.
        units_detected: False when ``units`` was given by the user.
        up_axis_detected: False when ``up_axis`` was given by the user.
        leading_poses_skipped: frames skipped at the start of the file: poses the performer jumps
            out of faster than a person moves (a calibration T-pose, CMU 01_01's frame 0).
    """

    source: Path
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    world_positions: FloatArray
    world_rotations: FloatArray
    frame_period: float
    convention: str
    body_joints: dict[str, str]
    units: str
    unit_scale: float
    up_axis: str
    start_frame: int = 0
    file_frame_count: int = 0
    units_detected: bool = True
    up_axis_detected: bool = True
    leading_poses_skipped: int = 0
    _index: dict[str, int] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._index.update({name: i for i, name in enumerate(self.joint_names)})

    @property
    def frame_count(self) -> int:
        """Number of frames N."""
        return int(self.world_positions.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last frame [s]."""
        return (self.frame_count - 1) * self.frame_period

    @property
    def times(self) -> FloatArray:
        """(N,) frame times from the first selected frame [s]."""
        return np.arange(self.frame_count, dtype=np.float64) * float(self.frame_period)

    def joint_index(self, name: str) -> int:
        """Index of a joint by name.

        Args:
            name: joint name.

        Returns:
            Its index in ``joint_names``.
        """
        return self._index[name]

    def positions(self, semantic: str) -> FloatArray:
        """World positions of the joint mapped to a semantic name.

        Args:
            semantic: e.g. ``"left_foot"``.

        Returns:
            (N, 3) positions [m].
        """
        return self.world_positions[:, self._index[self.body_joints[semantic]]]

    def rotations(self, semantic: str) -> FloatArray:
        """World rotations of the joint mapped to a semantic name.

        Args:
            semantic: e.g. ``"left_hand"``.

        Returns:
            (N, 3, 3) world-from-joint rotations.
        """
        return self.world_rotations[:, self._index[self.body_joints[semantic]]]

    def chain_length(self, top: str, bottom: str) -> float:
        """Length of the bone chain between two semantic joints (``top`` an ancestor) [m].

        Measured on the first frame; pose independent for rigid skeletons. Falls back to the
        straight distance when ``top`` is not an ancestor of ``bottom``.

        Args:
            top: semantic name of the upper joint (e.g. ``"left_hip"``).
            bottom: semantic name of the lower joint (e.g. ``"left_foot"``).

        Returns:
            The length [m].
        """
        return _chain_length(
            self.world_positions[0],
            self.parents,
            self._index[self.body_joints[top]],
            self._index[self.body_joints[bottom]],
        )

    def leg_length(self) -> float:
        """Mean hip-to-ankle bone chain length of the two legs [m]."""
        left = self.chain_length(body.LEFT_HIP, body.LEFT_FOOT)
        right = self.chain_length(body.RIGHT_HIP, body.RIGHT_FOOT)
        return 0.5 * (left + right)

    def arm_length(self) -> float:
        """Mean shoulder-to-wrist bone chain length of the two arms [m]."""
        left = self.chain_length(body.LEFT_SHOULDER, body.LEFT_HAND)
        right = self.chain_length(body.RIGHT_SHOULDER, body.RIGHT_HAND)
        return 0.5 * (left + right)


def _chain_length(positions: FloatArray, parents: tuple[int, ...], top: int, bottom: int) -> float:
    length = 0.0
    joint = bottom
    while joint != top and joint >= 0:
        parent = parents[joint]
        if parent < 0:
            return float(np.linalg.norm(positions[bottom] - positions[top]))
        length += float(np.linalg.norm(positions[joint] - positions[parent]))
        joint = parent
    return length


def _as_bound(bound: ClipBound | int | None) -> ClipBound | None:
    if bound is None or isinstance(bound, ClipBound):
        return bound
    return ClipBound(float(bound), "frame")


def _selection(clip: BVHClip, start: ClipBound | None, end: ClipBound | None) -> tuple[int, int]:
    count = clip.frame_count
    first = 0 if start is None else start.frame_index(clip.frame_period)
    stop = count if end is None else end.frame_index(clip.frame_period)
    if first >= count:
        raise ConfigurationError(
            f"{clip.path}: --start {start} is past the clip's last frame ({count - 1}, "
            f"{(count - 1) * clip.frame_period:.3f}s)"
        )
    stop = min(stop, count)
    if stop - first < 2:
        raise ConfigurationError(
            f"{clip.path}: --start {start or 0} --end {end} selects {max(stop - first, 0)} frames; "
            "select at least 2"
        )
    return first, stop


def load_motion(
    path: str | Path,
    *,
    units: str | None = None,
    up_axis: str | None = None,
    start: ClipBound | int | None = None,
    end: ClipBound | int | None = None,
    mapping_file: Path | None = None,
) -> Motion:
    """Read a BVH file into a normalised ``Motion``.

    Args:
        path: the BVH file.
        units: override the detected length unit ("m", "cm", "mm", "inch", "cmu" or metres
            per unit).
        up_axis: override the detected up-axis ("x", "y", "z", "-x", "-y", "-z").
        start: first frame to keep (a frame index or a time), inclusive.
        end: frame to stop at (a frame index or a time), exclusive: ``[start, end)``.
        mapping_file: TOML skeleton mapping that overrides the recognised convention.

    Returns:
        The motion.

    Raises:
        BVHError: the file cannot be read.
        SkeletonConventionError: unknown skeleton and no mapping file.
        MappingFileError: unusable mapping file.
        ConfigurationError: bad units, up-axis or clip bounds.
    """
    path = Path(path)
    clip = read_bvh(path)
    given_units = normalize.parse_units(units) if units is not None else None
    given_up = normalize.parse_up_axis(up_axis) if up_axis is not None else None
    first, stop = _selection(clip, _as_bound(start), _as_bound(end))
    names = clip.joint_names
    real_names = [j.name for j in clip.joints if not j.is_end_site]
    mapping = conventions.map_skeleton(path, real_names, mapping_file)
    parents = tuple(j.parent for j in clip.joints)
    selected = dataclasses.replace(clip, channel_values=clip.channel_values[first:stop])
    poses = forward_kinematics(selected)
    index = {name: i for i, name in enumerate(names)}

    if given_units is None:
        legs = [
            _chain_length(
                poses.positions[0],
                parents,
                index[mapping.body_joints[f"{side}_hip"]],
                index[mapping.body_joints[f"{side}_foot"]],
            )
            for side in ("left", "right")
        ]
        unit_name, unit_scale = normalize.detect_units(float(np.mean(legs)))
    else:
        unit_name, unit_scale = given_units
    if given_up is None:
        head = poses.positions[:, index[mapping.body_joints[body.HEAD]]]
        feet = 0.5 * (
            poses.positions[:, index[mapping.body_joints[body.LEFT_FOOT]]]
            + poses.positions[:, index[mapping.body_joints[body.RIGHT_FOOT]]]
        )
        up_name = normalize.detect_up_axis(head - feet)
    else:
        up_name = given_up
    positions, rotations = normalize.normalise_poses(
        poses.positions, poses.rotations, unit_scale, up_name
    )
    skipped = _leading_poses(positions, clip.frame_period) if start is None else 0
    if skipped:
        positions, rotations = positions[skipped:], rotations[skipped:]
        first += skipped
    return Motion(
        source=path,
        joint_names=names,
        parents=parents,
        world_positions=positions,
        world_rotations=rotations,
        frame_period=clip.frame_period,
        convention=mapping.convention,
        body_joints=dict(mapping.body_joints),
        units=unit_name,
        unit_scale=unit_scale,
        up_axis=up_name,
        start_frame=first,
        file_frame_count=clip.frame_count,
        units_detected=given_units is None,
        up_axis_detected=given_up is None,
        leading_poses_skipped=skipped,
    )


#: A joint moving faster than this between two frames is not a person moving [m/s] (the fastest
#: joints of the shipped clips reach 10.4 m/s; CMU 01_01 jumps out of its T-pose at 85 m/s).
MAX_JOINT_SPEED = 20.0
#: Leading frames that may be skipped as poses the performer jumps out of.
MAX_LEADING_POSES = 5


def _leading_poses(positions: npt.NDArray[np.float64], frame_period: float) -> int:
    """How many leading frames the performer leaves faster than ``MAX_JOINT_SPEED``.

    Args:
        positions: (N, J, 3) world joint positions [m].
        frame_period: time between frames [s].
    """
    skipped = 0
    while skipped < MAX_LEADING_POSES and positions.shape[0] - skipped > 2:
        jump = np.linalg.norm(positions[skipped + 1] - positions[skipped], axis=1).max()
        if jump <= MAX_JOINT_SPEED * frame_period:
            break
        skipped += 1
    return skipped
