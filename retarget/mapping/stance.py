"""Feet that stand together stand as the robot can: the landing foot's lock gives way.

While both feet are on the ground both are level-1 (hard) targets of the IK, so their relative pose
must be one the robot's legs can reach. The performer's can be out of reach: turning on the spot, a
person pivots a foot 60-150° away from the other (LAFAN1, CMU 131), more than the hip yaw joints of
most humanoids allow (JVRC-1: the left foot's yaw minus the right's within -90°..60°), and can
stand wider or more crossed than a robot's hips let it.

The rule is decided contact by contact, in the order the contacts begin, when a foot *lands*: a
contact that begins while the other foot's contact holds (already decided) is checked against it:

0. a lock turned further from the standing foot's (both the performer's, each its contact's mean
   yaw) than the performer's feet are while both stand is turned back to within
   ``PIVOT_YAW_TOLERANCE`` of their relative yaw, unless the legs reach that stance with room to
   spare (``StanceCheck.roomy``: every leg joint ``ROOMY_MARGIN`` further inside its range): a
   performer pivoting on both feet has mean-yaw locks further apart than the feet ever stood,
   and a stance at the hip yaw stops is one the IK, its pelvis lagging, may not reach (iCub);
   turning every such landing back made JVRC-1 and G1 turn less than they can (LAFAN1 unlike
   5.4 -> 6.3 %, 1.5 -> 2.8 %; JVRC-1's skating 0.97 -> 1.19 mm/s);
1. its yaw relative to the standing foot is kept within the robot's range (``yaw_range``), turned
   back towards the standing foot's yaw as little as needed;
2. when the robot's legs cannot reach the two poses (``stance_check``, the legs' inverse
   kinematics), the landing foot is *projected* onto the stances they reach when the check can
   (``StanceProjection``, ``retarget.robot.stance.StanceCheck.project``): the legs' inverse
   kinematics with the standing foot fixed and the landing foot flat on the floor, its horizontal
   position and yaw pulled softly towards the performer's; the landing pose reached is the lock
   when the check, solving from its own start, reaches it too. One it misses can be a stance found
   only along the projection's path, in a deep crouch the retargeting IK does not find (Unitree
   H1-2, LAFAN1 source frame 2393: the left foot landing 0.9 rad turned from the standing right one
   was projected with the pelvis 0.22 m below its reference height; the check then missed it by
   0.12, at straight knees, and level 1 fell back on 8 steps, the right foot 52 mm off): then the
   blend below decides, unless it reaches only its far end, the reference stance (then the
   projection is the nearer lock: kept). Legs whose stances form a thin set (``thin_stances``,
   H1: no ankle roll) keep their projections unchecked: the check misses many the IK holds.
   A blend cannot do that for legs whose reachable stances form a thin set (Unitree H1, no ankle
   roll: the feet stand nearly at the hips' spacing and parallel up to the hip yaw): a blend meets
   the set only at its far end, the reference stance. Where there is no projection, or it finds
   none, the landing foot's pose is blended by the smallest fraction (bisection) that the legs
   reach: first towards the performer's step taken from where the standing foot really is (that
   foot may have given way itself at its own landing), then towards the robot's own reference
   stance (beside the standing foot, same yaw).

Every lock stays one constant pose for its whole contact, the foot already on the ground is never
moved, and the swing that leads to the landing joins the corrected lock (``feet.foot_track`` spreads
the correction over the swing). A turn the robot cannot take in one step is caught up over the next
steps: each landing may turn as far as the range allows relative to the foot that stands.

Where the performer turns faster than that, the locks fall behind the performer's feet, and the
pelvis, whose yaw each standing lock bounds, faces away from the performer's for seconds (H1,
LAFAN1: the robot's locks 50-170 deg behind). Two changes of the contacts give the robot more
steps to catch up (``targets._restepped_locks``, the locks decided again after each):

- *re-steps* (``restep_lagging_contacts``): a standing foot whose lock lags the performer's
  pivoting foot by more than ``RESTEP_LAG`` is lifted for ``RESTEP_TIME`` while the other foot
  stands, and put down on a lock of its own;
- *released stances* (``release_short_overlaps``): where a landing that would be turned back
  shares only ``RELEASE_TIME`` or less with the other foot's contact (a run, a skip), the other
  foot lifts the frame before; the landing after such a short flight keeps its yaw within the
  yaw range of the lock just left (``reachable_locks``'s ``flight_frames``), not the (narrower)
  stances the stance check finds.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from retarget.mapping.contacts import intervals, moving_average

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: ``stance_check(left_pose, right_pose)``: whether the robot's legs reach both (4, 4) poses.
StanceCheck = Callable[[FloatArray, FloatArray], bool]


@runtime_checkable
class StanceProjection(Protocol):
    """A stance check that can also project a landing onto the stances the legs reach
    (``retarget.robot.stance.StanceCheck.project``)."""

    def project(
        self, standing: FloatArray, landing: FloatArray, landing_side: int
    ) -> FloatArray | None:
        """(4, 4) the reachable flat landing pose nearest to ``landing``, or None."""
        ...


#: Bisection steps of the blend towards the reference stance (resolution 2⁻⁶ ≈ 1.6 %).
BLEND_STEPS = 6
#: A landing lock's yaw relative to the standing foot's lock stays within this of the performer's
#: feet's relative yaw while both stand (their circular mean over the frames both contacts share)
#: [rad]. Each lock is its contact's mean yaw: where the performer pivots on both feet the two
#: means come from different frames, and the locks stand further apart than the performer's feet
#: ever did (iCub, LAFAN1 1960: 78 deg against the performer's 28-62, the landing hip yaw at its
#: stop and level 1 falling back on 4 steps). 0.2 rather than 0.3: at 0.3 LAFAN1 -> JVRC-1's feet
#: skated 1.02 mm/s (bar 1) and iCub still fell back once (source frame 907); at 0.2 0.97 mm/s and
#: none (H1 CMU 131_01 15.2 deg, 10.8 % unlike either way).
PIVOT_YAW_TOLERANCE = 0.2


@dataclass(frozen=True)
class FootLocks:
    """The contacts of one foot and where they are locked.

    Attributes:
        runs: (R, 2) half-open ``[start, stop)`` frames of the contacts.
        positions: (R, 3) lock positions of the foot frame [m].
        yaws: (R,) lock yaws [rad]: the turn about +Z from the foot frame's rest orientation.
        rest_rotation: (3, 3) the foot frame's orientation standing in the reference pose.
        rest_position: (3,) the foot frame's position in the reference pose [m].
        frame_yaws: (N,) the performer's foot yaw on every frame [rad] (as ``yaws``), or None:
            the stances of feet pivoting on the ground are then not compared with the
            performer's (``PIVOT_YAW_TOLERANCE``).
    """

    runs: IntArray
    positions: FloatArray
    yaws: FloatArray
    rest_rotation: FloatArray
    rest_position: FloatArray
    frame_yaws: FloatArray | None = None

    def pose(self, position: FloatArray, yaw: float) -> FloatArray:
        """(4, 4) pose of the foot frame locked at ``position`` with ``yaw``."""
        pose = np.eye(4)
        c, s = np.cos(yaw), np.sin(yaw)
        pose[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ self.rest_rotation
        pose[:3, 3] = position
        return pose


def wrap_angle(angle: FloatArray | float) -> FloatArray:
    """Angles wrapped into [-π, π) [rad]."""
    return np.asarray((np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi)


def _turn(yaw: float) -> FloatArray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def reachable_locks(
    left: FootLocks,
    right: FootLocks,
    yaw_range: tuple[float, float] | None,
    stance_check: StanceCheck | None,
    decided: dict[bytes, tuple[FloatArray, float]] | None = None,
) -> tuple[FootLocks, FootLocks]:
    """The locks with every two-feet stance made one the robot can stand in (module docstring).

    Contacts are visited in the order they begin (the left foot first on a tie).

    Args:
        left: the left foot's contacts and locks.
        right: the right foot's.
        yaw_range: ``(low, high)`` allowed left yaw minus right yaw [rad] (``low <= 0 <= high``);
            None: not bounded.
        stance_check: whether the legs reach two foot poses; None: only the yaw range is kept.
        decided: landings already decided, by their inputs (``landing_key``), read and filled:
            calls for the same robot (rest poses, ``yaw_range``, ``stance_check``) with other
            contacts (``targets._restepped_locks``) decide again only the landings whose inputs
            changed. None: every landing decided.

    Returns:
        The left and right locks, corrected.
    """
    feet = [left, right]
    positions = [left.positions.copy(), right.positions.copy()]
    yaws = [np.array(left.yaws, dtype=float), np.array(right.yaws, dtype=float)]
    order = sorted(
        (int(feet[side].runs[i, 0]), side, i)
        for side in (0, 1)
        for i in range(feet[side].runs.shape[0])
    )
    for start, side, i in order:
        other = 1 - side
        runs = feet[other].runs
        j = int(np.searchsorted(runs[:, 0], start, side="right")) - 1
        if j < 0 or runs[j, 1] < start or (runs[j, 0] == start and side == 0):
            continue  # the other foot has left the ground before the step onto this contact
        lock = (positions[side][i], float(yaws[side][i]))
        stand = (positions[other][j], float(yaws[other][j]))
        performer_stand = (feet[other].positions[j], float(feet[other].yaws[j]))
        shared = _shared_frames(feet[side], feet[other], i, j)
        key = b"" if decided is None else landing_key(side, lock, stand, performer_stand, shared)
        found = None if decided is None else decided.get(key)
        if found is None:
            found = _landing(
                feet[side],
                feet[other],
                lock,
                stand,
                performer_stand,
                _performer_turn(feet[side], feet[other], shared),
                side,
                yaw_range,
                stance_check,
            )
            if decided is not None:
                decided[key] = found
        positions[side][i], yaws[side][i] = found
    return (
        FootLocks(
            left.runs,
            positions[0],
            yaws[0],
            left.rest_rotation,
            left.rest_position,
            left.frame_yaws,
        ),
        FootLocks(
            right.runs,
            positions[1],
            yaws[1],
            right.rest_rotation,
            right.rest_position,
            right.frame_yaws,
        ),
    )


def landing_key(
    side: int,
    lock: tuple[FloatArray, float],
    stand: tuple[FloatArray, float],
    performer_stand: tuple[FloatArray, float],
    shared: tuple[int, int] | None,
) -> bytes:
    """The inputs of ``_landing`` that vary between contacts, as bytes (exact: a signed zero or
    the last bit of a yaw tells two keys apart; ``shared``: the frames the performer's turn is
    taken over, ``_shared_frames``): its result is a function of them for one robot (rest
    poses, yaw range, stance check) and one performer (foot yaws)."""
    frames = (-1, -1) if shared is None else shared
    return (
        bytes([side])
        + lock[0].tobytes()
        + stand[0].tobytes()
        + performer_stand[0].tobytes()
        + struct.pack("<3d2q", lock[1], stand[1], performer_stand[1], *frames)
    )


def _landing(
    landing: FootLocks,
    standing: FootLocks,
    lock: tuple[FloatArray, float],
    stand: tuple[FloatArray, float],
    performer_stand: tuple[FloatArray, float],
    performer_turn: float | None,
    side: int,
    yaw_range: tuple[float, float] | None,
    stance_check: StanceCheck | None,
) -> tuple[FloatArray, float]:
    """The landing foot's lock: yaw in range, then projected (or as little of a blend) as needed.

    The blend runs (``blend`` from 0 to 2) from the performer's lock (0) to the performer's step
    taken from where the standing foot really is (1: the performer's stance, relative to a standing
    foot that gave way itself), then to the robot's reference stance beside the standing foot (2).
    So a landing stays where the performer's foot is whenever it can (the path is not left for
    good after one correction) and is moved no further than the check requires. First, a
    performer's lock turned further from the standing foot's performer lock than
    ``performer_turn`` (the performer's feet's relative yaw while both stand; None: kept) is
    turned back to within ``PIVOT_YAW_TOLERANCE`` of it (never turned further away: a lock less
    turned than the performer's feet is kept).
    """
    (position, yaw), (stand_position, stand_yaw) = lock, stand
    performer_position, performer_yaw = performer_stand
    if performer_turn is not None:
        turn = float(wrap_angle(yaw - performer_yaw))
        excess = float(wrap_angle(turn - performer_turn))
        back = excess - float(np.clip(excess, -PIVOT_YAW_TOLERANCE, PIVOT_YAW_TOLERANCE))
        # only turned back towards the standing foot, never away, and only a stance the legs
        # reach with no room to spare
        if (
            excess * turn > 0.0
            and back != 0.0
            and not _roomy(
                landing.pose(position, yaw),
                standing.pose(stand_position, stand_yaw),
                side,
                stance_check,
            )
        ):
            yaw -= back
    if yaw_range is None:
        low, high = -np.pi, np.pi
    else:  # bounds of "landing - standing"
        low, high = yaw_range if side == 0 else (-yaw_range[1], -yaw_range[0])
    frame = _turn(stand_yaw)
    # in the standing foot's frame: the performer's lock, the performer's step, the reference stance
    absolute = (frame.T @ (position[:2] - stand_position[:2]), float(wrap_angle(yaw - stand_yaw)))
    step = (
        _turn(performer_yaw).T @ (position[:2] - performer_position[:2]),
        float(wrap_angle(yaw - performer_yaw)),
    )
    beside = ((landing.rest_position - standing.rest_position)[:2], 0.0)
    stages = (absolute, step, beside)

    def candidate(blend: float) -> tuple[FloatArray, float]:
        k = min(int(blend), 1)
        u = blend - k
        (a, ya), (b, yb) = stages[k], stages[k + 1]
        out = position.copy()
        if blend > 0.0:
            out[:2] = stand_position[:2] + frame @ ((1.0 - u) * a + u * b)
        turned = float(np.clip((1.0 - u) * ya + u * yb, low, high))
        return out, stand_yaw + turned

    def reachable(blend: float) -> bool:
        if stance_check is None:
            return True
        p, y = candidate(blend)
        poses = [landing.pose(p, y), standing.pose(stand_position, stand_yaw)]
        return bool(stance_check(*(poses if side == 0 else poses[::-1])))

    p, y = candidate(0.0)
    if reachable(0.0):
        return p, float(wrap_angle(y))
    unverified: tuple[FloatArray, float] | None = None
    if isinstance(stance_check, StanceProjection):
        projected = stance_check.project(
            standing.pose(stand_position, stand_yaw), landing.pose(p, y), side
        )
        if projected is not None:
            heading = projected[:3, :3] @ landing.rest_rotation.T
            unverified = (
                projected[:3, 3].copy(),
                float(wrap_angle(np.arctan2(heading[1, 0], heading[0, 0]))),
            )
            poses = [landing.pose(*unverified), standing.pose(stand_position, stand_yaw)]
            if getattr(stance_check, "thin_stances", False) or stance_check(
                *(poses if side == 0 else poses[::-1])
            ):
                return unverified
    # the smallest blend that the check reaches (a reference stance it does not reach says the
    # check cannot be trusted here: the lock is left as it is)
    chosen = 0.0
    ends = [b for b in (1.0, 2.0) if reachable(b)]
    if ends:
        good = ends[0]
        bad = good - 1.0
        for _ in range(BLEND_STEPS):
            middle = 0.5 * (bad + good)
            if reachable(middle):
                good = middle
            else:
                bad = middle
        chosen = good
    if unverified is not None and (not ends or chosen >= 2.0):
        # the blend meets the stances only at the reference stance (a thin set): the projection,
        # although the check misses it from its own start, is the nearer lock (module docstring)
        return unverified
    p, y = candidate(chosen)
    return p, float(wrap_angle(y))


def _roomy(
    landing: FloatArray, standing: FloatArray, side: int, stance_check: StanceCheck | None
) -> bool:
    """Whether the legs reach the (4, 4) landing and standing poses with room to spare
    (``retarget.robot.stance.StanceCheck.roomy``); False for a check that cannot tell."""
    roomy = getattr(stance_check, "roomy", None)
    if roomy is None:
        return False
    poses = [landing, standing]
    return bool(roomy(*(poses if side == 0 else poses[::-1])))


def _shared_frames(
    landing: FootLocks, standing: FootLocks, i: int, j: int
) -> tuple[int, int] | None:
    """``[start, stop)``: the frames contact ``i`` of ``landing`` and ``j`` of ``standing``
    share (a foot landing as the other lifts: the landing frame); None without ``frame_yaws``."""
    if landing.frame_yaws is None or standing.frame_yaws is None:
        return None
    start = int(landing.runs[i, 0])
    stop = int(min(landing.runs[i, 1], standing.runs[j, 1]))
    return start, max(stop, start + 1)


def _performer_turn(
    landing: FootLocks, standing: FootLocks, shared: tuple[int, int] | None
) -> float | None:
    """The performer's landing foot's yaw minus the standing foot's, their circular mean over the
    ``shared`` frames of the two contacts (``_shared_frames``; a foot landing as the other lifts:
    on the landing frame; iCub, LAFAN1 2178: the left foot landed 142 deg from the right lock,
    both hip yaws at their stops, level 1 fell back on 2 steps) [rad]; None without
    ``frame_yaws``."""
    if shared is None or landing.frame_yaws is None or standing.frame_yaws is None:
        return None
    start, stop = shared
    turn = landing.frame_yaws[start:stop] - standing.frame_yaws[start:stop]
    return float(np.arctan2(np.sin(turn).sum(), np.cos(turn).sum()))


#: A standing foot re-steps where its lock lags the performer's foot yaw by more than this [rad]
#: (``restep_lagging_contacts``).
RESTEP_LAG = 0.5
#: ... and only where the re-stepped lock, turned as far towards the performer's foot as the
#: robot's feet's relative yaw range allows from the other foot's lock, lags by this less [rad].
RESTEP_GAIN = 0.2
#: The swing of a re-step [s].
RESTEP_TIME = 0.1
#: Two-feet stances this short or shorter are released (``release_short_overlaps``) [s]. H1 on
#: LAFAN1: the landings turned back that left the pelvis target facing > 30 deg away shared
#: 4-8 frames (0.13-0.27 s) with the foot that then lifted, which 0.1 s released none of
#: (``benchmarks/results/stance8.md``): 0.1 -> 0.25 s, LAFAN1 unlike H1 15.7 -> 13.0 %, JVRC-1
#: 3.1 -> 1.7 %; 0.3-0.5 s release no more (the other rules hold the rest).
RELEASE_TIME = 0.25
#: The flight before a released landing [s] (at least a frame): the pelvis turns from the
#: lifting foot's hip yaw range to the landing one's while neither stands. With one frame (LAFAN1's
#: 33 ms) H1 fell back on 10 steps (source frames 778, 792: the landing foot 77 deg from the
#: lifting one, the pelvis between their ranges, the landing leg out of reach), with 0.1 s none;
#: but on CMU 131_01 (source frames 343-355) the lifted foot then spun with the pelvis within
#: 5 mm of the floor: 4.6 mm/s skating over the clip at 0.1 s, 1.0 mm/s at 0.2 s. With the
#: stances of 0.25 s released (``RELEASE_TIME``), H1's LAFAN1 skating was 1.005 mm/s at 0.2 s
#: (bar 1), 0.95 at 0.25 s, 0.89 at 0.3 s (CMU 131_01 0.75, 1.35, 0.68 mm/s).
RELEASE_FLIGHT_TIME = 0.3
#: A released landing's contact lasts this long at least [s].
RELEASE_LANDING_TIME = 0.2
#: Each piece of a re-stepped contact lasts this long at least [s]: a shorter one is a touch the
#: robot makes in a crouch between two swings (H1, LAFAN1 2158: a 2-frame piece, then both feet
#: in the air with the legs folded beyond the knees' range).
RESTEP_PIECE_TIME = 0.2
#: Rounds of re-steps (each piece of a cut contact may lag again) [-].
RESTEP_ROUNDS = 4


def relative_yaw_range(
    foot_yaw_range: tuple[float, float] | None, margin: float
) -> tuple[float, float] | None:
    """``(low, high)`` left foot yaw minus right foot yaw [rad] the robot's feet keep on the ground
    together: the robot's range ``margin`` inside (at most a quarter of it), spanning 0; None for
    None (as ``legs.reachable_foot_locks`` bounds the landings)."""
    if foot_yaw_range is None:
        return None
    low, high = foot_yaw_range
    margin = min(margin, 0.25 * (high - low))
    return (min(low + margin, 0.0), max(high - margin, 0.0))


def restep_lagging_contacts(
    contacts: tuple[BoolArray, BoolArray],
    lock_yaws: tuple[FloatArray, FloatArray],
    frame_yaws: tuple[FloatArray, FloatArray],
    yaw_range: tuple[float, float] | None,
    step_frames: int,
    min_frames: int,
) -> tuple[BoolArray, BoolArray]:
    """Contacts of the left and right foot with a short step cut into each whose lock lags.

    Each lock is one constant pose for its contact, turned no further from the other foot's lock
    than the robot's feet can stand (``reachable_locks``). A performer pivoting on a standing foot
    turns it on the ground; the robot's lock stays, and the pelvis, whose yaw each standing lock
    bounds by its hip yaw range (``trunk._pelvis_turn``), stays turned away from the performer's
    for as long (H1, LAFAN1: the locks 50-75 deg behind the performer's feet for seconds). Here a
    contact is cut at the first frame where its lock lags the performer's foot yaw by more than
    ``RESTEP_LAG`` and the other foot stands from the frame before the cut to the frame after the
    step: the robot lifts the foot for ``step_frames`` and puts it down again, on a lock of its
    own that can follow the performer's foot. A cut is made only where that new lock can turn at
    least ``RESTEP_GAIN`` nearer the performer's foot: turned as far as ``yaw_range`` allows from
    the other foot's lock at the cut. Both pieces keep ``min_frames``. At most one cut per
    contact: the locks are then decided again, and the caller repeats for the pieces that still lag.

    Args:
        contacts: (N,) contact flags of the left and the right foot.
        lock_yaws: (R,) lock yaws of each foot's contacts (``contacts.intervals`` order) [rad].
        frame_yaws: (N,) the performer's foot yaws on every frame [rad] (as ``lock_yaws``).
        yaw_range: ``(low, high)`` allowed left yaw minus right yaw [rad]; None: not bounded.
        step_frames: frames of a re-step's swing (at least 1).
        min_frames: frames each piece of a cut contact keeps (at least 1).

    Returns:
        The left and right contact flags.
    """
    out = [np.array(contacts[0], dtype=bool), np.array(contacts[1], dtype=bool)]
    step = max(1, step_frames)
    piece = max(1, min_frames)
    for side in (0, 1):
        other = 1 - side
        # the other foot's contact at each frame: as it stands now (cut already this round, for
        # the right foot), and as its locks were decided
        standing_run = _run_of(out[other])
        lock_run = _run_of(np.asarray(contacts[other], dtype=bool))
        low, high = (-np.pi, np.pi) if yaw_range is None else yaw_range
        if side == 1:
            low, high = -high, -low
        count = out[side].size
        own = np.asarray(contacts[side], dtype=bool)
        run = _run_of(own)
        bounds = np.array(intervals(own), dtype=np.int64).reshape(-1, 2)
        # every frame a cut may start at, the whole clip at once: ``piece`` frames into its
        # contact, and the step and another piece before the contact ends
        cuts = np.flatnonzero(own)
        first, last = bounds[run[cuts], 0] + piece, bounds[run[cuts], 1] - piece - step
        cuts = cuts[(cuts >= first) & (cuts <= last)]
        turned = np.asarray(frame_yaws[side], dtype=float)[cuts]
        lag = np.abs(wrap_angle(turned - np.asarray(lock_yaws[side], dtype=float)[run[cuts]]))
        before, after = np.maximum(cuts - 1, 0), np.minimum(cuts + step, count - 1)
        held = standing_run[before]
        keep = ~(lag <= RESTEP_LAG) & (held >= 0) & (standing_run[after] == held)
        cuts, turned, lag = cuts[keep], turned[keep], lag[keep]
        stand = np.asarray(lock_yaws[other], dtype=float)[lock_run[cuts]]
        best = stand + np.clip(wrap_angle(turned - stand), low, high)
        cuts = cuts[~(np.abs(wrap_angle(turned - best)) > lag - RESTEP_GAIN)]
        # the first cut of each contact (the checks read the other foot only: the cuts of this
        # foot's earlier contacts change none)
        firsts = cuts[np.concatenate(([True], run[cuts[1:]] != run[cuts[:-1]]))[: cuts.size]]
        for cut in firsts.tolist():
            out[side][cut : cut + step] = False
    return out[0], out[1]


def release_short_overlaps(
    contacts: tuple[BoolArray, BoolArray],
    lock_yaws: tuple[FloatArray, FloatArray],
    frame_yaws: tuple[FloatArray, FloatArray],
    yaw_range: tuple[float, float] | None,
    overlap_frames: int,
    min_frames: int,
    flight_frames: int,
    landing_frames: int,
) -> tuple[BoolArray, BoolArray]:
    """Contacts with the standing foot lifted ``flight_frames`` before the other lands where both
    would stand together only ``overlap_frames`` or fewer and the landing would be turned back.

    A landing that begins while the other foot stands is turned no further from that foot's lock
    than the robot's feet can stand together (``reachable_locks``): a performer turning as they
    run or skip (LAFAN1: 40-140 deg between the feet, both down for 1-3 frames) leaves the
    robot's locks further behind at every step. Where the other foot's contact ends within
    ``overlap_frames`` of the landing, it ends ``flight_frames`` before the landing instead (the
    robot takes a short flight, and lands as the performer's foot, its lock then decided alone),
    when the landing lock, the performer's mean yaw over the landing's frames, is more than
    ``yaw_range`` from the standing lock and lasts ``landing_frames`` at least (H1, LAFAN1 2723:
    released for a 2-frame touch of the right foot, the left foot swung 7 frames, turning near
    the ground: 1.7 mm/s of the clip's 2.0 mm/s skating); the shortened contact keeps
    ``min_frames``.

    Args:
        contacts: (N,) contact flags of the left and the right foot.
        lock_yaws: (R,) lock yaws of each foot's contacts (``contacts.intervals`` order) [rad].
        frame_yaws: (N,) the performer's foot yaws on every frame [rad].
        yaw_range: ``(low, high)`` allowed left yaw minus right yaw [rad]; None: not bounded.
        overlap_frames: longest overlap released [frames].
        min_frames: frames a shortened contact keeps.
        flight_frames: frames of the flight before a released landing (at least 1).
        landing_frames: frames a released landing's contact lasts at least.

    Returns:
        The left and right contact flags.
    """
    out = [np.array(contacts[0], dtype=bool), np.array(contacts[1], dtype=bool)]
    if yaw_range is None:
        return out[0], out[1]
    for side in (0, 1):
        other = 1 - side
        low, high = yaw_range if side == 0 else (-yaw_range[1], -yaw_range[0])
        other_runs = intervals(out[other])
        other_starts = np.array([a for a, _ in other_runs], dtype=np.int64)
        lock_run = _run_of(np.asarray(contacts[other], dtype=bool))
        for start, stop in intervals(np.asarray(contacts[side], dtype=bool)):
            # the other foot's run that holds ``start`` inside it, if any: the last one begun
            # before it (the runs are apart, so no earlier one reaches ``start``)
            k = int(np.searchsorted(other_starts, start, side="left")) - 1
            for a, b in other_runs[k : k + 1] if k >= 0 else ():
                if not a < start < b or b - start > overlap_frames or start - 1 - a < min_frames:
                    continue
                if stop - start < landing_frames:
                    continue  # a touch, not a step the robot could stand on alone
                flight = max(flight_frames, 1)
                if out[side][max(start - flight - 1, 0) : start].any():
                    continue  # the landing foot touches down in the flight (H1, LAFAN1 3768)
                if not out[side][start] or not out[other][start - 1]:
                    continue
                performer = np.angle(np.mean(np.exp(1j * frame_yaws[side][start:stop])))
                stand = float(lock_yaws[other][lock_run[start]])
                turn = float(wrap_angle(performer - stand))
                if low <= turn <= high:
                    continue
                out[other][max(a + min_frames, start - flight) : b] = False
    return out[0], out[1]


def _run_of(contact: BoolArray) -> IntArray:
    """(N,) the index of the contact (``contacts.intervals`` order) each frame is in; -1 off it."""
    run = np.full(contact.size, -1, dtype=np.int64)
    for k, (start, stop) in enumerate(intervals(contact)):
        run[start:stop] = k
    return run


@runtime_checkable
class PelvisHold(Protocol):
    """A stance check that can also find the pelvis poses the legs hold
    (``retarget.robot.stance.StanceCheck.hold_pelvis``)."""

    def hold_pelvis(
        self, feet: FloatArray, pelvis: FloatArray, weights: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(N, 4, 4) pelvis poses and (N, 2, 3) foot positions reached (row weights (N, 18))."""
        ...


#: Weight of the pelvis rows in ``swing_feet_within_reach`` (position; orientation
#: ``PELVIS_PULL · PELVIS_TURN_LENGTH``), against a standing foot's 1 [-]: small, so that the
#: standing feet are met (their remainder ≈ weight² x the pelvis's distance).
PELVIS_PULL = 0.1
#: Metres of pelvis position one radian of pelvis orientation weighs like [m/rad].
PELVIS_TURN_LENGTH = 1.0
#: Weight of a swinging foot's horizontal position rows (its height row weighs 1: a sole stays as
#: high as its track lifts it) far from its contacts [-]: below ``PELVIS_PULL``, so that where the
#: pelvis target and the swing foot cannot both be reached, the swing foot gives way (weights
#: squared: 25x the pelvis's share).
SWING_PULL = 0.02
#: A swinging foot's weight rises linearly from ``SWING_PULL`` to 1 over this time before its
#: landing and after its lift-off [s], so that it joins its locks where it touches the ground.
SWING_RAMP_TIME = 0.2
#: A swing foot's correction is taken only where, with the swing foot where it is, the pelvis
#: would have to give way by more than this [m] (in full from ``PELVIS_GIVE_WAY +
#: GIVE_WAY_RAMP``): the failure class (T1, LAFAN1 frame 1335: 0.34 m). Smaller corrections are
#: left to the IK: moving every swing the solve corrects, or every one moved by more than 3 or
#: 8 cm, cost fallbacks elsewhere (LAFAN1: iCub 4 -> 11-15, Unitree H1-2 4 -> 7, the shipped H1
#: 0 -> 1 with every swing).
PELVIS_GIVE_WAY = 0.15
#: See ``PELVIS_GIVE_WAY`` [m].
GIVE_WAY_RAMP = 0.1
#: Frames solved before (and after) those a swing correction is taken on [frames]: a solve
#: started far from the previous one's configuration converges over these.
HOLD_WARM_UP = 10
#: Width of the moving average of the swing feet's corrections [s].
HOLD_SMOOTHING_TIME = 0.2


def swing_feet_within_reach(
    hold: PelvisHold,
    feet: dict[str, tuple[FloatArray, FloatArray]],
    contacts: dict[str, npt.NDArray[np.bool_]],
    pelvis: tuple[FloatArray, FloatArray],
    frame_period: float,
) -> dict[str, FloatArray]:
    """Swinging feet moved where the legs reach them with the pelvis near its target.

    While one foot stands, the other's position is hard too (level 1), the pelvis soft: a swing
    foot the swing leg cannot reach from where the standing leg holds the pelvis pulls the pelvis
    away, and where the standing leg is pulled to its joint limits the step's level 1 falls back.
    Measured on Booster T1 (LAFAN1, a pivot on the right foot, frames 1332-1340): the left foot
    swung past the right leg beyond the left hip's roll range, the pelvis gave way by 0.47 m and
    level 1 fell back at frame 1335. Here the legs' inverse kinematics (``hold.hold_pelvis``)
    find, frame by frame, the pose nearest the targets with the standing feet hard (weight 1),
    the pelvis pulled (``PELVIS_PULL``) and a swinging foot pulled less (``SWING_PULL`` on its
    horizontal position and yaw, its height hard, rising to 1 over ``SWING_RAMP_TIME`` next to
    its contacts), so the swing foot gives way where it and the pelvis cannot both be reached.
    A second solve with the swing feet's positions hard tells how far the pelvis would have to
    give way with the swing feet where they are; the swing feet's horizontal corrections
    (reached minus target) are taken only where that exceeds ``PELVIS_GIVE_WAY`` (in full from
    ``PELVIS_GIVE_WAY + GIVE_WAY_RAMP``), smoothed over ``HOLD_SMOOTHING_TIME`` and applied,
    except on a swing's first and last frames (lift-off and touch-down stay vertical); feet in
    contact are never moved. (The pelvis pose the
    solve reaches is not taken as the pelvis target: measured on iCub, LAFAN1 frames 2400-2650,
    it left the pelvis further off its target in the step, 0.35 m against 0.22 m, and with the
    swing feet moved too level 1 fell back on 3 steps.)

    Args:
        hold: the legs' inverse kinematics (``StanceCheck``).
        feet: foot body -> ((N, 3) positions [m], (N, 3, 3) rotations) of the foot frames, the
            left foot first.
        contacts: foot body -> (N,) contact flags.
        pelvis: ((N, 3) positions [m], (N, 3, 3) rotations) of the pelvis frame's targets.
        frame_period: time between frames [s].

    Returns:
        foot body -> (N, 3) positions [m].
    """
    names = list(feet)
    count = pelvis[0].shape[0]
    poses = np.repeat(np.eye(4)[None, None], count, axis=0).repeat(2, axis=1)
    weights = np.ones((count, 18))
    ramp = max(1.0, SWING_RAMP_TIME / frame_period)
    pinned = []
    for side, name in enumerate(names):
        poses[:, side, :3, :3] = feet[name][1]
        poses[:, side, :3, 3] = feet[name][0]
        down = np.asarray(contacts[name], dtype=bool)
        share = np.clip((_frames_to_nearest(down) - 1.0) / ramp, 0.0, 1.0)
        pinned.append(np.clip(_frames_to_nearest(down) - 1.0, 0.0, 1.0))
        pull = np.where(down, 1.0, 1.0 + (SWING_PULL - 1.0) * share)
        weights[:, 6 * side] = pull
        weights[:, 6 * side + 1] = pull
        weights[:, 6 * side + 3 : 6 * side + 6] = pull[:, None] * PELVIS_TURN_LENGTH
    weights[:, 12:15] = PELVIS_PULL
    weights[:, 15:18] = PELVIS_PULL * PELVIS_TURN_LENGTH
    target = np.repeat(np.eye(4)[None], count, axis=0)
    target[:, :3, :3] = pelvis[1]
    target[:, :3, 3] = pelvis[0]
    # the pelvis the legs reach with every foot where it is (the swing feet's positions hard),
    # solved on the frames where a foot swings
    fixed = weights.copy()
    fixed[:, [0, 1, 6, 7]] = 1.0
    swinging = ~np.logical_and(*(np.asarray(contacts[name], dtype=bool) for name in names))
    give_way = np.zeros(count)
    rows = np.flatnonzero(swinging)
    if rows.size:
        pelvis_reached, _ = hold.hold_pelvis(poses[rows], target[rows], fixed[rows])
        give_way[rows] = np.linalg.norm(pelvis_reached[:, :3, 3] - pelvis[0][rows], axis=1)
    gate = np.clip((give_way - PELVIS_GIVE_WAY) / GIVE_WAY_RAMP, 0.0, 1.0)
    width = max(1, int(round(HOLD_SMOOTHING_TIME / frame_period)) | 1)
    # the swing feet's solve, on the frames the gate opens and around them (its starts there
    # have ``HOLD_WARM_UP`` frames to converge before the gate's first frame)
    reached = poses[:, :, :3, 3].copy()
    near = _frames_to_nearest(gate > 0.0) <= width + HOLD_WARM_UP
    rows = np.flatnonzero(near & swinging)
    if rows.size:
        _, reached[rows] = hold.hold_pelvis(poses[rows], target[rows], weights[rows])
    positions = {}
    for side, name in enumerate(names):
        swing = ~np.asarray(contacts[name], dtype=bool)
        shift = reached[:, side] - feet[name][0]
        shift[:, 2] = 0.0
        shift = moving_average(np.where(swing[:, None], gate[:, None] * shift, 0.0), width)
        # none on a swing's first and last frames (the lift-off and touch-down stay vertical
        # above the locks)
        shift = shift * pinned[side][:, None]
        positions[name] = feet[name][0] + np.where(swing[:, None], shift, 0.0)
    return positions


def _frames_to_nearest(flags: npt.NDArray[np.bool_]) -> FloatArray:
    """(N,) frames from each frame to the nearest flagged one (0 on one; inf with none)."""
    count = flags.shape[0]
    frames = np.arange(count, dtype=float)
    before = np.where(flags, frames, -np.inf)
    after = np.where(flags, frames, np.inf)
    last = np.maximum.accumulate(before)
    following = np.minimum.accumulate(after[::-1])[::-1]
    return np.asarray(np.minimum(frames - last, following - frames), dtype=float)
