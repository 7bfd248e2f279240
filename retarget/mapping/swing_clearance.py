"""Swing feet kept clear of the standing foot sideways, so the legs never pass through each other.

While one foot passes the other, the performer's feet may be nearer sideways than the robot's
feet are wide (JVRC-1 walking: 84-112 mm between the ankles against 84 mm wide soles, 192 mm at
the reference): the swing foot's position target is hard (level 1), so a target inside the
standing foot puts the robot's feet, ankles and shins through each other whatever the soft
collision dampers ask.

Where a swing foot's sole comes sideways nearer the standing foot's sole than ``gap`` [m] while
the two soles overlap front to back (both soles seen in the standing foot's heading, the swing
foot's orientation included, so a pitched or turned foot counts with its real extent), the swing
target is moved sideways away from the standing foot by what is missing, at most ``gap`` and half
its sole's width (a swing foot crossing far over the standing one, in LAFAN1's turns, was asked to
move up to 0.6 m: skating 0.5 -> 2.0 mm/s, against 0.7 with the bound). The moves are spread over
the swing (a running maximum then a moving average of the same width, so each frame keeps at
least its own move) and faded to nothing next to the contacts (``FADE_FRAMES``): the lift-off and
touch-down stay vertical.

First, a foot landing while the other stands, its sole nearer the standing sole sideways than
``LOCK_GAP_SHARE * gap`` (LAFAN1 -> JVRC-1: 75 mm between the ankles, the hard feet targets
putting the ankles 43 mm into each other), has its whole lock moved sideways away by what is
missing, blended in over the swing before and out over the swing after (:func:`stances_apart`):
the lock stays a lock. Half the swing's gap: with the whole of it, a 5 mm move of one of H1's
LAFAN1 locks ended in six level-1 fallbacks; on LAFAN1 -> JVRC-1 the frames whose ankle targets
overlap (convex pieces) went 111 -> 61 (36 with the whole gap). The move is bounded at
``LOCK_MOVE_BOUNDS`` times ``gap`` and the sole's width: a foot landing crossed over the standing
one (a cross-over step, LAFAN1's stumbles at 113-114 s and 125 s) is moved far enough to stand
beside it, or the hard feet targets put the knees and ankles through each other (LAFAN1 ->
JVRC-1, bound 1: 2.4 % of the output rows with two links in contact, skating 0.97 mm/s; bound 2:
0.8 %). Not unbounded: the largest moves asked for on LAFAN1 are 0.3-0.6 m, out of a short leg's
reach (iCub, with the re-stepped locks of ``mapping.stance``: 28-39 level-1 fallbacks at source
frames 1345-1355 unbounded or at bound 3, none at 2). A landing crossed further than the bound
is moved along the standing foot's heading instead, ahead of it (behind it, for a foot landing
behind), where that clears it within the bound (:func:`_lengthwise_moves`; LAFAN1 -> JVRC-1 at
44 s, 106 s and 125 s: the right foot landing turned 40-80 deg, 0.2-0.4 m across the left one
and 0.06-0.14 m ahead of it). The swing frames' own moves (below) keep their bound.

The feet are seen by their footprints where the robot's dimensions have them (the box bounding
each foot's links: JVRC-1's ankle links stand 8 mm beyond its soles on each side), else by
their soles (``legs.foot_tracks``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from retarget.mapping.contacts import intervals, moving_average
from retarget.mapping.feet import smoothstep

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Half width of the running maximum and of the moving average spreading the moves [frames]
#: (on LAFAN1's 30 fps, 0.1 s each side).
SPREAD_FRAMES = 3
#: A landing foot's lock is moved where its sole comes within this share of ``gap`` of the
#: standing sole [-].
LOCK_GAP_SHARE = 0.5
#: A landing lock moves at most this many times ``gap`` and its sole's width (module docstring) [-].
LOCK_MOVE_BOUNDS = 2.0
#: The moves fade in over this many frames after a lift-off and out before a touch-down, none on
#: the first and last swing frames [frames].
FADE_FRAMES = 3


def swing_feet_apart(
    positions: dict[str, FloatArray],
    rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    sole_corners: dict[str, FloatArray],
    left_foot: str,
    right_foot: str,
    gap: float,
) -> dict[str, FloatArray]:
    """Both swing feet moved sideways clear of the other foot while it stands (module docstring).

    Args:
        positions: foot -> (N, 3) foot frame position targets [m].
        rotations: foot -> (N, 3, 3) foot frame orientation targets (world from foot frame).
        contacts: foot -> (N,) contact flags.
        sole_corners: foot -> (C, 3) sole corners in the foot frame [m].
        left_foot: the left foot's body name (its outward side is the heading's +Y).
        right_foot: the right foot's body name.
        gap: the least sideways distance kept between the soles' facing edges [m], and the
            front-to-back distance over which the requirement fades once the soles no longer
            overlap.

    Returns:
        foot -> (N, 3) positions [m] (the given arrays where nothing moved).
    """
    out = stances_apart(positions, rotations, contacts, sole_corners, left_foot, right_foot, gap)
    moved_locks = dict(out)
    pairs = ((left_foot, right_foot, 1.0), (right_foot, left_foot, -1.0))
    for swing, stand, side in pairs:
        if swing not in positions or stand not in positions:
            continue
        feet = _in_heading(
            moved_locks[swing],
            rotations[swing],
            moved_locks[stand],
            rotations[stand],
            ~contacts[swing] & contacts[stand],
            sole_corners[swing],
            sole_corners[stand],
        )
        move = _sideways_moves(feet, side, gap)
        spread = _spread(move, contacts[swing])
        if np.any(spread):
            out[swing] = moved_locks[swing] + spread
    return out


def stances_apart(
    positions: dict[str, FloatArray],
    rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    sole_corners: dict[str, FloatArray],
    left_foot: str,
    right_foot: str,
    gap: float,
) -> dict[str, FloatArray]:
    """Each landing foot's lock moved sideways clear of the foot already standing (module
    docstring): the whole contact by one horizontal move, blended in over the swing before it and
    out over the swing after, so the lock stays a lock and the track stays smooth.

    The contacts are taken in the order they begin; a contact that begins while the other foot
    stands is the one moved (it stepped into the other's place), by the largest move any of its
    frames standing on both feet needs (:func:`_sideways_moves`, bounded: module docstring).
    Arguments and result as :func:`swing_feet_apart`.
    """
    out = {foot: np.asarray(p, dtype=float).copy() for foot, p in positions.items()}
    if left_foot not in positions or right_foot not in positions:
        return dict(positions)
    sides = {left_foot: (right_foot, 1.0), right_foot: (left_foot, -1.0)}
    runs = sorted(
        (start, stop, foot) for foot in sides for start, stop in intervals(contacts[foot])
    )
    moved = False
    done: set[tuple[str, int]] = set()
    for start, stop, foot in runs:
        done.add((foot, start))
        other, side = sides[foot]
        if not contacts[other][start]:
            continue  # the other foot lands later: its own contact is moved
        began = _run_start(contacts[other], start)
        if (other, began) not in done:
            continue
        standing = np.zeros(contacts[foot].size, dtype=bool)
        end = began + int(np.argmin(np.append(contacts[other][began:], False)))
        standing[start : min(stop, end)] = True
        feet = _in_heading(
            out[foot],
            rotations[foot],
            out[other],
            rotations[other],
            standing,
            sole_corners[foot],
            sole_corners[other],
        )
        bound = LOCK_MOVE_BOUNDS * (gap + _sole_width(sole_corners[foot]))
        move = _sideways_moves(feet, side, LOCK_GAP_SHARE * gap, bound=bound)
        lengthwise = _lengthwise_moves(feet, side, LOCK_GAP_SHARE * gap)
        across = _sideways_moves(feet, side, LOCK_GAP_SHARE * gap, bound=np.inf)
        rows = feet.frames  # the moves are zero on every other frame: measure these only
        along = float(np.linalg.norm(lengthwise[rows], axis=1).max(initial=0.0))
        if (
            float(np.linalg.norm(across[rows], axis=1).max(initial=0.0)) > bound
            and 0.0 < along <= bound
        ):
            move = lengthwise  # crossed beyond the bound, ahead of or behind the standing foot
        size = np.linalg.norm(move[rows], axis=1)
        if size.max(initial=0.0) <= 0.0:
            continue
        shift = _lock_shift(move[rows[int(np.argmax(size))]], contacts[foot], start, stop)
        if shift is None:
            continue
        out[foot] += shift
        moved = True
    return out if moved else dict(positions)


def _run_start(contact: BoolArray, frame: int) -> int:
    """The first frame of the contact run holding ``frame`` (``contact[frame]`` True)."""
    before = np.flatnonzero(~contact[:frame])
    return int(before[-1]) + 1 if before.size else 0


def _sole_width(corners: FloatArray) -> float:
    """A sole's width: the spread of its corners across the foot (the foot frame's Y) [m]."""
    return float(np.ptp(np.asarray(corners, dtype=float)[:, 1]))


def _lock_shift(shift: FloatArray, contact: BoolArray, start: int, stop: int) -> FloatArray | None:
    """(N, 3) ``shift`` on the contact ``[start, stop)`` and on the swing frames next to it,
    blended from nothing over the swing before it and back over the swing after it, the first
    and last frame of each swing at its neighbouring lock (lift-off and touch-down stay vertical);
    held to the clip's ends where there is no contact beyond. None: a swing of a single frame
    next to the contact (it cannot stand above both locks)."""
    n = contact.size
    weight = np.zeros(n)
    weight[start:stop] = 1.0
    before = np.flatnonzero(contact[:start])
    if before.size:
        first, last = int(before[-1]) + 1, start - 1  # the swing's frames
        if last == first:
            return None
        if last > first:
            weight[first : last + 1] = smoothstep(
                (np.arange(first, last + 1) - first) / (last - first)
            )
    else:
        weight[:start] = 1.0
    after = np.flatnonzero(contact[stop:])
    if after.size:
        first, last = stop, stop + int(after[0]) - 1
        if last == first:
            return None
        if last > first:
            weight[first : last + 1] = smoothstep(
                (last - np.arange(first, last + 1)) / (last - first)
            )
    else:
        weight[stop:] = 1.0
    return weight[:, None] * np.asarray(shift, dtype=float)[None, :]


class _Heading(NamedTuple):
    """Two feet on some of N frames seen in the standing foot's heading."""

    frame_count: int  # N
    frames: npt.NDArray[np.int64]  # (M,) the frames
    moving: FloatArray  # (M, C, 2) the swing foot's corners: forward, left [m]
    standing: FloatArray  # (M, C, 2) the standing foot's corners [m]
    forward: FloatArray  # (M, 3) the heading's horizontal forward unit axis
    left: FloatArray  # (M, 3) its horizontal left unit axis

    def shortfall(self, side: float, gap: float) -> FloatArray:
        """(M,) how much nearer sideways than ``gap`` the swing corners are to the standing
        ones, the swing foot on the standing foot's ``side`` (+1: left) [m] (< 0: apart)."""
        inner_swing = (side * self.moving[..., 1]).min(axis=1)
        inner_stand = (side * self.standing[..., 1]).max(axis=1)
        return np.asarray(gap - (inner_swing - inner_stand), dtype=float)


def _in_heading(
    swing_position: FloatArray,
    swing_rotation: FloatArray,
    stand_position: FloatArray,
    stand_rotation: FloatArray,
    active: BoolArray,
    swing_corners: FloatArray,
    stand_corners: FloatArray,
) -> _Heading:
    """Both feet's corners on the ``active`` frames ((N,) flags) in the standing foot's heading."""
    frames = np.flatnonzero(active)
    forward = stand_rotation[frames][:, :, 0].copy()
    forward[:, 2] = 0.0
    # A standing foot's forward axis is never vertical; its heading is the horizontal part.
    forward /= np.maximum(np.linalg.norm(forward, axis=1, keepdims=True), 1e-9)
    left = np.column_stack([-forward[:, 1], forward[:, 0], np.zeros(frames.size)])
    origin = stand_position[frames]

    def extents(position: FloatArray, rotation: FloatArray, corners: FloatArray) -> FloatArray:
        """(M, C, 2) corners in the standing foot's heading: forward, left [m]."""
        world = position[frames][:, None, :] + np.einsum("nij,cj->nci", rotation[frames], corners)
        relative = world - origin[:, None, :]
        return np.stack(
            [
                np.einsum("nci,ni->nc", relative, forward),
                np.einsum("nci,ni->nc", relative, left),
            ],
            axis=-1,
        )

    moving = extents(swing_position, swing_rotation, swing_corners)
    standing = extents(stand_position, stand_rotation, stand_corners)
    return _Heading(int(active.size), frames, moving, standing, forward, left)


def _sideways_moves(
    feet: _Heading, side: float, gap: float, *, bound: float | None = None
) -> FloatArray:
    """(N, 3) horizontal moves putting the swing sole ``gap`` beside the standing one where needed.

    ``side`` is +1 for a swing foot on the standing foot's left (+Y of its heading), -1 on its
    right. Zero on the frames ``feet`` leaves out. ``bound``: the largest move [m]; None: ``gap``
    and half the swing sole's width.
    """
    move = np.zeros((feet.frame_count, 3))
    if feet.frames.size == 0:
        return move
    moving, standing = feet.moving, feet.standing
    separation = np.maximum(
        moving[..., 0].min(axis=1) - standing[..., 0].max(axis=1),
        standing[..., 0].min(axis=1) - moving[..., 0].max(axis=1),
    )
    overlap = 1.0 - smoothstep(separation / max(gap, 1e-9))
    # A swing foot crossing far over the standing one (a turn, a cross step) is moved no further
    # than a foot that half overlaps it: ``gap`` and half the swing sole's width.
    width = np.ptp(moving[..., 1], axis=1)
    largest = gap + 0.5 * width if bound is None else bound
    missing = np.clip(feet.shortfall(side, gap), 0.0, largest) * overlap
    move[feet.frames] = (side * missing)[:, None] * feet.left
    return move


def _lengthwise_moves(feet: _Heading, side: float, gap: float) -> FloatArray:
    """(N, 3) horizontal moves along the standing foot's heading ending what
    :func:`_sideways_moves` asks for (same arguments, unbounded) the other way: the swing sole
    put ``gap`` ahead of the standing one, or behind it where its middle is behind the standing
    sole's. Zero on the frames ``feet`` leaves out or where no sideways move is needed."""
    move = np.zeros((feet.frame_count, 3))
    if feet.frames.size == 0:
        return move
    moving, standing = feet.moving, feet.standing
    ahead = moving[..., 0].mean(axis=1) >= standing[..., 0].mean(axis=1)
    onwards = gap - (moving[..., 0].min(axis=1) - standing[..., 0].max(axis=1))
    back = gap - (standing[..., 0].min(axis=1) - moving[..., 0].max(axis=1))
    missing = np.where(ahead, np.maximum(onwards, 0.0), -np.maximum(back, 0.0))
    needed = feet.shortfall(side, gap) > 0.0
    move[feet.frames] = np.where(needed, missing, 0.0)[:, None] * feet.forward
    return move


def _spread(move: FloatArray, contact: BoolArray) -> FloatArray:
    """Moves spread over the swing and faded next to the contacts (module docstring)."""
    if not np.any(move):
        return move
    size = 2 * SPREAD_FRAMES + 1
    magnitude = np.linalg.norm(move, axis=1)
    padded = np.pad(magnitude, SPREAD_FRAMES)
    window = np.lib.stride_tricks.sliding_window_view(padded, size)
    biggest = window.argmax(axis=1) + np.arange(magnitude.size)  # index in ``padded``
    source = np.clip(biggest - SPREAD_FRAMES, 0, magnitude.size - 1)
    held = move[source]  # each frame takes the largest move within SPREAD_FRAMES
    spread = moving_average(held, size)
    down = np.flatnonzero(contact)
    if down.size:
        at = np.arange(contact.size)
        j = np.clip(np.searchsorted(down, at), 1, down.size)
        gap = np.minimum(np.abs(at - down[j - 1]), np.abs(down[np.minimum(j, down.size - 1)] - at))
        spread = spread * smoothstep((gap - 1.0) / FADE_FRAMES)[:, None]
    return np.asarray(spread)
