"""The self-collision check of every run: capsule distances on every output row (issue 17 item 3).

The exact-mesh measure (:mod:`retarget.quality.self_collision`) costs seconds per clip; this check
costs a small share of the solve, so every ``retarget run`` reports it. For every output row and
every pair the dampers keep apart (:func:`retarget.capsules.checked_pairs`: the measure's pairs,
less those whose capsules already overlap deeply in the reference pose), the clearance of the two
links' capsules (:mod:`retarget.capsules`: each covers its link's geometry), vectorised over rows
with numpy:

1. broad phase: the capsules' bounding spheres (axis midpoint, half length + radius); a pair
   whose spheres stay :data:`REPORTED_WITHIN` apart is not evaluated further;
2. narrow phase: the closest points of the two axes (Ericson's closed form, as the damper's row in
   ``retarget/ik/native/collide.cpp``), less both radii.

A pair is *in contact* on a row where its capsules overlap by more than
:data:`CONTACT_TOLERANCE`, and for a pair within ``d_s`` in the reference pose, where it comes
closer than its damper allows (:func:`retarget.capsules.checked_pairs`: JVRC-1's pelvis and
hip-yaw capsules overlap by 30 mm in its reference, its meshes are 11 mm apart). The capsules
cover the meshes, so they are fatter: a mesh contact is a capsule contact (up to the fit's
tolerance), not always the reverse; ``benchmarks/quality.py`` reports both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.capsules import Capsule, checked_pairs
from retarget.quality.link_kinematics import body_frame_trajectories
from retarget.quality.metrics import joint_columns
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
#: Rows of one broad-phase block: a pair is evaluated on every row of a block it may come within
#: ``REPORTED_WITHIN`` in, bounded from the block's first row and how far its links move in it.
BLOCK_ROWS: Final = 16
#: Rows evaluated at once (bounds the memory: rows x pairs doubles per array).
CHUNK_ROWS: Final = 4096
#: Pairs listed in the report (the deepest first).
REPORTED_PAIRS: Final = 20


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
    """

    links: tuple[str, str]
    min_distance: float
    min_time: float
    rows_in_contact: int
    first_time: float
    intervals: FloatArray


@dataclass(frozen=True)
class CapsuleContacts:
    """The capsule check of one trajectory.

    Attributes:
        times: (K,) robot time of every output row [s].
        pairs_checked: pairs of links checked.
        min_distance: (K,) least clearance over the pairs on each row [m] (``REPORTED_WITHIN``
            where no pair is nearer).
        contact_rows: (K,) True where some pair is in contact.
        pairs: pair -> record, for every pair within ``REPORTED_WITHIN`` at least once.
    """

    times: FloatArray
    pairs_checked: int
    min_distance: FloatArray
    contact_rows: BoolArray
    pairs: dict[tuple[str, str], CapsulePairContact]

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
        """The pairs in contact at least once, the deepest first."""
        touching = [p for p in self.pairs.values() if p.rows_in_contact]
        return sorted(touching, key=lambda p: p.min_distance)

    @property
    def first_row_in_contact(self) -> bool:
        """Whether the first output row is in contact."""
        return bool(self.contact_rows[0]) if self.sample_count else False

    def to_report(self) -> dict[str, object]:
        """The report's ``self_collision`` section (JSON-ready)."""
        touching = self.in_contact
        nearest = sorted(self.pairs.values(), key=lambda p: p.min_distance)
        return {
            "geometry": "capsules (retarget.capsules), every output row",
            "pairs_checked": self.pairs_checked,
            "pairs_in_contact": len(touching),
            "samples": self.sample_count,
            "samples_in_contact": int(self.contact_rows.sum()),
            "samples_in_contact_share": self.contact_share,
            "first_row_in_contact": self.first_row_in_contact,
            "deepest_mm": max(0.0, -touching[0].min_distance) * 1e3 if touching else 0.0,
            "deepest_pair": list(touching[0].links) if touching else None,
            "min_distance_mm": float(self.min_distance.min()) * 1e3 if self.sample_count else None,
            "pairs": [
                {
                    "links": list(p.links),
                    "min_distance_mm": p.min_distance * 1e3,
                    "min_s": p.min_time,
                    "samples_in_contact": p.rows_in_contact,
                    "first_s": p.first_time if p.rows_in_contact else None,
                    "intervals_s": p.intervals[:10].tolist(),
                }
                for p in nearest[:REPORTED_PAIRS]
            ],
        }


def check_capsule_contacts(robot: Robot, trajectory: Trajectory) -> CapsuleContacts:
    """The capsule clearance of every checked pair on every output row (module docstring).

    Raises:
        ConfigurationError: the trajectory's joints are not the robot's.
    """
    times = np.asarray(trajectory.times, dtype=float)
    k = int(times.size)
    checked = checked_pairs(robot)
    p = len(checked.pairs)
    min_distance = np.full(k, REPORTED_WITHIN)
    if k == 0 or p == 0:
        return CapsuleContacts(times, p, min_distance, np.zeros(k, dtype=bool), {})
    links = sorted({name for pair in checked.pairs for name in pair})
    index = {name: i for i, name in enumerate(links)}
    ia = np.array([index[a] for a, _ in checked.pairs])
    ib = np.array([index[b] for _, b in checked.pairs])
    radii = np.array([checked.capsules[n].radius for n in links])
    centre, half = _capsule_axes(robot, trajectory, links, checked.capsules)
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
    contact_below = np.minimum(0.0, checked.floors) - CONTACT_TOLERANCE
    contact = np.zeros((k, p), dtype=bool)
    pairs = {}
    for j in np.flatnonzero(near.any(axis=1)):
        a, b = ia[j], ib[j]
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
        min_distance[rows] = np.minimum(min_distance[rows], d)
        at = int(np.argmin(d))
        if d[at] >= REPORTED_WITHIN:
            continue
        touching = rows[d < contact_below[j]]
        contact[touching, j] = True
        pairs[checked.pairs[j]] = CapsulePairContact(
            links=checked.pairs[j],
            min_distance=float(d[at]),
            min_time=float(times[rows[at]]),
            rows_in_contact=int(touching.size),
            first_time=float(times[touching.min()]) if touching.size else float("nan"),
            intervals=_intervals(contact[:, j], times),
        )
    contact_rows: BoolArray = np.asarray(contact.any(axis=1), dtype=bool)
    return CapsuleContacts(times, p, min_distance, contact_rows, pairs)


def _capsule_axes(
    robot: Robot, trajectory: Trajectory, links: list[str], capsules: dict[str, Capsule]
) -> tuple[FloatArray, FloatArray]:
    """(L, K, 3) world centres and half axes of the links' capsule axes on every row [m]
    (link-major: each link's rows contiguous)."""
    theta = joint_columns(robot, trajectory)
    k = theta.shape[0]
    centre = np.empty((len(links), k, 3))
    half = np.empty((len(links), k, 3))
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
            np.add(poses[name].positions, rotation[:, :, 0] * middles[i][0], out=centre[i, rows])
            np.multiply(rotation[:, :, 0], halves[i][0], out=half[i, rows])
            for axis in (1, 2):  # R @ v as columns: faster than a stacked matmul
                centre[i, rows] += rotation[:, :, axis] * middles[i][axis]
                half[i, rows] += rotation[:, :, axis] * halves[i][axis]
    return centre, half


def capsule_axis_distances(
    centre_a: FloatArray, half_a: FloatArray, centre_b: FloatArray, half_b: FloatArray
) -> FloatArray:
    """(N,) distance between the segments ``centre ± half`` of a and b, (N, 3) each [m]
    (Ericson's closed form on ``s, t`` in [-1, 1], vectorised)."""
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
    closest = r + s[:, None] * half_a - t[:, None] * half_b
    return np.sqrt(np.einsum("ni,ni->n", closest, closest))


def _norms(vectors: FloatArray) -> FloatArray:
    """Euclidean norms over the last axis (faster than ``np.linalg.norm`` on many short rows)."""
    return np.asarray(np.sqrt(np.einsum("...i,...i->...", vectors, vectors)), dtype=float)


def _intervals(mask: BoolArray, times: FloatArray) -> FloatArray:
    """(N, 2) start and end times of the runs of True in ``mask`` [s]."""
    if not mask.any():
        return np.zeros((0, 2))
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return np.column_stack([times[starts], times[ends]])
