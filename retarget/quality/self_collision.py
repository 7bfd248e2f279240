"""Self-collision along the output: does a link pass through another? (SPEC §5, issue 17 item 3)

For every output row and every pair of :func:`retarget.quality.collision_model.collision_model`:

1. broad phase, vectorised over rows: the distance between the two links' bounding spheres; rows
   where they stay apart cannot be in contact;
2. narrow phase, on the rows left: the signed distance between the links' convex pieces (coal; <= 0:
   they overlap, minus the penetration depth). A pair's distance changes from one row to the next by
   at most how far its two links move (centre displacement + radius x rotation angle), so after a
   row at distance ``d`` the rows until the links may have moved ``d - NEAR_DISTANCE`` closer are
   skipped: every row closer than :data:`NEAR_DISTANCE` (0: every row where they may touch) is
   measured;
3. each overlap of the convexes is tested again on the exact shapes (meshes): a row is in contact
   for a pair only when these intersect;
4. the depth: the convexes' penetration depth overstates the meshes' where a link is concave
   (G1's and H1's torso hulls fill the chest), so at the :data:`REFINED_ROWS` rows of each pair
   where the convexes overlap deepest, the deepest triangle of each mesh inside the other's
   convex is found (coal's triangle contacts), and the smaller of the two is the pair's depth.

A link wholly inside another link's mesh without their surfaces crossing is not seen by the exact
test (meshes are surfaces); with convex pieces of limbs it does not happen short of tens of cm.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Final

import coal
import numpy as np
import numpy.typing as npt

from retarget.errors import ConfigurationError
from retarget.mocap.motion import Motion
from retarget.quality.collision_model import (
    CollisionModel,
    LinkGeometry,
    Shape,
    collision_model,
    link_poses,
    sphere_gaps,
)
from retarget.quality.metrics import joint_columns
from retarget.robot.kinematics import FramePoses
from retarget.robot.loading import Robot
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

#: Rows closer than this are all measured; a pair's least distance is exact below it [m]. 0: only
#: the rows where the pair may touch (the contacts are the same; 12 % fewer distances on LAFAN1 ->
#: JVRC-1 than with 5 mm).
NEAR_DISTANCE: Final = 0.0
#: Rows of each pair in contact whose depth is measured on the meshes: those where the convex
#: pieces overlap deepest [-].
REFINED_ROWS: Final = 5
#: Triangle contacts read to find a mesh's deepest triangle inside a convex [-].
MAX_DEPTH_CONTACTS: Final = 100_000
#: Pairs listed in the report (the deepest first).
REPORTED_PAIRS: Final = 20
#: What the section of :meth:`SelfCollisionMeasure.to_report` measures (its ``measure`` field).
REPORT_MEASURE: Final = (
    "exact shapes (meshes; their convex pieces for the distances), every output row: "
    "samples_in_contact counts rows where the exact shapes intersect; deepest_mm is the deepest "
    "triangle of each mesh inside the other's convex piece (the smaller); min_distance_mm is "
    "-deepest_mm when some row is in contact (<= 0), else the convex pieces' least distance"
)


@dataclass(frozen=True)
class PairContact:
    """One pair of links along the output.

    Attributes:
        links: the two link names.
        rows_in_contact: output rows where their exact shapes intersect.
        deepest: deepest penetration at those rows [m]: the deepest triangle of each mesh inside
            the other's convex piece, the smaller of the two (a primitive is its own convex), at
            the ``REFINED_ROWS`` rows where the convex pieces overlap deepest; NaN for a pair
            whose convex depth is below the deepest of another pair (not measured: it cannot be
            the deepest).
        deepest_time: robot time of it [s] (NaN if none).
        first_time: robot time of the first row in contact [s] (NaN if none).
        min_distance: least signed distance of the convex pieces measured [m] (every row closer
            than ``NEAR_DISTANCE`` is measured).
        convex_depth: deepest penetration of the convex pieces themselves [m] (>= ``deepest``;
            much deeper where a link is concave: G1's and H1's torso hulls fill the chest).
    """

    links: tuple[str, str]
    rows_in_contact: int
    deepest: float
    deepest_time: float
    first_time: float
    min_distance: float
    convex_depth: float


@dataclass(frozen=True)
class SelfCollisionMeasure:
    """Self-collision of one trajectory.

    Attributes:
        sample_count: output rows checked (K, or every ``row_stride``-th).
        pairs_checked: pairs of links checked.
        contact_rows: (sample_count,) True where some pair's exact shapes intersect.
        pairs: pair -> contact record, for the pairs in contact at least once.
        measured_distances: convex-piece distances measured (narrow phase) [-].
        exact_tests: exact-shape re-tests of overlapping convexes [-].
        model: the collision model used.
        least_distance: least signed distance of the convex pieces measured over every pair [m]
            (exact where <= ``NEAR_DISTANCE``; above it approximate: rows where a pair could not
            touch are skipped, and a pair whose bounding spheres never meet counts with their
            least gap; inf without pairs).
    """

    sample_count: int
    pairs_checked: int
    contact_rows: BoolArray
    pairs: dict[tuple[str, str], PairContact]
    measured_distances: int
    exact_tests: int
    model: CollisionModel
    least_distance: float = float("inf")

    @property
    def min_distance(self) -> float:
        """The report's ``min_distance``: minus the deepest penetration on the meshes when some
        row is in contact (<= 0), else the convex pieces' least distance, at least 0
        (``least_distance``) [m]: negative only in contact; 0 also where convex pieces overlap
        without their meshes meeting."""
        if self.pairs:
            return -self.deepest
        return max(0.0, self.least_distance)

    @property
    def contact_share(self) -> float:
        """Share of the output rows with a contact [-]."""
        return float(self.contact_rows.mean()) if self.sample_count else 0.0

    @property
    def deepest(self) -> float:
        """Deepest penetration over all pairs, on the meshes [m] (0 if none)."""
        return max((p.deepest for p in self.pairs.values() if np.isfinite(p.deepest)), default=0.0)

    @property
    def deepest_pair(self) -> tuple[str, str] | None:
        """The pair of the deepest penetration (None if no contact)."""
        if not self.pairs:
            return None
        measured = [p for p in self.pairs.values() if np.isfinite(p.deepest)]
        return max(measured, key=lambda p: p.deepest).links if measured else None

    @property
    def first_row_in_contact(self) -> bool:
        """Whether the first output row is in contact."""
        return bool(self.contact_rows[0]) if self.sample_count else False

    def to_report(self) -> dict[str, object]:
        """The ``self_collision`` section of the report (JSON-ready)."""
        ordered = sorted(self.pairs.values(), key=lambda p: -p.convex_depth)
        return {
            "measure": REPORT_MEASURE,
            "pairs_checked": self.pairs_checked,
            "pairs_in_contact": len(self.pairs),
            "samples": self.sample_count,
            "samples_in_contact": int(self.contact_rows.sum()),
            "samples_in_contact_share": self.contact_share,
            "first_row_in_contact": self.first_row_in_contact,
            "deepest_mm": self.deepest * 1e3,
            "deepest_pair": list(self.deepest_pair) if self.deepest_pair else None,
            "min_distance_mm": (
                self.min_distance * 1e3 if np.isfinite(self.min_distance) else None
            ),
            "pairs": [
                {
                    "links": list(p.links),
                    "samples_in_contact": p.rows_in_contact,
                    "deepest_mm": p.deepest * 1e3 if np.isfinite(p.deepest) else None,
                    "convex_deepest_mm": p.convex_depth * 1e3,
                    "deepest_s": p.deepest_time if np.isfinite(p.deepest_time) else None,
                    "first_s": p.first_time,
                }
                for p in ordered[:REPORTED_PAIRS]
            ],
            "geometry": self.model.to_report(),
        }

    def summary(self) -> str:
        """One line: share of rows in contact, pairs, the deepest."""
        if not self.pairs:
            return f"Self-collision: none ({self.pairs_checked} pairs checked on every row)."
        a, b = self.deepest_pair or ("", "")
        return (
            f"Self-collision: {self.contact_share * 100:.1f} % of rows in contact, "
            f"{len(self.pairs)} of {self.pairs_checked} pairs; deepest {self.deepest * 1e3:.0f} mm "
            f"({a} / {b})"
            + ("; the first row is in contact." if self.first_row_in_contact else ".")
        )


def measure_self_collision(
    robot: Robot, motion: Motion | None, trajectory: Trajectory, *, row_stride: int = 1
) -> SelfCollisionMeasure:
    """Self-collision of ``trajectory`` on every output row (module docstring).

    Args:
        robot: the robot the trajectory was made for.
        motion: unused (the measures share one signature); may be None.
        trajectory: the output trajectory.
        row_stride: check every ``row_stride``-th row only (1: every row, the measure; 2 on a
            5 ms grid: every 10 ms, as issue 17 measured, about half the time).

    Raises:
        ConfigurationError: the trajectory's joints are not the robot's, or ``row_stride`` < 1.
    """
    del motion
    if row_stride < 1:
        raise ConfigurationError(f"self-collision: row_stride must be >= 1, got {row_stride}")
    model = collision_model(robot)
    checked = np.arange(0, trajectory.sample_count, row_stride)
    theta = joint_columns(robot, trajectory)[checked]
    k = int(checked.size)
    names = sorted({name for pair in model.pairs for name in pair})
    contact_rows = np.zeros(k, dtype=bool)
    if k == 0 or not model.pairs:
        return SelfCollisionMeasure(k, len(model.pairs), contact_rows, {}, 0, 0, model)
    poses = link_poses(
        robot,
        names,
        trajectory.base_positions[checked],
        trajectory.base_quaternions[checked],
        theta,
    )
    links = model.links
    gaps = sphere_gaps({n: links[n] for n in names}, poses, model.pairs)
    travel = {n: _travel(poses[n], links[n].radius, links[n].centre) for n in names}
    times = np.asarray(trajectory.times, dtype=float)[checked]
    pending: dict[tuple[str, str], tuple[_PairPlacements, IntArray, PairContact]] = {}
    evaluations = exact_tests = 0
    overall = float("inf")
    for i, (a, b) in enumerate(model.pairs):
        candidates = np.flatnonzero(gaps[:, i] <= NEAR_DISTANCE)
        if candidates.size == 0:
            overall = min(overall, float(gaps[:, i].min()))  # the spheres' gap: a lower bound
            continue
        placed = _relative_placements(links[a], poses[a], links[b], poses[b], candidates)
        moved = travel[a] + travel[b]
        in_contact: list[int] = []
        convex_depths: list[float] = []
        contact_candidates: list[int] = []
        least = np.inf
        c = 0
        while c < candidates.size:
            row = int(candidates[c])
            d = placed.distance(c)
            evaluations += 1
            least = min(least, d)
            if d <= 0.0:
                exact_tests += 1
                if placed.exact_contact(c):
                    in_contact.append(row)
                    convex_depths.append(-d)
                    contact_candidates.append(c)
            if d > NEAR_DISTANCE:
                # the next row at which the links may have closed to NEAR_DISTANCE
                reach = np.searchsorted(moved, moved[row] + d - NEAR_DISTANCE, side="left")
                c = max(c + 1, int(np.searchsorted(candidates, reach, side="left")))
            else:
                c += 1
        overall = min(overall, float(least))
        if in_contact:
            rows = np.asarray(in_contact, dtype=np.int64)
            contact_rows[rows] = True
            top = np.argsort(-np.asarray(convex_depths), kind="stable")[:REFINED_ROWS]
            pending[(a, b)] = (
                placed.subset([contact_candidates[j] for j in top]),
                rows[top],
                PairContact(
                    links=(a, b),
                    rows_in_contact=int(rows.size),
                    deepest=float("nan"),
                    deepest_time=float("nan"),
                    first_time=float(times[rows[0]]),
                    min_distance=float(least),
                    convex_depth=float(max(convex_depths)),
                ),
            )
    pairs = _mesh_depths(pending, times)
    return SelfCollisionMeasure(
        k, len(model.pairs), contact_rows, pairs, evaluations, exact_tests, model, overall
    )


class _PairPlacements:
    """One pair's shapes placed relative to each other at a pair's candidate rows (vectorised):
    the distance between two shapes depends only on ``(T_a S_a)^-1 (T_b S_b)``."""

    def __init__(
        self,
        shape_pairs: list[tuple[Shape, Shape]],
        rotations: list[FloatArray],
        translations: list[FloatArray],
    ) -> None:
        self.shape_pairs = shape_pairs
        self.rotations = rotations
        self.translations = translations
        self.identity = coal.Transform3s()
        self.transform = coal.Transform3s()
        self.request = coal.DistanceRequest()
        self.result = coal.DistanceResult()
        self.collision_request = coal.CollisionRequest()
        self.depth_request = coal.CollisionRequest()
        self.depth_request.enable_contact = True
        self.depth_request.num_max_contacts = MAX_DEPTH_CONTACTS

    def _place(self, s: int, c: int) -> None:
        self.transform.setRotation(self.rotations[s][c])
        self.transform.setTranslation(self.translations[s][c])

    def distance(self, c: int) -> float:
        """Signed distance of the convex pieces at candidate ``c`` [m]."""
        best = np.inf
        for s, (sa, sb) in enumerate(self.shape_pairs):
            self._place(s, c)
            self.result.clear()
            d = coal.distance(
                sa.convex, self.identity, sb.convex, self.transform, self.request, self.result
            )
            best = min(best, float(d))
        return float(best)

    def subset(self, candidates: list[int]) -> _PairPlacements:
        """The same pair at a few of its candidates only (renumbered 0, 1, ...)."""
        index = np.asarray(candidates, dtype=np.int64)
        return _PairPlacements(
            self.shape_pairs,
            [r[index] for r in self.rotations],
            [t[index] for t in self.translations],
        )

    def mesh_depth(self, c: int) -> float:
        """Penetration depth at candidate ``c`` nearer the exact shapes' than the convexes' [m]:
        per pair of pieces, the deepest triangle of each mesh inside the other's convex, the
        smaller of the two (a primitive is its own convex)."""
        best = 0.0
        for s, (sa, sb) in enumerate(self.shape_pairs):
            self._place(s, c)
            if sa.vertices is None and sb.vertices is None:
                self.result.clear()
                d = coal.distance(
                    sa.convex, self.identity, sb.convex, self.transform, self.request, self.result
                )
                best = max(best, -float(d))
                continue
            depths = []
            if sa.vertices is not None:
                depths.append(
                    _deepest_into(
                        sa.exact, self.identity, sb.convex, self.transform, self.depth_request
                    )
                )
            if sb.vertices is not None:
                depths.append(
                    _deepest_into(
                        sb.exact, self.transform, sa.convex, self.identity, self.depth_request
                    )
                )
            best = max(best, min(depths))
        return float(best)

    def exact_contact(self, c: int) -> bool:
        """Whether the exact shapes intersect at candidate ``c``."""
        for s, (sa, sb) in enumerate(self.shape_pairs):
            self._place(s, c)
            result = coal.CollisionResult()
            if coal.collide(
                sa.exact, self.identity, sb.exact, self.transform, self.collision_request, result
            ):
                return True
        return False


def _mesh_depths(
    pending: dict[tuple[str, str], tuple[_PairPlacements, IntArray, PairContact]],
    times: FloatArray,
) -> dict[tuple[str, str], PairContact]:
    """The pairs with their depth on the meshes, measured from the deepest convex overlap down
    while a pair's convex depth (which bounds its mesh depth) can still beat the deepest found:
    the deepest over all pairs is exact, a pair it cannot concern keeps NaN."""
    order = sorted(pending, key=lambda pair: -pending[pair][2].convex_depth)
    best = 0.0
    out = {}
    for pair in order:
        placed, rows, contact = pending[pair]
        if contact.convex_depth > best:
            refined = [placed.mesh_depth(c) for c in range(rows.size)]
            j = int(np.argmax(refined))
            contact = dataclasses.replace(
                contact, deepest=float(refined[j]), deepest_time=float(times[rows[j]])
            )
            best = max(best, contact.deepest)
        out[pair] = contact
    return dict(sorted(out.items()))


def _deepest_into(
    mesh: coal.CollisionGeometry,
    mesh_placement: coal.Transform3s,
    convex: coal.CollisionGeometry,
    convex_placement: coal.Transform3s,
    request: coal.CollisionRequest,
) -> float:
    """How deep the deepest triangle of ``mesh`` goes into ``convex`` [m] (0: none does)."""
    result = coal.CollisionResult()
    if not coal.collide(mesh, mesh_placement, convex, convex_placement, request, result):
        return 0.0
    return max((-c.penetration_depth for c in result.getContacts()), default=0.0)


def _relative_placements(
    a: LinkGeometry, pose_a: FramePoses, b: LinkGeometry, pose_b: FramePoses, rows: IntArray
) -> _PairPlacements:
    shape_pairs, rotations, translations = [], [], []
    ra, pa = pose_a.rotations[rows], pose_a.positions[rows]
    rb, pb = pose_b.rotations[rows], pose_b.positions[rows]
    for sa in a.shapes:
        world_ra = ra @ sa.rotation
        world_pa = np.einsum("kij,j->ki", ra, sa.translation) + pa
        for sb in b.shapes:
            world_rb = rb @ sb.rotation
            world_pb = np.einsum("kij,j->ki", rb, sb.translation) + pb
            shape_pairs.append((sa, sb))
            rotations.append(np.ascontiguousarray(np.einsum("kji,kjl->kil", world_ra, world_rb)))
            translations.append(
                np.ascontiguousarray(np.einsum("kji,kj->ki", world_ra, world_pb - world_pa))
            )
    return _PairPlacements(shape_pairs, rotations, translations)


def _travel(pose: FramePoses, radius: float, centre: FloatArray) -> FloatArray:
    """(K,) cumulative bound on how far any point of a link has moved since row 0 [m]: per row,
    its bounding-sphere centre's displacement plus its radius times the rotation angle."""
    k = pose.positions.shape[0]
    out = np.zeros(k)
    if k < 2:
        return out
    centres = np.einsum("kij,j->ki", pose.rotations, centre) + pose.positions
    shift = np.linalg.norm(np.diff(centres, axis=0), axis=1)
    relative = np.einsum("kji,kjl->kil", pose.rotations[:-1], pose.rotations[1:])
    cos = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    out[1:] = np.cumsum(shift + radius * angle)
    return out
