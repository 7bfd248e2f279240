"""A robot's self-collision geometry and the link pairs worth checking (issue 17 item 1).

**Geometry, per link.** The URDF's ``<collision>`` shapes where they cover the body: at least
:data:`COVERAGE_MIN` of the visual mesh's vertices lie within :data:`COVER_TOLERANCE` of them.
Where they cover less (H1's 8 x 16 x 10 cm torso box inside a 20 x 34 x 76 cm torso, G1's 5 mm sole
spheres) or are missing (G1's pelvis, waist and hands), the convex hull of the link's visual
meshes. Every shape is tested as a convex (a primitive, or the hull of a mesh); where two convexes
meet, the exact shapes (the meshes themselves) are tested again (:mod:`retarget.quality.self_collision`).

**Pairs**, chosen the way MoveIt's setup assistant chooses them: every pair of links with geometry,
less the pairs on one rigid body, the adjacent ones (one link's joint is the parent of the
other's), the pairs touching in the default pose (every joint at 0, clipped into its range: MoveIt's
default state, and the zero configuration issue 17 measured from; G1's standing reference pose is
not used because it puts the hands into the hips), and the pairs never in contact over
:data:`NEVER_SAMPLES` random configurations (uniform in the joint ranges, a fixed seed). The robot's
settings (``[self_collision]`` ``add`` / ``drop``) add or drop pairs by link name.

Distances come from coal (installed with pinocchio): signed, negative when two convexes overlap
(the penetration depth, by EPA).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.errors import ConfigurationError
from retarget.quality.link_kinematics import body_frame_trajectories
from retarget.robot.geometry import z_up_vertices
from retarget.robot.kinematics import FramePoses
from retarget.robot.loading import Robot
from retarget.urdf_paths import resolve_mesh_path

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Source = Literal["collision", "visual"]

#: A visual vertex is covered when a collision shape is at most this far from it [m].
COVER_TOLERANCE: Final = 0.01
#: The collision shapes are used when they cover at least this share of the visual vertices [-].
COVERAGE_MIN: Final = 0.9
#: Visual vertices tested for coverage, per link (evenly strided) [-].
COVERAGE_POINTS: Final = 300
#: Random configurations that decide which pairs can never meet [-].
NEVER_SAMPLES: Final = 2000
#: Seed of those configurations.
NEVER_SEED: Final = 17


@dataclass
class Shape:
    """One convex piece of a link, with its exact shape for the re-test.

    Attributes:
        link: the URDF link it belongs to.
        rotation: (3, 3) shape frame in the link frame.
        translation: (3,) shape origin in the link frame [m].
        convex: the convex tested first (a coal primitive, or the convex hull of a mesh).
        vertices: (V, 3) mesh vertices in the shape frame [m] (None for a primitive).
        faces: (F, 3) mesh triangles (None for a primitive).
    """

    link: str
    rotation: FloatArray
    translation: FloatArray
    convex: coal.CollisionGeometry
    vertices: FloatArray | None = None
    faces: IntArray | None = None
    _exact: coal.CollisionGeometry | None = field(default=None, repr=False)

    @property
    def exact(self) -> coal.CollisionGeometry:
        """The exact shape: the mesh (a coal BVH, built on first use) or the primitive."""
        if self.vertices is None or self.faces is None:
            return self.convex
        if self._exact is None:
            bvh = coal.BVHModelOBBRSS()
            bvh.beginModel(int(self.faces.shape[0]), int(self.vertices.shape[0]))
            bvh.addVertices(np.ascontiguousarray(self.vertices, dtype=np.float64))
            bvh.addTriangles(np.ascontiguousarray(self.faces, dtype=np.int64))
            bvh.endModel()
            self._exact = bvh
        return self._exact

    def points(self) -> FloatArray:
        """(M, 3) points bounding the shape, in the link frame [m]."""
        local = self.vertices if self.vertices is not None else _primitive_points(self.convex)
        return np.asarray(local @ self.rotation.T + self.translation, dtype=float)


@dataclass(frozen=True)
class LinkGeometry:
    """The geometry of one link.

    Attributes:
        link: URDF link name (a body frame of the model).
        joint: the pinocchio joint the link moves with.
        source: "collision" (the URDF's collision shapes) or "visual" (the hull of its visual meshes).
        coverage: share of the visual vertices the collision shapes cover (1 without visuals) [-].
        shapes: its convex pieces.
        centre: (3,) bounding-sphere centre in the link frame [m].
        radius: bounding-sphere radius [m].
    """

    link: str
    joint: int
    source: Source
    coverage: float
    shapes: tuple[Shape, ...]
    centre: FloatArray
    radius: float


@dataclass(frozen=True)
class CollisionModel:
    """A robot's self-collision geometry and the pairs to check.

    Attributes:
        robot_name: the robot.
        links: link geometries, by link name.
        pairs: (link, link) pairs checked, each sorted by name.
        excluded: reason ("same body", "adjacent", "touching in the default pose", "never in
            contact", "dropped by the settings") -> the pairs left out for it.
    """

    robot_name: str
    links: dict[str, LinkGeometry]
    pairs: tuple[tuple[str, str], ...]
    excluded: dict[str, tuple[tuple[str, str], ...]]

    def to_report(self) -> dict[str, object]:
        """Where the geometry comes from and how many pairs each rule left out (JSON-ready)."""
        return {
            "links": {
                name: {"source": g.source, "coverage": round(g.coverage, 3)}
                for name, g in self.links.items()
            },
            "pairs_checked": len(self.pairs),
            "pairs_excluded": {reason: len(p) for reason, p in self.excluded.items()},
        }


def collision_model(robot: Robot) -> CollisionModel:
    """The robot's self-collision geometry and pairs (module docstring), cached per robot.

    Raises:
        ConfigurationError: a pair named by the settings is not a pair of links with geometry.
    """
    settings = robot.settings
    add, drop = settings.self_collision_add, settings.self_collision_drop
    key = (
        robot.name,
        str(robot.urdf_path),
        mesh_sources(robot),
        tuple(robot.model.joint_names),
        add,
        drop,
    )
    if key not in _MODELS:
        _MODELS[key] = select_pairs(robot, read_link_geometry(robot), add=add, drop=drop)
    return _MODELS[key]


#: Collision models built in this process, by robot, URDF, meshes read, joints and settings pairs.
_MODELS: dict[tuple[object, ...], CollisionModel] = {}


def mesh_sources(robot: Robot) -> tuple[str, ...]:
    """Where each ``<mesh>`` of the robot's URDF resolves, in document order ("" where it does
    not): what the geometry is read from beside the URDF's own text."""
    urdf = Path(robot.urdf_path)
    root = ET.fromstring(urdf.read_text(encoding="utf-8", errors="replace"))
    out = []
    for mesh in root.iter("mesh"):
        path = resolve_mesh_path(mesh.get("filename", ""), urdf)
        out.append("" if path is None or not Path(path).is_file() else str(Path(path).resolve()))
    return tuple(out)


def _origin(element: ET.Element) -> tuple[FloatArray, FloatArray]:
    """(rotation, translation) of a URDF ``<origin xyz rpy>`` child (identity if absent)."""
    origin = element.find("origin")
    if origin is None:
        return np.eye(3), np.zeros(3)
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return np.asarray(pin.rpy.rpyToMatrix(*rpy)), xyz


def _convex_of(vertices: FloatArray, faces: IntArray) -> coal.Convex:
    points = coal.StdVec_Vec3s()
    for v in vertices:
        points.append(np.asarray(v, dtype=np.float64))
    triangles = coal.StdVec_Triangle()
    for f in faces:
        triangles.append(coal.Triangle(int(f[0]), int(f[1]), int(f[2])))
    return coal.Convex(points, triangles)


def _primitive_points(geometry: coal.CollisionGeometry) -> FloatArray:
    """Points bounding a coal primitive, in its frame (box corners; sphere, cylinder and capsule
    bounding-box corners)."""
    if isinstance(geometry, coal.Box):
        half = np.asarray(geometry.halfSide, dtype=float)
    elif isinstance(geometry, coal.Sphere):
        half = np.full(3, float(geometry.radius))
    elif isinstance(geometry, coal.Cylinder | coal.Capsule):
        r = float(geometry.radius)
        extra = r if isinstance(geometry, coal.Capsule) else 0.0
        half = np.array([r, r, float(geometry.halfLength) + extra])
    else:  # pragma: no cover - only the types built here
        raise TypeError(f"no bounding points for {type(geometry).__name__}")
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return np.asarray(signs * half, dtype=float)


def _load_mesh(element: ET.Element, urdf: Path) -> tuple[FloatArray, IntArray] | None:
    """(vertices, faces) of a ``<mesh>`` (scaled), or None when it cannot be read."""
    path = resolve_mesh_path(element.get("filename", ""), urdf)
    if path is None:
        return None
    try:
        import trimesh

        mesh = trimesh.load(str(path), force="mesh")
        vertices = z_up_vertices(mesh.vertices, path)  # type: ignore[attr-defined]
        faces = np.asarray(mesh.faces, dtype=np.int64)  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 - an unreadable mesh is skipped like a missing one
        return None
    if vertices.shape[0] < 4 or faces.shape[0] == 0:
        return None
    scale = np.array([float(v) for v in element.get("scale", "1 1 1").split()])
    return vertices * scale, faces


def _primitive(shape: ET.Element) -> coal.CollisionGeometry | None:
    def number(key: str) -> float:
        return float(shape.get(key, "0"))

    if shape.tag == "box":
        size = [float(v) for v in shape.get("size", "0 0 0").split()]
        return coal.Box(*size) if min(size) > 0.0 else None
    if shape.tag == "sphere":
        return coal.Sphere(number("radius")) if number("radius") > 0.0 else None
    if shape.tag == "cylinder":
        r, length = number("radius"), number("length")
        return coal.Cylinder(r, length) if r > 0.0 and length > 0.0 else None
    if shape.tag == "capsule":
        r, length = number("radius"), number("length")
        return coal.Capsule(r, length) if r > 0.0 else None
    return None


def _shapes(link: ET.Element, kind: Source, urdf: Path) -> list[Shape]:
    """The link's shapes of one kind, each in the link frame."""
    name = link.get("name", "")
    shapes = []
    for element in link.findall(kind):
        geometry = element.find("geometry")
        shape = next(iter(geometry), None) if geometry is not None else None
        if shape is None:
            continue
        rotation, translation = _origin(element)
        if shape.tag == "mesh":
            mesh = _load_mesh(shape, urdf)
            if mesh is None:
                continue
            vertices, faces = mesh
            shapes.append(Shape(name, rotation, translation, _hull(vertices), vertices, faces))
            continue
        primitive = _primitive(shape)
        if primitive is not None:
            shapes.append(Shape(name, rotation, translation, primitive))
    return shapes


def _hull(vertices: FloatArray) -> coal.Convex:
    import trimesh

    hull = trimesh.Trimesh(vertices=vertices, process=False).convex_hull
    return _convex_of(np.asarray(hull.vertices, dtype=float), np.asarray(hull.faces, np.int64))


def _merged_visual(link: str, visuals: Sequence[Shape]) -> Shape:
    """One shape for all of a link's visuals: their hull, their meshes (primitives as hulls)."""
    vertices, faces, offset = [], [], 0
    for shape in visuals:
        if shape.vertices is not None and shape.faces is not None:
            v, f = shape.vertices, shape.faces
        else:
            v = _primitive_points(shape.convex)
            f = np.asarray(_hull_faces(v), dtype=np.int64)
        vertices.append(v @ shape.rotation.T + shape.translation)
        faces.append(f + offset)
        offset += v.shape[0]
    all_vertices = np.vstack(vertices)
    all_faces = np.vstack(faces)
    return Shape(link, np.eye(3), np.zeros(3), _hull(all_vertices), all_vertices, all_faces)


def _hull_faces(points: FloatArray) -> IntArray:
    import trimesh

    hull = trimesh.Trimesh(vertices=points, process=False).convex_hull
    # hull vertices are a subset of the points: map them back
    index = {tuple(np.round(p, 12)): i for i, p in enumerate(points)}
    mapping = np.array([index[tuple(np.round(p, 12))] for p in hull.vertices])
    return np.asarray(mapping[np.asarray(hull.faces)], dtype=np.int64)


def _coverage(visual: FloatArray, collision: Sequence[Shape]) -> float:
    """Share of the visual points (link frame) within ``COVER_TOLERANCE`` of a collision shape."""
    if visual.shape[0] == 0:
        return 1.0
    stride = max(1, visual.shape[0] // COVERAGE_POINTS)
    points = visual[::stride]
    probe = coal.Sphere(1e-6)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    placed = [(s.convex, coal.Transform3s(s.rotation, s.translation)) for s in collision]
    covered = 0
    for p in points:
        at = coal.Transform3s(np.eye(3), np.asarray(p, dtype=float))
        for geometry, transform in placed:
            result.clear()
            if coal.distance(geometry, transform, probe, at, request, result) <= COVER_TOLERANCE:
                covered += 1
                break
    return covered / points.shape[0]


def read_link_geometry(robot: Robot) -> dict[str, LinkGeometry]:
    """Each link's geometry, chosen between its collision shapes and its visual hull (module
    docstring). Links the reduced model does not know as bodies are skipped."""
    urdf = Path(robot.urdf_path)
    root = ET.fromstring(urdf.read_text(encoding="utf-8", errors="replace"))
    model = robot.model.model
    links = {}
    for link in root.iter("link"):
        name = link.get("name", "")
        if not model.existFrame(name, pin.FrameType.BODY):
            continue
        collision = _shapes(link, "collision", urdf)
        visuals = _shapes(link, "visual", urdf)
        visual = _merged_visual(name, visuals) if visuals else None
        coverage = _coverage(visual.points(), collision) if visual is not None else 1.0
        if collision and (coverage >= COVERAGE_MIN or visual is None):
            shapes, source = tuple(collision), "collision"
        elif visual is not None:
            shapes, source = (visual,), "visual"
        else:
            continue
        points = np.vstack([s.points() for s in shapes])
        low, high = points.min(axis=0), points.max(axis=0)
        centre = (low + high) / 2.0
        radius = float(np.linalg.norm(points - centre, axis=1).max())
        frame = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
        links[name] = LinkGeometry(
            link=name,
            joint=int(frame.parentJoint),
            source=source,  # type: ignore[arg-type]
            coverage=coverage,
            shapes=shapes,
            centre=centre,
            radius=radius,
        )
    return links


def link_poses(
    robot: Robot,
    links: Sequence[str],
    base_positions: FloatArray,
    base_quaternions: FloatArray,
    joint_positions: FloatArray,
) -> dict[str, FramePoses]:
    """World poses of the link frames over K rows (vectorised FK)."""
    return body_frame_trajectories(
        robot.model, base_positions, base_quaternions, joint_positions, links
    )


def sphere_gaps(
    geometry: dict[str, LinkGeometry],
    poses: dict[str, FramePoses],
    pairs: Sequence[tuple[str, str]],
) -> FloatArray:
    """(K, P) distance between the pairs' bounding spheres, less both radii [m] (<= 0: may meet)."""
    centres = {
        name: np.einsum("kij,j->ki", poses[name].rotations, g.centre) + poses[name].positions
        for name, g in geometry.items()
    }
    k = next(iter(poses.values())).positions.shape[0] if poses else 0
    gaps = np.empty((k, len(pairs)))
    for i, (a, b) in enumerate(pairs):
        gaps[:, i] = (
            np.linalg.norm(centres[a] - centres[b], axis=1)
            - geometry[a].radius
            - geometry[b].radius
        )
    return gaps


def _placements(
    g: LinkGeometry, rotation: FloatArray, position: FloatArray
) -> list[tuple[Shape, coal.Transform3s]]:
    return [
        (s, coal.Transform3s(rotation @ s.rotation, rotation @ s.translation + position))
        for s in g.shapes
    ]


def pair_distance(
    a: LinkGeometry,
    a_pose: tuple[FloatArray, FloatArray],
    b: LinkGeometry,
    b_pose: tuple[FloatArray, FloatArray],
) -> float:
    """Signed distance between two links' convex pieces at one pose each [m] (< 0: overlap)."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    best = np.inf
    for sa, ta in _placements(a, *a_pose):
        for sb, tb in _placements(b, *b_pose):
            result.clear()
            best = min(best, float(coal.distance(sa.convex, ta, sb.convex, tb, request, result)))
    return float(best)


def exact_distance(
    a: LinkGeometry,
    a_pose: tuple[FloatArray, FloatArray],
    b: LinkGeometry,
    b_pose: tuple[FloatArray, FloatArray],
) -> float:
    """Distance between two links' exact shapes (meshes, primitives) at one pose each [m]
    (0 where they intersect; slower than :func:`pair_distance`)."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    best = np.inf
    for sa, ta in _placements(a, *a_pose):
        for sb, tb in _placements(b, *b_pose):
            result.clear()
            best = min(best, float(coal.distance(sa.exact, ta, sb.exact, tb, request, result)))
    return float(best)


def sampled_configurations(robot: Robot, count: int, seed: int) -> FloatArray:
    """(count, J) joint positions uniform in the joint ranges (infinite ranges: +-pi)."""
    limits = robot.model.limits
    low = np.maximum(np.asarray(limits.lower, dtype=float), -np.pi)
    high = np.minimum(np.asarray(limits.upper, dtype=float), np.pi)
    rng = np.random.default_rng(seed)
    return np.asarray(rng.uniform(low, high, size=(count, low.size)), dtype=float)


def _sorted_pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def select_pairs(
    robot: Robot,
    links: dict[str, LinkGeometry],
    *,
    add: Sequence[Sequence[str]] = (),
    drop: Sequence[Sequence[str]] = (),
    samples: int = NEVER_SAMPLES,
    seed: int = NEVER_SEED,
) -> CollisionModel:
    """The pairs to check (module docstring).

    Raises:
        ConfigurationError: an ``add`` / ``drop`` pair names a link without geometry.
    """
    model = robot.model.model
    names = sorted(links)
    excluded: dict[str, list[tuple[str, str]]] = {
        "same body": [],
        "adjacent": [],
        "touching in the default pose": [],
        "never in contact": [],
        "dropped by the settings": [],
    }
    candidates = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ja, jb = links[a].joint, links[b].joint
            if ja == jb:
                excluded["same body"].append((a, b))
            elif int(model.parents[ja]) == jb or int(model.parents[jb]) == ja:
                excluded["adjacent"].append((a, b))
            else:
                candidates.append((a, b))

    k = robot.model.limits.lower.size
    default = np.clip(np.zeros(k), robot.model.limits.lower, robot.model.limits.upper)
    theta = np.vstack([default, sampled_configurations(robot, samples, seed)])
    base_p = np.zeros((theta.shape[0], 3))
    base_q = np.tile([0.0, 0.0, 0.0, 1.0], (theta.shape[0], 1))
    poses = link_poses(robot, names, base_p, base_q, theta)
    gaps = sphere_gaps(links, poses, candidates)

    def pose(name: str, row: int) -> tuple[FloatArray, FloatArray]:
        return poses[name].rotations[row], poses[name].positions[row]

    kept = []
    for i, (a, b) in enumerate(candidates):
        if gaps[0, i] <= 0.0 and pair_distance(links[a], pose(a, 0), links[b], pose(b, 0)) <= 0.0:
            excluded["touching in the default pose"].append((a, b))
            continue
        rows = np.flatnonzero(gaps[1:, i] <= 0.0) + 1
        if any(
            pair_distance(links[a], pose(a, row), links[b], pose(b, row)) <= 0.0 for row in rows
        ):
            kept.append((a, b))
        else:
            excluded["never in contact"].append((a, b))

    for pair in add:
        a, b = _named_pair(pair, links, "add")
        if (a, b) not in kept:
            kept.append((a, b))
        for reason in excluded.values():
            if (a, b) in reason:
                reason.remove((a, b))
    for pair in drop:
        a, b = _named_pair(pair, links, "drop")
        if (a, b) in kept:
            kept.remove((a, b))
            excluded["dropped by the settings"].append((a, b))
    return CollisionModel(
        robot_name=robot.name,
        links=links,
        pairs=tuple(sorted(kept)),
        excluded={reason: tuple(p) for reason, p in excluded.items()},
    )


def _named_pair(pair: Sequence[str], links: dict[str, LinkGeometry], key: str) -> tuple[str, str]:
    if len(pair) != 2:
        raise ConfigurationError(f"[self_collision] {key}: a pair is two link names, got {pair!r}")
    for name in pair:
        if name not in links:
            raise ConfigurationError(
                f"[self_collision] {key}: '{name}' is not a link with geometry "
                f"(links: {', '.join(sorted(links)[:8])}, ...)"
            )
    return _sorted_pair(str(pair[0]), str(pair[1]))
