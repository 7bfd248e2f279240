"""Self-collision avoidance in the IK step (issue 17 item 2): capsules fitted to the self-collision
measure's link geometry, and a velocity damper between every pair the measure checks.

**Capsules.** Per link, one capsule (a segment plus a radius, in the link's frame) covering every
point of the measure's geometry (``retarget.quality.collision_model``: the URDF's collision shapes,
or the hull of the visual meshes): its axis the principal direction of those points (PCA about
their mean), its radius the largest distance of a point from that axis, its ends as close together
as covering allows. The compiled step evaluates a capsule pair in closed form
(``retarget/ik/native/collide.cpp``).

**Pairs.** The measure's own choice (adjacent, touching in the default pose and never-meeting pairs
left out; the robot settings' ``[self_collision]`` ``add`` / ``drop``). A capsule covers its link, so
it is fatter than the link: a pair whose capsules are closer than ``d_s`` in the robot's reference
pose may come closer than it stands there by the larger of :data:`REFERENCE_MARGIN` and how far
its convex pieces stand beyond ``d_s`` (:func:`checked_pairs`), and a pair already overlapping by
more than :data:`DEEPEST_OVERLAP` there is left out (its capsules say nothing of its meshes). A
pair moved relative to itself by at most :data:`SAMPLED_JOINTS_MAX` joints (an elbow and a
shoulder link, fitted fat around the joint between them) keeps its capsules only as far apart as
they stand where its exact shapes first meet, found on a grid over those joints
(:func:`contact_clearances`), and is left out where they never meet.

**Levels.** A pair of links on two different legs (links moved by the joints between the root and
one foot, and the other's) is soft (level 2): the feet, hard, set how the two legs stand relative
to each other, so such a damper could only make level 1 infeasible; it shapes the legs where the
feet leave room (:func:`leg_pair`). Every other pair is hard, the root body against a leg and a
leg against itself included: their relative pose is one leg's joints, which the free-floating
root can change with the feet where they are (soft, JVRC-1's pelvis met its hip-yaw links on
8-12 % of the rows of a turning walk and CMU 131_01). Where the hard dampers and the feet cannot
all be met on a step, the dampers give way for that step (``retarget/ik/native/decoupled.cpp``),
not the feet: each row with a slack of its own, heavily weighted, so only the pairs in level 1's
way give way, and only as far as it needs (all at once, LAFAN1 -> JVRC-1's pelvis met its hip-yaw
links on 871 rows, 110 so).

**The first row.** The settle onto frame 0's targets ends with Newton iterations on the soft tasks,
which know no dampers; :func:`parted_correction` keeps each of them within the dampers' gap rows
(G1's hand went 95 mm into its hip on CMU 01_01's first row).

**Stored.** Reading the link geometry takes seconds (meshes, hulls, 2,000 sampled poses), so the
capsules, pairs, reference gaps and each link's support table (:func:`link_support`: what the
capsule check of every run proves links apart with) of a robot are kept in ``capsules.json``
beside its settings file (written by ``python -m retarget.capsules ROBOT``), used while its key
(the URDF's SHA-256, the model's joints, the settings' add / drop pairs, the reference
configuration) matches; else they are fitted anew.

The settings: ``[self_collision]`` ``dampers`` (default true), ``influence`` (``d_i``, default
:data:`DEFAULT_INFLUENCE`), ``security`` (``d_s``, default :data:`DEFAULT_SECURITY`) [m].
"""

from __future__ import annotations

import hashlib
import json
import sys
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import FEET
from retarget.ik.constraints import CapsulePairDamper, segment_distance
from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK
from retarget.quality.collision_model import (
    CollisionModel,
    LinkGeometry,
    collision_model,
    exact_distance,
    link_poses,
    mesh_sources,
    pair_distance,
)
from retarget.quality.support_bounds import support_bounds, support_table
from retarget.robot.loading import Robot

FloatArray = npt.NDArray[np.float64]

#: Influence distance d_i of the self-collision dampers [m].
DEFAULT_INFLUENCE: Final = 0.05
#: Security distance d_s of the self-collision dampers [m].
DEFAULT_SECURITY: Final = 0.005
#: Damping ξ: the approach speed allowed at d = d_i [m/s]; with ξ ε >= d_i − d_s (ε = 1/30 s) the
#: gap row binds before the T row, so no step is lengthened only to let two links approach.
DAMPING: Final = 2.0
#: A pair closer than d_s in the reference pose keeps this much less than it stands at [m].
REFERENCE_MARGIN: Final = 0.005
#: Support tables are stored rounded up to 1 / this [m] (10 um).
SUPPORT_STORED: Final = 1e5
#: A pair whose capsules overlap more than this in the reference pose is left out [m].
DEEPEST_OVERLAP: Final = 0.05
#: A pair whose relative pose is this many joints or fewer is bounded where its exact shapes meet
#: (:func:`contact_clearances`) [-].
SAMPLED_JOINTS_MAX: Final = 2
#: Grid positions per joint over which such a pair's contacts are found [-].
GRID_STEPS: Final = 61
#: Exact shapes this close are in contact [m].
EXACT_CONTACT: Final = 1e-6
#: Weight of a two-leg pair's soft damper (:func:`leg_pair`): its slack costs this many times a
#: soft task's metre of error [-]. At 1 the soft tasks pulled LAFAN1 -> JVRC-1's knees and thighs
#: through each other (the legs crossed by up to 15 cm on 2 % of the rows).
LEG_PAIR_WEIGHT: Final = 1e2


@dataclass(frozen=True)
class Capsule:
    """A segment and a radius in a link's frame.

    Attributes:
        link: the link (a frame of the model).
        segment: (2, 3) axis ends in the link frame [m].
        radius: [m].
    """

    link: str
    segment: FloatArray
    radius: float


def fit_capsule(link: str, points: FloatArray) -> Capsule:
    """The capsule covering ``points`` ((M, 3) in the link frame [m]) along their principal axis."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = points.mean(axis=0)
    rel = points - centre
    _, _, vt = np.linalg.svd(rel, full_matrices=False)
    axis = vt[0]
    along = rel @ axis
    radial = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    radius = float(radial.max())
    # a point is covered when the segment reaches within sqrt(r² − ρ²) of its projection
    reach = np.sqrt(np.maximum(radius**2 - radial**2, 0.0))
    top = float(np.max(along - reach))
    bottom = float(np.min(along + reach))
    lo, hi = min(top, bottom), max(top, bottom)
    return Capsule(link, np.array([centre + lo * axis, centre + hi * axis]), radius)


def link_capsule(geometry: LinkGeometry) -> Capsule:
    """The capsule covering every shape of one link of the measure's geometry."""
    return fit_capsule(geometry.link, np.vstack([s.points() for s in geometry.shapes]))


def link_support(geometry: LinkGeometry, capsule: Capsule) -> FloatArray:
    """The support table of one link's geometry about its capsule's axis midpoint
    (:func:`retarget.quality.support_bounds.support_table`) [m]."""
    points = np.vstack([s.points() for s in geometry.shapes])
    return support_table(points, capsule.segment.mean(axis=0))


@dataclass(frozen=True)
class RobotCapsules:
    """A robot's capsules and the pairs to keep apart.

    Attributes:
        capsules: by link name.
        pairs: (link, link) pairs, as the self-collision measure chooses them.
        reference_gaps: pair -> the measure's distance between its links' convex pieces in the
            robot's reference pose [m], for the pairs whose capsules stand within
            :data:`DEFAULT_INFLUENCE` there.
        contact_clearances: pair -> the capsule clearance where its exact shapes first meet
            (:func:`contact_clearances`) [m]; None: they never meet. Only the pairs of at most
            :data:`SAMPLED_JOINTS_MAX` joints.
        supports: by link name, the support table of its geometry about its capsule's axis
            midpoint (:func:`link_support`) [m]; the capsule check proves links apart with them
            where their capsules overlap (empty: a file written before them).
    """

    capsules: dict[str, Capsule]
    pairs: tuple[tuple[str, str], ...]
    reference_gaps: dict[tuple[str, str], float]
    contact_clearances: dict[tuple[str, str], float | None] = field(default_factory=dict)
    supports: dict[str, FloatArray] = field(default_factory=dict)


def fitted_capsules(robot: Robot, collisions: CollisionModel | None = None) -> RobotCapsules:
    """Capsules fitted to the measure's geometry, its pairs and their convex gaps in the
    reference pose (slow: reads every mesh)."""
    collisions = collision_model(robot) if collisions is None else collisions
    capsules = {name: link_capsule(g) for name, g in collisions.links.items()}
    standing = _capsule_clearances(robot, capsules, collisions.pairs)
    q = robot.reference_configuration
    names = sorted(collisions.links)
    poses = link_poses(
        robot, names, q[None, :3], q[None, 3:7], robot.model.joint_positions(q)[None]
    )
    gaps = {}
    for (a, b), clearance in zip(collisions.pairs, standing, strict=True):
        if clearance < DEFAULT_INFLUENCE:
            at_a = (poses[a].rotations[0], poses[a].positions[0])
            at_b = (poses[b].rotations[0], poses[b].positions[0])
            gaps[(a, b)] = pair_distance(collisions.links[a], at_a, collisions.links[b], at_b)
    supports = {name: link_support(g, capsules[name]) for name, g in collisions.links.items()}
    return RobotCapsules(
        capsules,
        collisions.pairs,
        gaps,
        contact_clearances(robot, collisions, capsules),
        supports,
    )


def relative_joints(robot: Robot, a: str, b: str) -> frozenset[int]:
    """The joints (pinocchio indices) that move link ``a`` relative to link ``b``: those on the
    path between them, the free-flyer root left out."""
    model = robot.model.model

    def chain(name: str) -> set[int]:
        joints = set()
        j = int(model.frames[model.getFrameId(name, pin.FrameType.BODY)].parentJoint)
        while j > 0:  # 0: the universe
            if model.joints[j].shortname() != "JointModelFreeFlyer":
                joints.add(j)
            j = int(model.parents[j])
        return joints

    return frozenset(chain(a) ^ chain(b))


def contact_clearances(
    robot: Robot,
    collisions: CollisionModel,
    capsules: dict[str, Capsule],
    *,
    steps: int = GRID_STEPS,
) -> dict[tuple[str, str], float | None]:
    """Per pair moved relative to each other by at most :data:`SAMPLED_JOINTS_MAX` joints, the
    largest capsule clearance where the pair's exact shapes meet [m] (None: they never meet),
    over a grid of ``steps`` positions per joint across those joints' ranges, raised by the
    largest change of the clearance between neighbouring grid positions (what the grid may miss).

    Capsules fitted around a joint overlap where the meshes do not: HighTorque Hi's elbow and
    shoulder-roll capsules (two joints apart) overlap 10-70 mm wherever the elbow bends, their
    meshes 15 mm apart until it bends past 1.8 rad, and a damper at ``d_s`` stopped the elbow at
    0.7 rad. A damper keeping the capsules this much apart (plus ``d_s``, :func:`checked_pairs`)
    keeps the meshes apart and lets the joints move where they do not meet. Over more joints a
    grid is too costly to say so; those pairs keep ``d_s``.
    """
    model = robot.model.model
    names = list(robot.model.joint_names)
    limits = robot.model.limits
    low = np.maximum(np.asarray(limits.lower, dtype=float), -np.pi)
    high = np.minimum(np.asarray(limits.upper, dtype=float), np.pi)
    rest = np.clip(np.zeros(len(names)), low, high)
    out: dict[tuple[str, str], float | None] = {}
    for a, b in collisions.pairs:
        joints = relative_joints(robot, a, b)
        if not 0 < len(joints) <= SAMPLED_JOINTS_MAX:
            continue
        columns = [
            names.index(str(model.names[j])) for j in sorted(joints) if model.names[j] in names
        ]
        if len(columns) != len(joints):
            continue  # a joint of more than one coordinate: not gridded
        axes = [np.linspace(low[c], high[c], steps) for c in columns]
        mesh = np.meshgrid(*axes, indexing="ij")
        theta = np.tile(rest, (mesh[0].size, 1))
        for c, values in zip(columns, mesh, strict=True):
            theta[:, c] = values.ravel()
        k = theta.shape[0]
        poses = link_poses(
            robot, [a, b], np.zeros((k, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (k, 1)), theta
        )
        ends = {
            n: np.einsum("kij,nj->kni", poses[n].rotations, capsules[n].segment)
            + poses[n].positions[:, None, :]
            for n in (a, b)
        }
        clearance = segment_distances(ends[a], ends[b]) - capsules[a].radius - capsules[b].radius
        grid = clearance.reshape(mesh[0].shape)
        step = max(
            (float(np.abs(np.diff(grid, axis=i)).max()) for i in range(grid.ndim)), default=0.0
        )
        ga, gb = collisions.links[a], collisions.links[b]
        found: float | None = None
        # the exact shapes meet only where their convex pieces do; the first such pose in
        # decreasing capsule clearance is the largest clearance at contact
        for row in np.argsort(-clearance, kind="stable"):
            at_a = (poses[a].rotations[row], poses[a].positions[row])
            at_b = (poses[b].rotations[row], poses[b].positions[row])
            if pair_distance(ga, at_a, gb, at_b) > EXACT_CONTACT:
                continue
            if exact_distance(ga, at_a, gb, at_b) <= EXACT_CONTACT:
                found = float(clearance[row]) + step
                break
        out[(a, b)] = found
    return out


def _capsule_clearances(
    robot: Robot, capsules: dict[str, Capsule], pairs: tuple[tuple[str, str], ...]
) -> FloatArray:
    """(P,) the pairs' capsule clearance in the robot's reference pose [m]."""
    model: KinematicModel = robot.model
    model.update(robot.reference_configuration)
    out = []
    for a, b in pairs:
        ca, cb = capsules[a], capsules[b]
        pa, pb = model.frame_pose(model.frame_id(a)), model.frame_pose(model.frame_id(b))
        d = segment_distance(
            pa.translation + ca.segment @ pa.rotation.T, pb.translation + cb.segment @ pb.rotation.T
        )
        out.append(d - (ca.radius + cb.radius))
    return np.asarray(out, dtype=float)


def _key(robot: Robot) -> str:
    settings = robot.settings
    text = json.dumps(
        [
            hashlib.sha256(Path(robot.urdf_path).read_bytes()).hexdigest(),
            list(robot.model.joint_names),
            [list(p) for p in settings.self_collision_add],
            [list(p) for p in settings.self_collision_drop],
            np.round(robot.reference_configuration, 9).tolist(),
        ]
    )
    return hashlib.sha256(text.encode()).hexdigest()


def stored_path(robot: Robot) -> Path | None:
    """Where the robot's capsules are stored (beside its settings file), None without one."""
    source = robot.settings.source
    return None if source is None else Path(source).parent / "capsules.json"


def write_capsules(robot: Robot, path: Path) -> RobotCapsules:
    """Fit the robot's capsules and store them at ``path`` (JSON)."""
    fitted = fitted_capsules(robot)
    document = {
        "key": _key(robot),
        "capsules": {
            name: {"segment": np.round(c.segment, 6).tolist(), "radius": round(c.radius, 6)}
            for name, c in sorted(fitted.capsules.items())
        },
        "pairs": [list(p) for p in fitted.pairs],
        "reference_gaps": [
            [a, b, round(g, 6)] for (a, b), g in sorted(fitted.reference_gaps.items())
        ],
        "contact_clearances": [
            [a, b, None if c is None else round(c, 6)]
            for (a, b), c in sorted(fitted.contact_clearances.items())
        ],
    }
    # rounded up (still upper bounds of the support function), one line per link
    tables = {
        name: json.dumps((np.ceil(t.ravel() * SUPPORT_STORED) / SUPPORT_STORED).tolist())
        for name, t in sorted(fitted.supports.items())
    }
    document["supports"] = {name: f"@{name}@" for name in tables}
    text = json.dumps(document, indent=1)
    for name, values in tables.items():
        text = text.replace(json.dumps(f"@{name}@"), values)
    path.write_text(text + "\n")
    return fitted


#: Capsules used in this process, by key, stored path and where the URDF's meshes resolve (a
#: mesh-less copy of a URDF has the same text and no stored file, not the same capsules).
_LOADED: dict[tuple[str, str, tuple[str, ...]], RobotCapsules] = {}


#: robot_capsules of the Robot objects asked about, by identity: a batch worker converts clip
#: after clip with one Robot, and the key (its URDF's meshes) took ~30 ms to build per clip.
_OF_ROBOT: dict[int, tuple[weakref.ref[Robot], RobotCapsules]] = {}


def robot_capsules(robot: Robot) -> RobotCapsules:
    """The robot's capsules and pairs: stored ones when their key matches, else fitted."""
    known = _OF_ROBOT.get(id(robot))
    if known is not None and known[0]() is robot:
        return known[1]
    capsules = _robot_capsules(robot)
    _OF_ROBOT[id(robot)] = (weakref.ref(robot), capsules)
    return capsules


def _robot_capsules(robot: Robot) -> RobotCapsules:
    key = _key(robot)
    path = stored_path(robot)
    cache = (key, str(path), mesh_sources(robot))
    if cache in _LOADED:
        return _LOADED[cache]
    fitted: RobotCapsules | None = None
    if path is not None and path.is_file():
        document = json.loads(path.read_text())
        if document.get("key") == key:
            fitted = RobotCapsules(
                {
                    name: Capsule(name, np.asarray(c["segment"], dtype=float), float(c["radius"]))
                    for name, c in document["capsules"].items()
                },
                tuple((str(a), str(b)) for a, b in document["pairs"]),
                {(str(a), str(b)): float(g) for a, b, g in document.get("reference_gaps", [])},
                {
                    (str(a), str(b)): None if c is None else float(c)
                    for a, b, c in document.get("contact_clearances", [])
                },
                {
                    str(name): _support_of(values)
                    for name, values in document.get("supports", {}).items()
                },
            )
    if fitted is None:
        fitted = fitted_capsules(robot)
    _LOADED[cache] = fitted
    return fitted


def _support_of(values: list[float]) -> FloatArray:
    """A stored support table, (6, n + 1, n + 1) from its flat list."""
    table = np.asarray(values, dtype=float)
    side = int(round(np.sqrt(table.size / 6)))
    return table.reshape(6, side, side)


@dataclass(frozen=True)
class CheckedPairs:
    """The pairs the dampers and the check of every run keep apart, with their capsules.

    Attributes:
        capsules: by link name.
        pairs: (link, link) pairs: the measure's pairs less those whose capsules overlap more
            than :data:`DEEPEST_OVERLAP` in the reference pose.
        reference_distance: (P,) the pairs' capsule clearance in the reference pose [m].
        floors: (P,) the clearance each pair's damper keeps (its security distance) [m].
        supports: by link name, its support table (:attr:`RobotCapsules.supports`) [m].
    """

    capsules: dict[str, Capsule]
    pairs: tuple[tuple[str, str], ...]
    reference_distance: FloatArray
    floors: FloatArray
    supports: dict[str, FloatArray] = field(default_factory=dict)


def checked_pairs(
    robot: Robot, capsules: RobotCapsules | None = None, *, security: float | None = None
) -> CheckedPairs:
    """The robot's pairs to keep apart (module docstring), their reference clearance and the
    clearance their dampers keep (``security``: ``d_s`` [m], the robot settings' by default).

    A pair standing closer than ``d_s`` + :data:`REFERENCE_MARGIN` in the reference pose keeps
    its standing clearance less :data:`REFERENCE_MARGIN`; a pair of the root and a leg link or of
    two links of one leg (:func:`one_leg_pair`) less the larger of that and how far its convex
    pieces stand beyond ``d_s`` there: the capsules cover the links, so they overlap where the
    links are apart (H1's pelvis and thigh capsules by 18 mm, their convexes 38 mm apart), and a
    hard damper that held them where they stand held H1's hips still (one level-1 fallback on
    LAFAN1, pose 12.3 -> 20.8 deg on a turning walk). Not for the other pairs: a hand's or an
    elbow's capsule against the body overstates the gap at the reference by 50-86 mm on G1, and
    by far less where the hand reaches the hip (G1's rows in contact 2.1 -> 6.8 % with it).

    A pair of few joints (:func:`contact_clearances`) keeps at most its capsule clearance where
    its exact shapes first meet plus ``d_s``, and is left out where they never meet.
    """
    fitted = robot_capsules(robot) if capsules is None else capsules
    d_s = robot.settings.self_collision_security if security is None else security
    standing = _capsule_clearances(robot, fitted.capsules, fitted.pairs)
    legs = leg_joints(robot)
    kept, distances, floors = [], [], []
    for pair, d in zip(fitted.pairs, standing, strict=True):
        if d < -DEEPEST_OVERLAP:
            continue
        floor = d_s
        if pair in fitted.contact_clearances:
            at_contact = fitted.contact_clearances[pair]
            if at_contact is None:
                continue  # the exact shapes never meet over its joints' ranges
            floor = min(d_s, at_contact + d_s)
        if d < d_s + REFERENCE_MARGIN:
            allowance = REFERENCE_MARGIN
            if one_leg_pair(robot, pair, legs) and pair in fitted.reference_gaps:
                allowance = max(0.0, fitted.reference_gaps[pair] - d_s)
            floor = min(floor, float(d) - allowance)
        kept.append(pair)
        distances.append(float(d))
        floors.append(floor)
    return CheckedPairs(
        fitted.capsules,
        tuple(kept),
        np.asarray(distances),
        np.asarray(floors, dtype=float),
        fitted.supports,
    )


def capsule_dampers(
    robot: Robot,
    *,
    influence: float = DEFAULT_INFLUENCE,
    security: float = DEFAULT_SECURITY,
    capsules: RobotCapsules | None = None,
) -> list[CapsulePairDamper]:
    """One damper per checked pair (:func:`checked_pairs`, module docstring), its security
    distance the pair's floor and its influence distance that plus ``influence − security``."""
    checked = checked_pairs(robot, capsules, security=security)
    model: KinematicModel = robot.model
    capsules_of = checked.capsules
    legs = leg_joints(robot)
    dampers = []
    for (a, b), floor in zip(checked.pairs, checked.floors, strict=True):
        damper = CapsulePairDamper(
            f"self_collision:{a}:{b}",
            model,
            a,
            b,
            capsules_of[a].segment,
            capsules_of[b].segment,
            capsules_of[a].radius,
            capsules_of[b].radius,
            influence_distance=influence,
            security_distance=security,
            damping=DAMPING,
        )
        if floor != security:
            damper.security_distance = float(floor)
            damper.influence_distance = float(floor) + (influence - security)
        if leg_pair(robot, damper, legs):
            damper.scale = float(np.sqrt(LEG_PAIR_WEIGHT))
        dampers.append(damper)
    return dampers


def parted_correction(ik: PrioritizedIK, q: FloatArray, delta: FloatArray) -> FloatArray | None:
    """The correction nearest ``delta`` (a tangent at ``q``) that keeps level 1's inequalities at
    the same instant (``T = 0``: each damper's gap row ``−J_d δ ≤ d − d_s``, which parts a pair
    already closer) and level 1's change ``J₁ δ``: the settle's Newton iterations onto frame 0's
    soft targets, which ignore the dampers, made to respect them. None: no such correction."""
    rows = ik.compiled.rows(q, 1, 1.0)
    gap = rows.b == 0.0  # the T rows bound the approach speed: at T = 0 they say nothing more
    if not np.any(gap):
        return delta
    if bool(np.all(rows.A[gap] @ delta <= rows.c[gap] + 1e-12)):
        return delta
    import qpsolvers  # here: ~0.4 s to import (scipy.sparse), and most runs never get here

    solution = qpsolvers.solve_qp(
        np.eye(delta.size),
        -np.asarray(delta, dtype=float),
        G=rows.A[gap],
        h=rows.c[gap],
        A=rows.J if rows.J.size else None,
        b=rows.J @ delta if rows.J.size else None,
        solver="daqp",
    )
    return None if solution is None else np.asarray(solution, dtype=float)


def segment_distances(a: FloatArray, b: FloatArray) -> FloatArray:
    """(N,) distance between segments ``a[n]`` and ``b[n]``, (N, 2, 3) each [m] (Ericson's closed
    form, vectorised; :func:`retarget.ik.constraints.segment_distance` for one pair)."""
    d1 = a[:, 1] - a[:, 0]
    d2 = b[:, 1] - b[:, 0]
    r = a[:, 0] - b[:, 0]
    aa = np.einsum("ni,ni->n", d1, d1)
    ee = np.einsum("ni,ni->n", d2, d2)
    bb = np.einsum("ni,ni->n", d1, d2)
    c = np.einsum("ni,ni->n", d1, r)
    f = np.einsum("ni,ni->n", d2, r)
    tiny = 1e-18
    safe_aa = np.where(aa > tiny, aa, 1.0)
    safe_ee = np.where(ee > tiny, ee, 1.0)
    denom = aa * ee - bb * bb
    parallel = denom <= tiny * aa * ee
    s = np.where(parallel, 0.0, np.clip((bb * f - c * ee) / np.where(parallel, 1.0, denom), 0, 1))
    t = (bb * s + f) / safe_ee
    below, above = t < 0.0, t > 1.0
    s = np.where(below, np.clip(-c / safe_aa, 0.0, 1.0), s)
    s = np.where(above, np.clip((bb - c) / safe_aa, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments (points)
    point_a, point_b = aa <= tiny, ee <= tiny
    s = np.where(point_a, 0.0, s)
    t = np.where(point_a & ~point_b, np.clip(f / safe_ee, 0.0, 1.0), t)
    s = np.where(point_b & ~point_a, np.clip(-c / safe_aa, 0.0, 1.0), s)
    t = np.where(point_b, 0.0, t)
    closest = r + s[:, None] * d1 - t[:, None] * d2
    return np.asarray(np.linalg.norm(closest, axis=1), dtype=float)


def leg_joints(robot: Robot) -> tuple[frozenset[int], ...]:
    """Per foot, the joints between the root and it (pinocchio joint indices), less the joints
    the feet share (none on a humanoid)."""
    model = robot.model.model
    chains = []
    for foot in FEET:
        if foot not in robot.frames:
            continue
        joints: set[int] = set()
        j = int(model.frames[robot.model.frame_id(robot.frames[foot])].parentJoint)
        while j > 1:  # 0: the universe, 1: the free-flyer root
            joints.add(j)
            j = int(model.parents[j])
        chains.append(joints)
    shared = set.intersection(*chains) if chains else set()
    return tuple(frozenset(c - shared) for c in chains)


def one_leg_pair(robot: Robot, pair: tuple[str, str], legs: tuple[frozenset[int], ...]) -> bool:
    """Both links of ``pair`` are the root body or links of one and the same leg: their relative
    pose is that leg's joints alone."""
    model = robot.model.model
    joints = [
        int(model.frames[model.getFrameId(name, pin.FrameType.BODY)].parentJoint) for name in pair
    ]
    return any(all(j == 1 or j in leg for j in joints) for leg in legs) and joints[0] != joints[1]


def leg_pair(robot: Robot, damper: CapsulePairDamper, legs: tuple[frozenset[int], ...]) -> bool:
    """The damper's links are on two different legs (module docstring): their relative pose
    depends on where the two feet stand, which level 1 sets."""
    frames = robot.model.model.frames
    joints = (int(frames[damper.frame_id].parentJoint), int(frames[damper.frame_b_id].parentJoint))
    sides = [{i for i, leg in enumerate(legs) if j in leg} for j in joints]
    return bool(sides[0]) and bool(sides[1]) and not (sides[0] & sides[1])


def self_collision_dampers(robot: Robot) -> list[CapsulePairDamper]:
    """The robot's self-collision dampers as its settings ask (none when ``[self_collision]``
    ``dampers = false``, or for a robot without link geometry)."""
    settings = robot.settings
    if not settings.self_collision_dampers:
        return []
    fitted = robot_capsules(robot)
    if not fitted.pairs:
        return []
    return capsule_dampers(
        robot,
        influence=settings.self_collision_influence,
        security=settings.self_collision_security,
        capsules=fitted,
    )


#: A footprint's side this close to its sole's is the sole's [m] (:func:`foot_footprints`).
FOOTPRINT_ROUNDING: Final = 5e-4
#: The six axis directions of a foot frame whose support bounds give its footprint box [-].
_AXES: Final = np.vstack([np.eye(3), -np.eye(3)])


def foot_footprints(robot: Robot) -> dict[str, FloatArray]:
    """Per foot body (:data:`retarget.body.FEET`), its footprint: (4, 3) the corners of the
    rectangle bounding, seen from above (the foot frame's x-y), its sole and the geometry of
    every link rigidly attached to it (the self-collision measure's, by the links' support
    tables: :func:`link_support`, exact along the link's axes and an upper bound along others),
    at the sole's height, in the foot frame [m], ordered as ``Sole.corners``. JVRC-1's ankle
    links stand 8 mm beyond its soles on each side and 20 mm at the heel: kept apart by their
    soles, the ankles still met.

    A foot without a support table on its body is left out (its sole stands in).
    """
    fitted = robot_capsules(robot)
    model = robot.model.model
    out: dict[str, FloatArray] = {}
    for foot in FEET:
        if foot not in robot.frames or foot not in robot.soles:
            continue
        frame = model.frames[robot.model.frame_id(robot.frames[foot])]
        corners = robot.soles[foot].corners()
        high, low = corners.max(axis=0), corners.min(axis=0)
        found = False
        for link, table in fitted.supports.items():
            if not model.existFrame(link, pin.FrameType.BODY):
                continue
            body = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
            if body.parentJoint != frame.parentJoint:
                continue
            foot_in_link = body.placement.inverse() * frame.placement
            rotation, origin = foot_in_link.rotation, foot_in_link.translation
            directions = _AXES @ rotation.T  # the foot frame's axes in the link frame
            centre = fitted.capsules[link].segment.mean(axis=0)
            # h_foot(u) = h_link(R u) + (R u) . (c - o): the support about the foot frame origin
            support = support_bounds(table, directions) + directions @ (centre - origin)
            high = np.maximum(high, support[:3])
            low = np.minimum(low, -support[3:])
            found = True
        if found:
            # a side within the rounding of the sole's (the settings' soles to 0.1 mm, the
            # tables' to 10 um) is the sole's: G1's and H1's feet are no wider than their soles
            sole_high, sole_low = corners.max(axis=0), corners.min(axis=0)
            high = np.where(high - sole_high > FOOTPRINT_ROUNDING, high, sole_high)
            low = np.where(sole_low - low > FOOTPRINT_ROUNDING, low, sole_low)
            footprint = np.array(corners, dtype=float)  # Sole.corners' order, its heights
            footprint[:, 0] = [high[0], high[0], low[0], low[0]]
            footprint[:, 1] = [high[1], low[1], low[1], high[1]]
            out[foot] = footprint
    return out


def main(argv: list[str]) -> int:
    """``python -m retarget.capsules ROBOT...``: fit and store each shipped robot's capsules."""
    from retarget.robot import load_robot

    for name in argv:
        robot = load_robot(name)
        path = stored_path(robot)
        if path is None:
            print(f"{name}: no settings file to store the capsules beside", file=sys.stderr)
            return 2
        fitted = write_capsules(robot, path)
        print(f"{name}: {len(fitted.capsules)} capsules, {len(fitted.pairs)} pairs -> {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
