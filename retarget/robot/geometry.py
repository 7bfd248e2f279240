"""Link geometry of a URDF, as points in a robot frame: enough to measure a foot's sole.

Meshes are found as SPEC §3 says: ``package://NAME/rest`` resolves to ``DIR/NAME/rest`` for the
first folder ``DIR`` above the URDF that holds a folder ``NAME`` (or a ``--package-dir`` given here
as ``package_dirs``); plain relative paths are relative to the URDF's folder. Primitive shapes (box,
sphere, cylinder) need no file; a COLLADA mesh that declares ``Y_UP`` is turned z-up (as the
URDF's mesh origins assume: iCub's feet are long forward only so). Nothing here is needed for
kinematics: a missing mesh is skipped.

Where a link has no readable geometry (its meshes absent), its ``<inertial>`` still says where its
mass is and how far it spreads: the *equivalent box* (the uniform box with the same mass, centre of
mass and inertia tensor; its extent along a unit axis ``u`` is ``sqrt(12 u^T C u)`` with the second
moment ``C = (tr(I)/2 - I) / m``) stands for the link (``kind="inertial"``, :func:`sole_from_inertia`).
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
GeometryKind = Literal["visual", "collision", "inertial"]

#: Vertices within this height of a foot's lowest point belong to its sole [m].
SOLE_BAND = 0.005
#: Frames below a foot spanning less than this give no sole length or width [m].
MIN_FRAME_SOLE = 0.03
#: A frame below the foot is a contact point of its sole when its z axis is within ~15° of the
#: foot frame's (a force-sensor frame with z down is none) (cosine).
ALIGNED_COSINE = 0.96
#: A link's inertia is that of a body (not a point mass) when its trace exceeds this [kg m²].
MIN_INERTIA_TRACE = 1e-9
#: Where nothing else says where a sole is, it is this fraction of the leg length (hip to foot
#: frame) below an ankle frame, and this long and wide: the medians of the training robots
#: (``../shared/data/robots`` and the shipped ones, measured from their meshes: ankle height 0.056
#: to 0.145, foot length 0.29 to 0.43 of the leg; width 0.26 to 0.44 of the foot length).
ANKLE_HEIGHT_PER_LEG = 0.07
FOOT_LENGTH_PER_LEG = 0.32
FOOT_WIDTH_PER_LENGTH = 0.38
#: An equivalent box is a foot's when it is at least this many times as long as it is high
#: (a lumped or placeholder inertia, e.g. a sphere's, gives no sole).
MIN_FOOT_FLATNESS = 1.5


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


@dataclass(frozen=True)
class LinkInertia:
    """A link's mass distribution, in some frame.

    Attributes:
        mass: [kg].
        centre: (3,) centre of mass [m].
        second_moment: (3, 3) ``∫ (p - centre)(p - centre)^T dm / mass`` [m²].
    """

    mass: float
    centre: FloatArray
    second_moment: FloatArray

    def extent(self, axis: FloatArray) -> float:
        """Length [m] of the equivalent box along unit vector ``axis``."""
        u = np.asarray(axis, dtype=float)
        return float(np.sqrt(max(12.0 * float(u @ self.second_moment @ u), 0.0)))

    def box_corners(self) -> FloatArray:
        """(8, 3) corners of the equivalent box (along the principal axes) [m]."""
        values, vectors = np.linalg.eigh(self.second_moment)
        half = np.sqrt(np.maximum(12.0 * values, 0.0)) / 2.0
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return np.asarray(self.centre + (signs * half) @ vectors.T, dtype=float)


def _link_inertia(link: ET.Element) -> LinkInertia | None:
    """A link's ``<inertial>`` in the link frame; None without mass or with a point mass's."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass_element, tensor = inertial.find("mass"), inertial.find("inertia")
    try:
        mass = float(mass_element.get("value", "0")) if mass_element is not None else 0.0
        names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        xx, xy, xz, yy, yz, zz = (
            float(tensor.get(n, "0")) if tensor is not None else 0.0 for n in names
        )
    except ValueError:
        return None
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if not (mass > 0.0 and np.isfinite(inertia).all() and np.trace(inertia) > MIN_INERTIA_TRACE):
        return None
    transform = _origin_transform(inertial)
    moment = (np.trace(inertia) / 2.0 * np.eye(3) - inertia) / mass
    rotation = transform[:3, :3]
    return LinkInertia(mass, transform[:3, 3], rotation @ moment @ rotation.T)


def _lumped(parts: list[LinkInertia]) -> LinkInertia:
    """The mass distribution of rigidly joined parts (all in one frame): parallel axes."""
    mass = sum(p.mass for p in parts)
    centre = sum(p.mass * p.centre for p in parts) / mass
    moment = sum(
        p.mass * (p.second_moment + np.outer(p.centre - centre, p.centre - centre)) for p in parts
    )
    return LinkInertia(mass, np.asarray(centre, dtype=float), np.asarray(moment / mass))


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


def z_up_vertices(vertices: FloatArray, path: Path) -> FloatArray:
    """(M, 3) vertices of the mesh file ``path`` as trimesh read them, in z-up axes: a COLLADA
    file that declares ``Y_UP`` turned z-up (trimesh keeps a COLLADA file's own axes; the URDF's
    mesh origins assume z-up: iCub's feet are long forward only so), any other as it is."""
    vertices = np.asarray(vertices, dtype=np.float64)
    return vertices @ _Y_UP_TO_Z_UP.T if _collada_y_up(path) else vertices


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
        vertices = z_up_vertices(vertices, path)
        scale = np.array([float(v) for v in shape.get("scale", "1 1 1").split()])
        return vertices * scale, path.name
    return None


def _rigid_links(model: KinematicModel, frame: str) -> list[tuple[ET.Element, FloatArray]]:
    """The URDF ``<link>`` elements rigidly attached to ``frame``'s body, each with the 4x4
    transform of its link frame in ``frame``."""
    if model.urdf_path is None:
        return []
    target = model.model.frames[model.frame_id(frame)]
    frame_in_joint = target.placement
    rigid = {
        f.name: f.placement
        for f in model.model.frames
        if f.parentJoint == target.parentJoint and f.type == pin.FrameType.BODY
    }
    root = ET.fromstring(model.urdf_path.read_text(encoding="utf-8", errors="replace"))
    return [
        (link, np.asarray((frame_in_joint.inverse() * rigid[link.get("name", "")]).homogeneous))
        for link in root.iter("link")
        if link.get("name", "") in rigid
    ]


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
        kind: ``"visual"`` or ``"collision"`` geometry, or ``"inertial"``: the corners of each
            link's equivalent box (module docstring).
        package_dirs: extra folders to resolve ``package://`` paths.

    Returns:
        ``(P, labels)``: (M, 3) points (M may be 0 when no geometry could be read) and the names of
        the shapes and files used.
    """
    points: list[FloatArray] = []
    labels: list[str] = []
    for link, link_in_frame in _rigid_links(model, frame):
        name = link.get("name", "")
        if kind == "inertial":
            inertia = _link_inertia(link)
            if inertia is not None:
                corners = inertia.box_corners()
                points.append(corners @ link_in_frame[:3, :3].T + link_in_frame[:3, 3])
                labels.append(f"{name}:inertia")
            continue
        for element in link.findall(kind):
            geometry = element.find("geometry")
            if geometry is None:
                continue
            assert model.urdf_path is not None  # _rigid_links found links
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


def body_inertia(model: KinematicModel, frame: str) -> tuple[LinkInertia | None, list[str]]:
    """The mass distribution of the links rigidly attached to ``frame``'s body that have one
    (point masses left out: they say nothing of the shape), in ``frame``; and those links."""
    parts, names = [], []
    for link, link_in_frame in _rigid_links(model, frame):
        inertia = _link_inertia(link)
        if inertia is None:
            continue
        rotation, offset = link_in_frame[:3, :3], link_in_frame[:3, 3]
        moment = rotation @ inertia.second_moment @ rotation.T
        parts.append(LinkInertia(inertia.mass, rotation @ inertia.centre + offset, moment))
        names.append(link.get("name", ""))
    return (_lumped(parts) if parts else None), names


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
    """A sole from the frames fixed below a foot frame (toe, heel, contact or sole links, their z
    axis the foot frame's) when the foot has no readable geometry: at the height of the lowest of
    those at least ``SOLE_BAND`` below the foot frame; its rectangle is their x-y bounding box,
    where that is at least ``MIN_FRAME_SOLE`` long and wide (else ``length``/``width`` are 0: unknown).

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
        relative = inverse * frame.placement
        point = np.asarray(relative.translation, dtype=float)
        if point[2] < -SOLE_BAND and float(relative.rotation[2, 2]) > ALIGNED_COSINE:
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


def sole_from_inertia(model: KinematicModel, foot_frame: str) -> SoleMeasurement | None:
    """A sole from the foot's ``<inertial>`` when it has no readable geometry: the bottom face of
    its equivalent box (module docstring) along the foot frame's axes: centred under the centre of
    mass, as long (x) and wide (y) as the box, at the box's bottom. Only where the box is flat like
    a foot (``MIN_FOOT_FLATNESS`` times as long as high) and its bottom below its centre of mass.

    Returns:
        The measurement, or ``None`` when the foot has no usable inertia.
    """
    inertia, names = body_inertia(model, foot_frame)
    if inertia is None:
        return None
    length, width, height = (inertia.extent(axis) for axis in np.eye(3))
    if length <= 0.0 or width <= 0.0 or length < MIN_FOOT_FLATNESS * height:
        return None
    centre = inertia.centre
    sole = Sole(
        offset=np.array([centre[0], centre[1], centre[2] - height / 2.0]),
        length=length,
        width=width,
    )
    return SoleMeasurement(
        sole=sole,
        source=f"the inertia of {', '.join(names)} (its equivalent box: no readable geometry)",
    )


def sole_at_sole_frame(model: KinematicModel, foot_frame: str) -> SoleMeasurement | None:
    """The sole at the foot frame itself where that frame is a modeller's sole frame: a link
    with no mass, no geometry and no child, fixed more than ``SOLE_BAND`` below the joint that
    carries it (along its own z, which detection chose up). Its length and width are 0 (unknown).

    Returns:
        The measurement, or ``None`` when the foot frame is no such frame.
    """
    fid = model.frame_id(foot_frame)
    frame = model.model.frames[fid]
    if frame.type != pin.FrameType.BODY or model.model.frames[frame.parentFrame].type not in (
        pin.FrameType.FIXED_JOINT,
    ):
        return None
    joint_in_frame = np.asarray(frame.placement.inverse().translation, dtype=float)
    if joint_in_frame[2] < SOLE_BAND:
        return None
    if any(f.parentFrame == fid for f in model.model.frames):
        return None  # something hangs below it: no end frame
    links = [link for link, _ in _rigid_links(model, foot_frame) if link.get("name") == foot_frame]
    if (
        not links
        or any(links[0].find(tag) is not None for tag in ("visual", "collision"))
        or _has_mass(links[0])
    ):
        return None
    sole = Sole(offset=np.zeros(3), length=0.0, width=0.0)
    return SoleMeasurement(
        sole=sole,
        source=(
            f"the foot frame itself (a massless frame {joint_in_frame[2]:.3f} m below the ankle "
            "joint: a sole frame)"
        ),
    )


def _has_mass(link: ET.Element) -> bool:
    """Whether a link's ``<inertial>`` has a positive mass."""
    mass = link.find("inertial/mass")
    try:
        return mass is not None and float(mass.get("value", "0")) > 0.0
    except ValueError:
        return False


def sole_from_leg(leg_length: float) -> SoleMeasurement:
    """A sole guessed from the leg's length alone (nothing else says where it is):
    ``ANKLE_HEIGHT_PER_LEG`` of it below the foot frame, ``FOOT_LENGTH_PER_LEG`` of it long."""
    length = FOOT_LENGTH_PER_LEG * leg_length
    sole = Sole(
        offset=np.array([0.0, 0.0, -ANKLE_HEIGHT_PER_LEG * leg_length]),
        length=length,
        width=FOOT_WIDTH_PER_LENGTH * length,
    )
    return SoleMeasurement(
        sole=sole,
        source=(
            f"the leg length ({leg_length:.3f} m) alone (the training robots' proportions; "
            "[soles] in retarget.toml sets the real sole)"
        ),
    )
