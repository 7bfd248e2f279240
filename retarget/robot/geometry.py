"""Link geometry of a URDF, as points in a robot frame: enough to measure a foot's sole.

Meshes are found as SPEC §3 says: ``package://NAME/rest`` resolves to ``DIR/NAME/rest`` for the
first folder ``DIR`` above the URDF that holds a folder ``NAME`` (or a ``--package-dir`` given here
as ``package_dirs``); plain relative paths are relative to the URDF's folder. Primitive shapes (box,
sphere, cylinder) need no file; a COLLADA mesh that declares ``Y_UP`` is turned z-up (as the
URDF's mesh origins assume: iCub's feet are long forward only so). Nothing here is needed for
kinematics: a missing mesh is skipped.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.ik.model import KinematicModel
from retarget.urdf_paths import resolve_mesh_path

FloatArray = npt.NDArray[np.float64]
GeometryKind = Literal["visual", "collision"]

#: Vertices within this height of a foot's lowest point belong to its sole [m].
SOLE_BAND = 0.005
#: Frames below a foot spanning less than this give no sole length or width [m].
MIN_FRAME_SOLE = 0.03


@dataclass(frozen=True)
class Sole:
    """The flat rectangle under a foot, in the foot frame.

    Attributes:
        offset: (3,) position of the sole centre in the foot frame [m] (its ``z`` is minus the ankle
            height when the foot frame is level).
        length: extent along the foot frame's x axis (forward) [m].
        width: extent along the foot frame's y axis [m].
    """

    offset: FloatArray
    length: float
    width: float

    def corners(self) -> FloatArray:
        """(4, 3) corners of the sole rectangle in the foot frame [m]: front-left, front-right,
        back-right, back-left."""
        half = np.array([self.length / 2.0, self.width / 2.0, 0.0])
        signs = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]])
        return np.asarray(self.offset, dtype=float) + signs * half


@dataclass(frozen=True)
class SoleMeasurement:
    """A sole measured from link geometry, and where the numbers come from.

    Attributes:
        sole: the measured sole.
        source: human-readable description (geometry kind and files).
    """

    sole: Sole
    source: str


def _origin_transform(element: ET.Element) -> FloatArray:
    """4x4 transform of a URDF ``<origin xyz rpy>`` child of ``element`` (identity if absent)."""
    origin = element.find("origin")
    transform = np.eye(4)
    if origin is None:
        return transform
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    transform[:3, :3] = pin.rpy.rpyToMatrix(rpy[0], rpy[1], rpy[2])
    transform[:3, 3] = xyz
    return transform


#: The rotation taking a COLLADA ``Y_UP`` file's axes to z-up ones ((x, y, z) -> (x, -z, y)).
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _collada_y_up(path: Path) -> bool:
    """Whether ``path`` is a COLLADA file that declares ``<up_axis>Y_UP</up_axis>``."""
    if path.suffix.lower() != ".dae":
        return False
    try:
        with path.open("rb") as file:
            head = file.read(8192)
    except OSError:
        return False
    return b"<up_axis>Y_UP</up_axis>" in head.replace(b" ", b"")


def _shape_points(
    geometry: ET.Element, urdf_path: Path, package_dirs: Sequence[Path]
) -> tuple[FloatArray, str] | None:
    """Points on a URDF ``<geometry>`` in its own frame, and a label; ``None`` if unreadable."""
    shape = next(iter(geometry), None)
    if shape is None:
        return None
    if shape.tag == "box":
        size = np.array([float(v) for v in shape.get("size", "0 0 0").split()])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * size / 2.0, "box"
    if shape.tag == "sphere":
        r = float(shape.get("radius", "0"))
        return np.vstack([np.eye(3) * r, -np.eye(3) * r]), "sphere"
    if shape.tag == "cylinder":
        r, length = float(shape.get("radius", "0")), float(shape.get("length", "0"))
        angles = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
        ring = np.column_stack([r * np.cos(angles), r * np.sin(angles), np.zeros_like(angles)])
        return np.vstack([ring + [0, 0, length / 2], ring - [0, 0, length / 2]]), "cylinder"
    if shape.tag == "mesh":
        path = resolve_mesh_path(shape.get("filename", ""), urdf_path, package_dirs)
        if path is None:
            return None
        try:
            import trimesh

            mesh = trimesh.load(str(path), force="mesh")
            vertices = np.asarray(mesh.vertices, dtype=np.float64)  # type: ignore[attr-defined]
        except Exception:  # noqa: BLE001 - any unreadable mesh is skipped, kinematics needs none
            return None
        if vertices.size == 0:
            return None
        if _collada_y_up(path):  # trimesh keeps a COLLADA file's own axes: made z-up here
            vertices = vertices @ _Y_UP_TO_Z_UP.T
        scale = np.array([float(v) for v in shape.get("scale", "1 1 1").split()])
        return vertices * scale, path.name
    return None


def link_points(
    model: KinematicModel,
    frame: str,
    *,
    kind: GeometryKind,
    package_dirs: Sequence[Path] = (),
) -> tuple[FloatArray, list[str]]:
    """Points of every link rigidly attached to ``frame``'s body, expressed in ``frame`` [m].

    Args:
        model: the robot model (its URDF is read again for the geometry).
        frame: a body frame of the model (e.g. a foot).
        kind: ``"visual"`` or ``"collision"`` geometry.
        package_dirs: extra folders to resolve ``package://`` paths.

    Returns:
        ``(P, labels)``: (M, 3) points (M may be 0 when no geometry could be read) and the names of
        the shapes and files used.
    """
    if model.urdf_path is None:
        return np.zeros((0, 3)), []
    fid = model.frame_id(frame)
    target = model.model.frames[fid]
    frame_in_joint = target.placement
    rigid = {
        f.name: f.placement
        for f in model.model.frames
        if f.parentJoint == target.parentJoint and f.type == pin.FrameType.BODY
    }
    root = ET.fromstring(model.urdf_path.read_text(encoding="utf-8", errors="replace"))
    points: list[FloatArray] = []
    labels: list[str] = []
    for link in root.iter("link"):
        name = link.get("name", "")
        if name not in rigid:
            continue
        link_in_frame = (frame_in_joint.inverse() * rigid[name]).homogeneous
        for element in link.findall(kind):
            geometry = element.find("geometry")
            if geometry is None:
                continue
            shape = _shape_points(geometry, model.urdf_path, package_dirs)
            if shape is None:
                continue
            local, label = shape
            transform = link_in_frame @ _origin_transform(element)
            points.append(local @ transform[:3, :3].T + transform[:3, 3])
            labels.append(f"{name}:{label}")
    if not points:
        return np.zeros((0, 3)), labels
    return np.vstack(points), labels


def measure_sole(
    model: KinematicModel,
    foot_frame: str,
    *,
    package_dirs: Sequence[Path] = (),
) -> SoleMeasurement | None:
    """Measure a foot's sole from its link geometry (visual meshes first, else collision shapes).

    The sole is the lowest part of the geometry in the foot frame (the frame level): the points
    within ``SOLE_BAND`` of the lowest point; the sole rectangle is their bounding box in x-y, at
    the height of the lowest point. Assumes the foot frame's z axis is the foot's up when the sole
    is flat.

    Returns:
        The measurement, or ``None`` when the foot has no readable geometry.
    """
    for kind in ("visual", "collision"):
        points, labels = link_points(model, foot_frame, kind=kind, package_dirs=package_dirs)
        if points.shape[0] < 3:
            continue
        bottom = float(points[:, 2].min())
        band = points[points[:, 2] <= bottom + SOLE_BAND]
        low, high = band[:, :2].min(axis=0), band[:, :2].max(axis=0)
        length, width = float(high[0] - low[0]), float(high[1] - low[1])
        if length <= 0.0 or width <= 0.0:
            continue
        centre = (low + high) / 2.0
        sole = Sole(offset=np.array([centre[0], centre[1], bottom]), length=length, width=width)
        return SoleMeasurement(sole=sole, source=f"{kind} geometry ({', '.join(labels)})")
    return None


def sole_from_frames(model: KinematicModel, foot_frame: str) -> SoleMeasurement | None:
    """A sole from the frames fixed below a foot frame (toe, heel, contact or sole links) when the
    foot has no readable geometry: at the height of the lowest of those at least ``SOLE_BAND``
    below the foot frame; its rectangle is their x-y bounding box, where that is at least
    ``MIN_FRAME_SOLE`` long and wide (else ``length``/``width`` are 0: unknown).

    Returns:
        The measurement, or ``None`` when no frame sits below the foot frame.
    """
    fid = model.frame_id(foot_frame)
    target = model.model.frames[fid]
    inverse = target.placement.inverse()
    below = []
    for frame in model.model.frames:
        kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
        if frame.parentJoint != target.parentJoint or frame.type not in kinds:
            continue
        point = np.asarray((inverse * frame.placement).translation, dtype=float)
        if point[2] < -SOLE_BAND:
            below.append((str(frame.name), point))
    if not below:
        return None
    bottom = min(p[2] for _, p in below)
    low = [(n, p) for n, p in below if p[2] <= bottom + SOLE_BAND]
    points = np.array([p for _, p in low])
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    centre = (lo + hi) / 2.0
    length, width = (float(v) if v >= MIN_FRAME_SOLE else 0.0 for v in hi - lo)
    sole = Sole(offset=np.array([centre[0], centre[1], bottom]), length=length, width=width)
    names = ", ".join(n for n, _ in low)
    return SoleMeasurement(sole=sole, source=f"the frames fixed below the foot ({names})")
