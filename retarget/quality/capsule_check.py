"""The self-collision check of every run: capsule distances on every output row (issue 17 item 3).

The exact-mesh measure (:mod:`retarget.quality.self_collision`) costs seconds per clip; this check
costs a small share of the solve, so every ``retarget run`` reports it. For every output row and
every pair the dampers keep apart (:func:`retarget.capsules.checked_pairs`: the measure's pairs,
less those whose capsules already overlap deeply in the reference pose), the clearance of the two
links' capsules (:mod:`retarget.capsules`: each covers its link's geometry):

1. broad phase: the capsules' bounding spheres (axis midpoint, half length + radius); a pair
   whose spheres stand :data:`REPORTED_WITHIN` apart is not evaluated further;
2. narrow phase: the closest points of the two axes (Ericson's closed form, as the damper's row in
   ``retarget/ik/native/collide.cpp``), less both radii.

The compiled extension does it row by row (``retarget/ik/native/clearance.cpp``: the placements
once per row, then both phases; ~4x faster, ``benchmarks/capsule_check.py``); numpy
does it vectorised over rows (the reference, and where the compiled kinematics lacks a joint
type): the placements :data:`CHUNK_ROWS` rows at once, the broad phase per block of :data:`BLOCK_ROWS` rows.
Both give each pair's rows within ``REPORTED_WITHIN`` and the same clearances to rounding.

A pair is *in contact* on a row where its capsules overlap by more than
:data:`CONTACT_TOLERANCE`, and for a pair within ``d_s`` in the reference pose, where it comes
closer than its damper allows (:func:`retarget.capsules.checked_pairs`: JVRC-1's pelvis and
hip-yaw capsules overlap by 30 mm in its reference, its meshes are 11 mm apart), unless the
links' geometry is proven apart there: on such a row, the separating-axis bound along the
capsules' closest-point direction from each link's support table
(:mod:`retarget.quality.support_bounds`, stored in ``capsules.json``) exceeding
:data:`SEPARATION_TOLERANCE` (JVRC-1's feet, flat boxes in 75 mm capsules, side by side: the
capsules overlap, the boxes stand 60 mm apart). The capsules and the bounds cover the meshes: a
mesh contact is a contact here (up to the fit's tolerance), not always the reverse;
``benchmarks/quality.py`` reports both.

The report's ``min_distance_mm`` and ``deepest_mm`` are measured beyond each pair's contact
threshold (a pair's *margin*; on a row proven apart, the separation bound), so they agree with
``samples_in_contact``: negative exactly when some row is in contact, the deepest its depth;
the capsules' own least clearance, negative also where a damper lets a pair overlap, is
``min_capsule_clearance_mm`` (:data:`REPORT_MEASURE`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.capsules import Capsule, CheckedPairs, checked_pairs
from retarget.ik.native_model import native_kinematics
from retarget.quality.link_kinematics import body_frame_trajectories
from retarget.quality.metrics import joint_columns
from retarget.quality.support_bounds import support_bounds
from retarget.robot.loading import Robot
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

#: Pairs whose capsules come within this clearance get their exact least distance reported [m]
#: (0.05: 15-20 % slower on LAFAN1 -> JVRC-1, more pairs evaluated on more rows);
#: the others only "farther" (the broad phase does not evaluate them).
REPORTED_WITHIN: Final = 0.01
#: A pair is in contact where its capsules overlap by more than this [m] (module docstring).
CONTACT_TOLERANCE: Final = 0.001
#: Links whose separation bound exceeds this are apart [m] (the exact measure's contact distance,
#: 1 um, and the stored tables' and capsule ends' rounding, 10 um and 1 um).
SEPARATION_TOLERANCE: Final = 1e-5
#: Rows of one broad-phase block: a pair is evaluated on every row of a block it may come within
#: ``REPORTED_WITHIN`` in, bounded from the block's first row and how far its links move in it.
BLOCK_ROWS: Final = 16
#: Rows evaluated at once (bounds the memory: rows x pairs doubles per array).
CHUNK_ROWS: Final = 4096
#: Pairs listed in the report (the deepest first).
REPORTED_PAIRS: Final = 20
#: What the report's ``self_collision`` section measures (its ``measure`` field).
REPORT_MEASURE: Final = (
    "capsule clearance beyond each pair's contact threshold (contact_below_mm: -1 mm, lower for "
    "a pair its damper lets overlap; where the capsules are past it, the links' separating-axis "
    "bound if it proves them apart), every output row: min_distance_mm is negative exactly when "
    "samples_in_contact > 0, deepest_mm = max(0, -min_distance_mm); min_capsule_clearance_mm is "
    "the capsules' own least clearance (negative also where overlapping is allowed); distances "
    "above 10 mm are reported as 10 mm"
)


@dataclass(frozen=True)
class CapsulePairContact:
    """One pair's capsules along the output.

    Attributes:
        links: the two link names.
        min_distance: least clearance of the capsules [m] (negative: overlapping).
        min_time: robot time of it [s].
        rows_in_contact: output rows in contact (module docstring).
        first_time: robot time of the first of them [s] (NaN if none).
        intervals: (N, 2) start and end robot times of the spans in contact [s].
        contact_below: the clearance below which the pair is in contact [m] (module docstring:
            ``-CONTACT_TOLERANCE``, lower for a pair its damper lets overlap) unless proven apart.
        least_margin: least clearance beyond the contact threshold, or the separation bound
            where that proves the links apart [m] (NaN: ``min_distance - contact_below``).
    """

    links: tuple[str, str]
    min_distance: float
    min_time: float
    rows_in_contact: int
    first_time: float
    intervals: FloatArray
    contact_below: float = -CONTACT_TOLERANCE
    least_margin: float = float("nan")

    @property
    def margin(self) -> float:
        """Least clearance beyond the contact threshold (or the separation bound where the links
        are proven apart) [m]: negative exactly when in contact."""
        if np.isnan(self.least_margin):
            return self.min_distance - self.contact_below
        return self.least_margin


@dataclass(frozen=True)
class CapsuleContacts:
    """The capsule check of one trajectory.

    Attributes:
        times: (K,) robot time of every output row [s].
        pairs_checked: pairs of links checked.
        min_distance: (K,) least clearance over the pairs on each row [m] (``REPORTED_WITHIN``
            where no pair is nearer); negative also where a pair's capsules overlap as its damper
            allows (JVRC-1's pelvis and hip-yaw capsules, 30 mm in the reference pose).
        contact_rows: (K,) True where some pair is in contact.
        pairs: pair -> record, for every pair within ``REPORTED_WITHIN`` at least once.
        margins: (K,) least clearance beyond each pair's contact threshold over the pairs on each
            row [m] (:attr:`CapsulePairContact.margin`): negative exactly on ``contact_rows``;
            ``REPORTED_WITHIN`` where no pair is nearer.
    """

    times: FloatArray
    pairs_checked: int
    min_distance: FloatArray
    contact_rows: BoolArray
    pairs: dict[tuple[str, str], CapsulePairContact]
    margins: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def sample_count(self) -> int:
        """Output rows checked."""
        return int(self.times.size)

    @property
    def contact_share(self) -> float:
        """Share of the output rows with a pair in contact [-]."""
        return float(self.contact_rows.mean()) if self.sample_count else 0.0

    @property
    def in_contact(self) -> list[CapsulePairContact]:
        """The pairs in contact at least once, the deepest (beyond its threshold) first."""
        touching = [p for p in self.pairs.values() if p.rows_in_contact]
        return sorted(touching, key=lambda p: p.margin)

    @property
    def least_margin(self) -> float:
        """Least clearance beyond a pair's contact threshold over every row [m] (negative exactly
        when some row is in contact; at most ``REPORTED_WITHIN``)."""
        return float(self.margins.min()) if self.margins.size else REPORTED_WITHIN

    @property
    def first_row_in_contact(self) -> bool:
        """Whether the first output row is in contact."""
        return bool(self.contact_rows[0]) if self.sample_count else False

    def to_report(self) -> dict[str, object]:
        """The report's ``self_collision`` section (JSON-ready)."""
        touching = self.in_contact
        nearest = sorted(self.pairs.values(), key=lambda p: p.margin)
        least = self.least_margin
        return {
            "geometry": "capsules (retarget.capsules), every output row",
            "measure": REPORT_MEASURE,
            "pairs_checked": self.pairs_checked,
            "pairs_in_contact": len(touching),
            "samples": self.sample_count,
            "samples_in_contact": int(self.contact_rows.sum()),
            "samples_in_contact_share": self.contact_share,
            "first_row_in_contact": self.first_row_in_contact,
            "deepest_mm": max(0.0, -least) * 1e3,
            "deepest_pair": list(touching[0].links) if touching else None,
            "min_distance_mm": least * 1e3 if self.sample_count else None,
            "min_capsule_clearance_mm": (
                float(self.min_distance.min()) * 1e3 if self.sample_count else None
            ),
            "pairs": [
                {
                    "links": list(p.links),
                    "min_distance_mm": p.margin * 1e3,
                    "capsule_clearance_mm": p.min_distance * 1e3,
                    "contact_below_mm": p.contact_below * 1e3,
                    "min_s": p.min_time,
                    "samples_in_contact": p.rows_in_contact,
                    "first_s": p.first_time if p.rows_in_contact else None,
                    "intervals_s": p.intervals[:10].tolist(),
                }
                for p in nearest[:REPORTED_PAIRS]
            ],
        }


def check_capsule_contacts(
    robot: Robot, trajectory: Trajectory, *, compiled: bool = True
) -> CapsuleContacts:
    """The capsule clearance of every checked pair on every output row (module docstring).

    Args:
        robot: the robot the trajectory drives.
        trajectory: its output rows.
        compiled: check in the compiled extension (``retarget/ik/native/clearance.cpp``, rows
            looped in C++); False, or a model the compiled kinematics does not cover: with numpy
            (the reference; same results to rounding, ~4x slower).

    Raises:
        ConfigurationError: the trajectory's joints are not the robot's.
    """
    times = np.asarray(trajectory.times, dtype=float)
    k = int(times.size)
    checked = checked_pairs(robot)
    p = len(checked.pairs)
    if k == 0 or p == 0:
        far = np.full(k, REPORTED_WITHIN)
        return CapsuleContacts(times, p, far, np.zeros(k, dtype=bool), {}, far.copy())
    links = sorted({name for pair in checked.pairs for name in pair})
    index = {name: i for i, name in enumerate(links)}
    ia = np.array([index[a] for a, _ in checked.pairs])
    ib = np.array([index[b] for _, b in checked.pairs])
    geometry = _Geometry(links, checked.capsules, checked.supports, contact_thresholds(checked))
    near = _compiled_clearances(robot, trajectory, geometry, ia, ib) if compiled else None
    if near is None:
        near = _numpy_clearances(robot, trajectory, geometry, ia, ib)
    return _contacts(times, checked.pairs, geometry.below, near)


def contact_thresholds(checked: CheckedPairs) -> FloatArray:
    """(P,) the capsule clearance below which each checked pair is in contact [m] (module
    docstring: ``-CONTACT_TOLERANCE``, lower for a pair its damper lets overlap)."""
    return np.asarray(np.minimum(0.0, checked.floors) - CONTACT_TOLERANCE, dtype=float)


@dataclass(frozen=True)
class _Geometry:
    """What the check evaluates: the links (capsule indices), their capsules and support tables,
    each pair's contact threshold (:func:`contact_thresholds`) [m]."""

    links: list[str]
    capsules: dict[str, Capsule]
    supports: dict[str, FloatArray]
    below: FloatArray


#: Per checked pair, its output rows with a clearance below ``REPORTED_WITHIN`` (in time order),
#: those clearances and the separation bounds (NaN where not evaluated) [m].
NearRows = list[tuple[IntArray, FloatArray, FloatArray]]


def _contacts(
    times: FloatArray,
    pairs_checked: tuple[tuple[str, str], ...],
    contact_below: FloatArray,
    near: NearRows,
) -> CapsuleContacts:
    """The check's record from each pair's near rows (``contact_below``: the pairs' contact
    thresholds, :func:`contact_thresholds`)."""
    k = int(times.size)
    min_distance = np.full(k, REPORTED_WITHIN)
    margins = np.full(k, REPORTED_WITHIN)
    contact_rows = np.zeros(k, dtype=bool)
    pairs = {}
    for j, (rows, d, separation) in enumerate(near):
        if rows.size == 0:
            continue
        np.minimum.at(min_distance, rows, d)
        apart = separation > SEPARATION_TOLERANCE  # NaN: not evaluated, False
        margin = np.where(apart, separation, d - contact_below[j])
        np.minimum.at(margins, rows, margin)
        at = int(np.argmin(d))
        touching = rows[(d < contact_below[j]) & ~apart]
        contact_rows[touching] = True
        pairs[pairs_checked[j]] = CapsulePairContact(
            links=pairs_checked[j],
            min_distance=float(d[at]),
            min_time=float(times[rows[at]]),
            rows_in_contact=int(touching.size),
            first_time=float(times[touching[0]]) if touching.size else float("nan"),
            intervals=_intervals(touching, times),
            contact_below=float(contact_below[j]),
            least_margin=float(margin.min()),
        )
    return CapsuleContacts(times, len(pairs_checked), min_distance, contact_rows, pairs, margins)


def _configurations(robot: Robot, trajectory: Trajectory) -> FloatArray:
    """(K, nq) pinocchio configurations of the output rows (root quaternions normalised)."""
    model = robot.model
    theta = joint_columns(robot, trajectory)
    q = np.zeros((theta.shape[0], model.nq))
    if model.floating_base:
        quaternions = np.asarray(trajectory.base_quaternions, dtype=float)
        q[:, :3] = trajectory.base_positions
        q[:, 3:7] = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    q[:, model.joint_q_index] = theta
    return q


def _compiled_clearances(
    robot: Robot, trajectory: Trajectory, geometry: _Geometry, ia: IntArray, ib: IntArray
) -> NearRows | None:
    """Each pair's near rows, rows looped in C++ (None: no extension, or a joint it lacks)."""
    links, capsules = geometry.links, geometry.capsules
    try:
        native = importlib.import_module("retarget.ik._native")
        pm = robot.model.model
        frames = [pm.getFrameId(name, pin.FrameType.BODY) for name in links]
        kinematics = native_kinematics(robot.model, frames)
    except (ImportError, NotImplementedError):
        return None
    tables, tabled = _support_tables(geometry)
    offsets, rows, clearances, separations = native.capsule_clearances(
        kinematics,
        _configurations(robot, trajectory),
        np.arange(len(links), dtype=np.int64),
        np.stack([capsules[n].segment for n in links]),
        np.array([capsules[n].radius for n in links]),
        np.column_stack([ia, ib]).astype(np.int64),
        REPORTED_WITHIN,
        geometry.below,
        tables,
        tabled.astype(np.int64),
    )
    spans = [slice(offsets[j], offsets[j + 1]) for j in range(ia.size)]
    return [(rows[s], clearances[s], separations[s]) for s in spans]


def _support_tables(geometry: _Geometry) -> tuple[FloatArray, BoolArray]:
    """(L, 6, n + 1, n + 1) the links' support tables (zeros where a link has none) and (L,)
    which links have one; (0,) and all False where none has."""
    known = [geometry.supports.get(n) for n in geometry.links]
    shapes = {t.shape for t in known if t is not None}
    if len(shapes) != 1:  # none stored, or tables of two grids: no proof
        return np.zeros(0), np.zeros(len(known), dtype=bool)
    (shape,) = shapes
    tables = np.stack([np.zeros(shape) if t is None else t for t in known])
    return tables, np.array([t is not None for t in known])


def _numpy_clearances(
    robot: Robot, trajectory: Trajectory, geometry: _Geometry, ia: IntArray, ib: IntArray
) -> NearRows:
    """Each pair's near rows, vectorised over rows with numpy (the reference)."""
    links, capsules = geometry.links, geometry.capsules
    tables, tabled = _support_tables(geometry)
    k = int(np.asarray(trajectory.times).size)
    radii = np.array([capsules[n].radius for n in links])
    centre, half, rotation = _capsule_axes(robot, trajectory, links, capsules)
    # broad phase per block of BLOCK_ROWS rows: a point of a capsule axis moves at most
    # |Δcentre| + |Δhalf axis| from one row to the next
    step = np.zeros((len(links), k))
    step[:, 1:] = _norms(np.diff(centre, axis=1))
    step[:, 1:] += _norms(np.diff(half, axis=1))
    travel = np.cumsum(step, axis=1)
    first = np.arange(0, k, BLOCK_ROWS)
    last = np.minimum(first + BLOCK_ROWS, k) - 1
    moved = travel[:, last] - travel[:, first]  # (L, B)
    spheres = np.linalg.norm(half[:, 0], axis=1) + radii
    at_first = centre[:, first]
    gap = (
        _norms(at_first[ia] - at_first[ib])
        - moved[ia]
        - moved[ib]
        - (spheres[ia] + spheres[ib])[:, None]
    )
    near = gap < REPORTED_WITHIN  # (P, B)
    result: NearRows = []
    for j in range(ia.size):
        a, b = ia[j], ib[j]
        if not near[j].any():
            result.append((np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)))
            continue
        # the exact clearance at each near block's first row bounds the block's other rows
        blocks = np.flatnonzero(near[j])
        starts = first[blocks]
        at_start = capsule_axis_distances(
            centre[a, starts], half[a, starts], centre[b, starts], half[b, starts]
        ) - (radii[a] + radii[b])
        close = at_start - moved[a, blocks] - moved[b, blocks] < REPORTED_WITHIN
        rows = (starts[close][:, None] + np.arange(1, BLOCK_ROWS)).ravel()
        rows = rows[rows < k]
        d = capsule_axis_distances(centre[a, rows], half[a, rows], centre[b, rows], half[b, rows])
        d -= radii[a] + radii[b]
        rows = np.concatenate([starts, rows])
        d = np.concatenate([at_start, d])
        order = np.argsort(rows, kind="stable")
        rows, d = rows[order], d[order]
        kept = d < REPORTED_WITHIN
        rows, d = rows[kept].astype(np.int64), d[kept]
        separation = np.full(rows.size, np.nan)
        if tables.size and tabled[a] and tabled[b]:
            proved = d < geometry.below[j]
            separation[proved] = _separations(
                centre[a, rows[proved]],
                half[a, rows[proved]],
                rotation[a, rows[proved]],
                tables[a],
                centre[b, rows[proved]],
                half[b, rows[proved]],
                rotation[b, rows[proved]],
                tables[b],
            )
        result.append((rows, d, separation))
    return result


def _separations(
    centre_a: FloatArray,
    half_a: FloatArray,
    rotation_a: FloatArray,
    table_a: FloatArray,
    centre_b: FloatArray,
    half_b: FloatArray,
    rotation_b: FloatArray,
    table_b: FloatArray,
) -> FloatArray:
    """(N,) the separating-axis bound of two links along their capsules' closest-point direction
    (from b to a) [m] (> 0: apart; NaN where the axes meet): centres and half axes (N, 3),
    rotations (N, 3, 3), support tables about the centres (module docstring)."""
    w = capsule_axis_offsets(centre_a, half_a, centre_b, half_b)
    norm = _norms(w)
    u = w / np.where(norm > 1e-12, norm, 1.0)[:, None]
    local_a = -np.einsum("nji,nj->ni", rotation_a, u)  # -R_a^T u
    local_b = np.einsum("nji,nj->ni", rotation_b, u)
    separation = (
        np.einsum("ni,ni->n", u, centre_a - centre_b)
        - support_bounds(table_a, local_a)
        - support_bounds(table_b, local_b)
    )
    return np.asarray(np.where(norm > 1e-12, separation, np.nan), dtype=float)


def _capsule_axes(
    robot: Robot, trajectory: Trajectory, links: list[str], capsules: dict[str, Capsule]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(L, K, 3) world centres and half axes of the links' capsule axes on every row [m], and
    (L, K, 3, 3) the links' rotations (link-major: each link's rows contiguous)."""
    theta = joint_columns(robot, trajectory)
    k = theta.shape[0]
    centre = np.empty((len(links), k, 3))
    half = np.empty((len(links), k, 3))
    rotations = np.empty((len(links), k, 3, 3))
    middles = [capsules[n].segment.mean(axis=0) for n in links]
    halves = [(capsules[n].segment[1] - capsules[n].segment[0]) / 2.0 for n in links]
    for start in range(0, k, CHUNK_ROWS):
        rows = slice(start, min(k, start + CHUNK_ROWS))
        poses = body_frame_trajectories(
            robot.model,
            trajectory.base_positions[rows],
            trajectory.base_quaternions[rows],
            theta[rows],
            links,
        )
        for i, name in enumerate(links):
            rotation = poses[name].rotations
            rotations[i, rows] = rotation
            np.add(poses[name].positions, rotation[:, :, 0] * middles[i][0], out=centre[i, rows])
            np.multiply(rotation[:, :, 0], halves[i][0], out=half[i, rows])
            for axis in (1, 2):  # R @ v as columns: faster than a stacked matmul
                centre[i, rows] += rotation[:, :, axis] * middles[i][axis]
                half[i, rows] += rotation[:, :, axis] * halves[i][axis]
    return centre, half, rotations


def capsule_axis_distances(
    centre_a: FloatArray, half_a: FloatArray, centre_b: FloatArray, half_b: FloatArray
) -> FloatArray:
    """(N,) distance between the segments ``centre ± half`` of a and b, (N, 3) each [m]
    (Ericson's closed form on ``s, t`` in [-1, 1], vectorised)."""
    closest = capsule_axis_offsets(centre_a, half_a, centre_b, half_b)
    return np.sqrt(np.einsum("ni,ni->n", closest, closest))


def capsule_axis_offsets(
    centre_a: FloatArray, half_a: FloatArray, centre_b: FloatArray, half_b: FloatArray
) -> FloatArray:
    """(N, 3) the vector from the closest point of segment b to that of segment a [m]
    (:func:`capsule_axis_distances`)."""
    r = centre_a - centre_b
    aa = np.einsum("ni,ni->n", half_a, half_a)
    ee = np.einsum("ni,ni->n", half_b, half_b)
    bb = np.einsum("ni,ni->n", half_a, half_b)
    c = np.einsum("ni,ni->n", half_a, r)
    f = np.einsum("ni,ni->n", half_b, r)
    tiny = 1e-18
    point_a, point_b = aa <= tiny, ee <= tiny
    safe_aa = np.where(point_a, 1.0, aa)
    safe_ee = np.where(point_b, 1.0, ee)
    denom = aa * ee - bb * bb
    parallel = denom <= 1e-12 * aa * ee
    s = np.clip((bb * f - c * ee) / np.where(parallel, 1.0, denom), -1.0, 1.0)
    s[parallel] = 0.0
    t = (bb * s + f) / safe_ee
    np.copyto(s, np.clip((-bb - c) / safe_aa, -1.0, 1.0), where=t < -1.0)
    np.copyto(s, np.clip((bb - c) / safe_aa, -1.0, 1.0), where=t > 1.0)
    np.clip(t, -1.0, 1.0, out=t)
    # a capsule that is a sphere (its axis a point)
    s[point_a] = 0.0
    np.copyto(t, np.clip(f / safe_ee, -1.0, 1.0), where=point_a & ~point_b)
    np.copyto(s, np.clip(-c / safe_aa, -1.0, 1.0), where=point_b & ~point_a)
    t[point_b] = 0.0
    return np.asarray(r + s[:, None] * half_a - t[:, None] * half_b, dtype=float)


def _norms(vectors: FloatArray) -> FloatArray:
    """Euclidean norms over the last axis (faster than ``np.linalg.norm`` on many short rows)."""
    return np.asarray(np.sqrt(np.einsum("...i,...i->...", vectors, vectors)), dtype=float)


def _intervals(rows: IntArray, times: FloatArray) -> FloatArray:
    """(N, 2) start and end times of the runs of consecutive rows in ``rows`` (increasing) [s]."""
    if rows.size == 0:
        return np.zeros((0, 2))
    breaks = np.flatnonzero(np.diff(rows) > 1)
    starts = rows[np.concatenate([[0], breaks + 1])]
    ends = rows[np.concatenate([breaks, [rows.size - 1]])]
    return np.column_stack([times[starts], times[ends]])
