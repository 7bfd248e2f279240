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
pose gets a security distance of that clearance less :data:`REFERENCE_MARGIN` (it may not come
closer than it stands), and a pair already overlapping by more than :data:`DEEPEST_OVERLAP` there
is left out (its capsules say nothing of its meshes). A pair of links on two different legs
(links moved by the joints between the root and one foot, and the other's) is soft (level 2):
the feet, hard, set how the two legs stand relative to each other, so such a damper could only
make level 1 infeasible; it shapes the legs where the feet leave room (:func:`leg_pair`). Every
other pair is hard, the root body against a leg and a leg against itself included: their
relative pose is one leg's joints, which the free-floating root can change with the feet where
they are (hard, JVRC-1's pelvis met its hip-yaw links on 14-36 % of a turning walk's rows). Where the hard
dampers and the feet cannot all be met on a step, the dampers give way for that step
(``retarget/ik/native/decoupled.cpp``), not the feet.

**Stored.** Reading the link geometry takes seconds (meshes, hulls, 2,000 sampled poses), so the
capsules and pairs of a robot are kept in ``capsules.json`` beside its settings file (written by
``python -m retarget.capsules ROBOT``), used while its key (the URDF's SHA-256, the model's joints,
the settings' add / drop pairs) matches; else they are fitted anew.

The settings: ``[self_collision]`` ``dampers`` (default true), ``influence`` (``d_i``, default
:data:`DEFAULT_INFLUENCE`), ``security`` (``d_s``, default :data:`DEFAULT_SECURITY`) [m].
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
import qpsolvers

from retarget.body import FEET
from retarget.ik.constraints import CapsulePairDamper, segment_distance
from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK
from retarget.quality.collision_model import CollisionModel, LinkGeometry, collision_model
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
#: A pair whose capsules overlap more than this in the reference pose is left out [m].
DEEPEST_OVERLAP: Final = 0.05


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


@dataclass(frozen=True)
class RobotCapsules:
    """A robot's capsules and the pairs to keep apart.

    Attributes:
        capsules: by link name.
        pairs: (link, link) pairs, as the self-collision measure chooses them.
    """

    capsules: dict[str, Capsule]
    pairs: tuple[tuple[str, str], ...]


def fitted_capsules(robot: Robot, collisions: CollisionModel | None = None) -> RobotCapsules:
    """Capsules fitted to the measure's geometry, and its pairs (slow: reads every mesh)."""
    collisions = collision_model(robot) if collisions is None else collisions
    return RobotCapsules(
        {name: link_capsule(g) for name, g in collisions.links.items()}, collisions.pairs
    )


def _key(robot: Robot) -> str:
    settings = robot.settings
    text = json.dumps(
        [
            hashlib.sha256(Path(robot.urdf_path).read_bytes()).hexdigest(),
            list(robot.model.joint_names),
            [list(p) for p in settings.self_collision_add],
            [list(p) for p in settings.self_collision_drop],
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
    }
    path.write_text(json.dumps(document, indent=1) + "\n")
    return fitted


_LOADED: dict[tuple[str, str], RobotCapsules] = {}


def robot_capsules(robot: Robot) -> RobotCapsules:
    """The robot's capsules and pairs: stored ones when their key matches, else fitted."""
    key = _key(robot)
    path = stored_path(robot)
    cache = (key, str(path))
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
            )
    if fitted is None:
        fitted = fitted_capsules(robot)
    _LOADED[cache] = fitted
    return fitted


@dataclass(frozen=True)
class CheckedPairs:
    """The pairs the dampers and the check of every run keep apart, with their capsules.

    Attributes:
        capsules: by link name.
        pairs: (link, link) pairs: the measure's pairs less those whose capsules overlap more
            than :data:`DEEPEST_OVERLAP` in the reference pose.
        reference_distance: (P,) the pairs' capsule clearance in the reference pose [m].
    """

    capsules: dict[str, Capsule]
    pairs: tuple[tuple[str, str], ...]
    reference_distance: FloatArray


def checked_pairs(robot: Robot, capsules: RobotCapsules | None = None) -> CheckedPairs:
    """The robot's pairs to keep apart (module docstring), with their reference clearance."""
    fitted = robot_capsules(robot) if capsules is None else capsules
    model: KinematicModel = robot.model
    model.update(robot.reference_configuration)
    kept, standing = [], []
    for a, b in fitted.pairs:
        ca, cb = fitted.capsules[a], fitted.capsules[b]
        pa, pb = model.frame_pose(model.frame_id(a)), model.frame_pose(model.frame_id(b))
        d = segment_distance(
            pa.translation + ca.segment @ pa.rotation.T, pb.translation + cb.segment @ pb.rotation.T
        ) - (ca.radius + cb.radius)
        if d < -DEEPEST_OVERLAP:
            continue
        kept.append((a, b))
        standing.append(d)
    return CheckedPairs(fitted.capsules, tuple(kept), np.asarray(standing, dtype=float))


def capsule_dampers(
    robot: Robot,
    *,
    influence: float = DEFAULT_INFLUENCE,
    security: float = DEFAULT_SECURITY,
    capsules: RobotCapsules | None = None,
) -> list[CapsulePairDamper]:
    """One damper per checked pair (:func:`checked_pairs`, module docstring): a pair closer than
    ``security`` in the reference pose may not come closer than it stands, less
    :data:`REFERENCE_MARGIN`."""
    checked = checked_pairs(robot, capsules)
    model: KinematicModel = robot.model
    capsules_of = checked.capsules
    dampers = []
    for (a, b), standing in zip(checked.pairs, checked.reference_distance, strict=True):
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
        if standing < security + REFERENCE_MARGIN:
            damper.security_distance = float(standing) - REFERENCE_MARGIN
            damper.influence_distance = damper.security_distance + (influence - security)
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
