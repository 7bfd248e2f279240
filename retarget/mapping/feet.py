"""Foot targets: locked on the ground during contacts, lifted clear of it in swing.

Given a foot's *free* target (the scaled performer's foot, robot frame orientation) and its contact
flags, the track is built in four vectorised passes:

1. **Lock.** During each contact the target is flat (a pure yaw composed with the robot foot's rest
   orientation), at ``ankle_height`` (sole on ``z = 0``), at the contact's mean horizontal position
   and mean yaw, constant over the whole contact.
2. **Join.** In swing the free target is shifted by an offset that joins the lock before and the
   lock after (smoothstep in time, rotations along the geodesic), so the target is continuous at
   every contact transition and the correction is spread over the whole swing. Before the first and
   after the last contact the offset fades out over ``blend_frames``.
3. **Pin.** Near each transition the horizontal position and the orientation are pulled onto the
   neighbouring lock (weight 1 on the first / last swing frame, fading to 0 over ``lift_frames``),
   so the foot leaves the ground vertically and lands vertically: it never moves horizontally while
   its sole is on the ground.
4. **Clear.** In swing the target is raised where needed so that the lowest corner of its sole is at
   least a floor above the ground: no penetration and no grazing (a pitched foot's toe or heel is
   what goes lowest, not the ankle). The floor is ``clearance`` on the first / last swing frame and
   rises to ``swing_clearance`` as the pin fades (by the same weight), so the foot gains height as
   it is let go horizontally and in orientation, and comes down as it is pinned above its landing
   spot.

SPEC §5 measures foot skating as the horizontal speed of the lowest sole corner while it is within
5 mm of the ground; passes 3 and 4 with ``clearance`` above that band make a swing foot leave the
band before it moves and move only above it. The higher swing floor is the margin for the IK: a
swing foot's orientation is only a soft task, and where the robot's ankle cannot follow it (joint
limits, fast toe-off pivots) the sole ends up a few degrees off its target; 5° over a 0.13 m
half-sole is 11 mm, which a 10 mm floor does not absorb (measured: g1 on CMU 131_01, shuffling
steps 10 mm up grazed the floor at 0.4 m/s, 7.0 mm/s mean skating; JVRC-1 on LAFAN1, toe-off
pivots held with the toe 10 mm up dipped to 2-3 mm at 1-5 m/s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from retarget.mapping.calibration import level_frame_from_forward
from retarget.mapping.contacts import intervals
from retarget.mapping.rotations import along_geodesic, transposed

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


#: ``within_reach(rotations, frames)``: (M, 3, 3) swing foot orientations at the (M,) frames ->
#: the nearest ones the robot's leg can take there.
SwingReach = Callable[[FloatArray, IntArray], FloatArray]


@dataclass(frozen=True)
class FootTrack:
    """A foot's targets.

    Attributes:
        positions: (N, 3) foot frame positions [m].
        rotations: (N, 3, 3) foot frame orientations (world from foot frame).
        contact: (N,) True on the frames where the target is locked.
    """

    positions: FloatArray
    rotations: FloatArray
    contact: BoolArray


def smoothstep(u: FloatArray) -> FloatArray:
    """``3u² - 2u³`` on ``u`` clipped to [0, 1]: 0 -> 0, 1 -> 1, zero slope at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return np.asarray(u * u * (3.0 - 2.0 * u))


def yaw_rotations(yaw: FloatArray) -> FloatArray:
    """(N, 3, 3) rotations about +Z by ``yaw`` [rad]."""
    return level_frame_from_forward(np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1))


def lowest_corner_heights(
    positions: FloatArray, rotations: FloatArray, corners: FloatArray
) -> FloatArray:
    """Height of the lowest sole corner of each foot pose [m].

    Args:
        positions: (N, 3) foot frame positions [m].
        rotations: (N, 3, 3) foot frame orientations.
        corners: (C, 3) sole corners in the foot frame [m].

    Returns:
        (N,) heights.
    """
    corner_heights = positions[:, 2:3] + rotations[:, 2, :] @ corners.T
    return np.asarray(corner_heights.min(axis=1))


def lift_soles_to(
    positions: FloatArray, rotations: FloatArray, corners: FloatArray, floor: FloatArray | float
) -> None:
    """Raise each foot pose (in place) until its lowest sole corner is at least ``floor`` high [m].

    Args:
        positions: (N, 3) foot frame positions [m], changed in place.
        rotations: (N, 3, 3) foot frame orientations.
        corners: (C, 3) sole corners in the foot frame [m].
        floor: (N,) or scalar lowest allowed corner height [m].
    """
    needed = floor - lowest_corner_heights(positions, rotations, corners)
    positions[:, 2] += np.maximum(needed, 0.0)


def contact_locks(
    free_positions: FloatArray,
    free_rotations: FloatArray,
    contact: BoolArray,
    rest_rotation: FloatArray,
    ankle_height: float,
) -> tuple[FloatArray, FloatArray]:
    """Where each contact is locked: its mean horizontal position and mean yaw (pass 1).

    Args:
        free_positions: (N, 3) the scaled performer's foot positions [m].
        free_rotations: (N, 3, 3) the performer's foot orientations, robot rest offset included.
        contact: (N,) contact flags.
        rest_rotation: (3, 3) the robot foot frame's orientation when standing flat facing +X.
        ankle_height: height of the foot frame when the sole is flat on the ground [m].

    Returns:
        ``(positions, yaws)``: (R, 3) positions [m] and (R,) yaws [rad] of the R contacts
        (``contacts.intervals(contact)``), the yaw being that of the foot's forward axis.
    """
    runs = np.array(intervals(contact), dtype=np.int64).reshape(-1, 2)
    starts, stops = runs[:, 0], runs[:, 1]
    in_contact = np.flatnonzero(contact)
    run_of = np.searchsorted(starts, in_contact, side="right") - 1
    lengths = (stops - starts).astype(float)
    heading = (free_rotations[in_contact] @ rest_rotation.T)[:, :, 0]
    mean_x = np.bincount(run_of, free_positions[in_contact, 0], minlength=len(starts)) / lengths
    mean_y = np.bincount(run_of, free_positions[in_contact, 1], minlength=len(starts)) / lengths
    yaw = np.arctan2(
        np.bincount(run_of, heading[:, 1], minlength=len(starts)),
        np.bincount(run_of, heading[:, 0], minlength=len(starts)),
    )
    positions = np.column_stack([mean_x, mean_y, np.full(len(starts), ankle_height)])
    return positions, np.asarray(yaw)


def foot_yaws(free_rotations: FloatArray, rest_rotation: FloatArray) -> FloatArray:
    """(N,) yaw [rad] of the foot's forward axis on every frame, as ``contact_locks``'s yaws.

    Args:
        free_rotations: (N, 3, 3) the performer's foot orientations, robot rest offset included.
        rest_rotation: (3, 3) the robot foot frame's orientation when standing flat facing +X.
    """
    heading = (free_rotations @ rest_rotation.T)[:, :, 0]
    return np.asarray(np.arctan2(heading[:, 1], heading[:, 0]))


def _pin_weights(
    contact: BoolArray, runs: IntArray, lift_frames: float
) -> tuple[FloatArray, IntArray]:
    """Per frame, how much a swing frame is pinned to a neighbouring lock, and to which contact.

    The first swing frame after a contact and the last one before a contact have weight 1; the
    weight fades to 0 over ``lift_frames`` (over half the swing when that is shorter, so a swing is
    never pinned to both of its locks at once).

    Returns:
        ``(weight, run)``: (N,) weights in [0, 1] (0 in contact) and (N,) index of the contact
        pinned to (-1 where the weight is 0).
    """
    frames = np.arange(contact.size)
    starts, stops = runs[:, 0], runs[:, 1]
    before = np.searchsorted(stops, frames, side="right") - 1  # last contact ended by now
    after = np.searchsorted(starts, frames, side="right")  # next contact to start
    has_before, has_after = before >= 0, after < len(starts)
    since = np.where(has_before, frames - stops[np.maximum(before, 0)] + 1.0, np.inf)
    until = np.where(has_after, starts[np.minimum(after, len(starts) - 1)] - frames, np.inf)
    gap = np.where(has_before & has_after, since + until - 1.0, np.inf)
    span = np.minimum(lift_frames, np.maximum((gap - 1.0) / 2.0, 1e-9))
    weight_before = 1.0 - smoothstep((since - 1.0) / span)
    weight_after = 1.0 - smoothstep((until - 1.0) / span)
    use_before = weight_before >= weight_after
    weight = np.where(contact, 0.0, np.where(use_before, weight_before, weight_after))
    run = np.where(use_before, before, after)
    return np.asarray(weight), np.where(weight > 0.0, run, -1).astype(np.int64)


def foot_track(
    free_positions: FloatArray,
    free_rotations: FloatArray,
    contact: BoolArray,
    *,
    rest_rotation: FloatArray,
    ankle_height: float,
    sole_corners: FloatArray,
    blend_frames: int,
    lift_frames: float,
    clearance: float,
    locks: tuple[FloatArray, FloatArray] | None = None,
    swing_clearance: float | None = None,
    within_reach: SwingReach | None = None,
) -> FootTrack:
    """Lock a foot during its contacts and keep it clear of the ground in swing (module docstring).

    Args:
        free_positions: (N, 3) the scaled performer's foot positions [m].
        free_rotations: (N, 3, 3) the performer's foot orientations, robot rest offset included.
        contact: (N,) contact flags.
        rest_rotation: (3, 3) the robot foot frame's orientation when standing flat facing +X.
        ankle_height: height of the foot frame when the sole is flat on the ground [m].
        sole_corners: (C, 3) sole corners in the foot frame [m].
        blend_frames: fade of the lock offset before the first / after the last contact [frames].
        lift_frames: frames over which a swing foot is pinned above its lock at a transition.
        clearance: lowest sole corner height kept in swing at a transition (first / last swing
            frame) [m].
        locks: ``(positions, yaws)`` of the contacts' locks (``contact_locks``, possibly
            adjusted); None: ``contact_locks`` of the free target.
        swing_clearance: lowest sole corner height kept in swing away from the transitions [m]
            (the floor rises from ``clearance`` as the pin fades); None: ``clearance``.
        within_reach: ``within_reach(rotations, frames)``: the swing orientations the robot's leg
            can take at those frames (``retarget.mapping.legs._swing_reach``), applied after
            the join and before the pin (so the pin still lands the foot in its lock); None: the
            performer's, joined.

    Returns:
        The track.
    """
    positions = free_positions.copy()
    rotations = free_rotations.copy()
    floor = np.full(contact.size, clearance)
    runs = np.array(intervals(contact), dtype=np.int64).reshape(-1, 2)
    if runs.shape[0] > 0:
        if locks is None:
            locks = contact_locks(
                free_positions, free_rotations, contact, rest_rotation, ankle_height
            )
        lock_positions = np.asarray(locks[0], dtype=float)
        lock_rotations = yaw_rotations(np.asarray(locks[1], dtype=float)) @ rest_rotation
        _join_locks(
            (positions, rotations),
            (free_positions, free_rotations),
            contact,
            runs,
            (lock_positions, lock_rotations),
            blend_frames,
        )
        if within_reach is not None:
            swinging = np.flatnonzero(~contact)
            rotations[swinging] = within_reach(rotations[swinging], swinging)
        weight, run = _pin_weights(contact, runs, lift_frames)
        pinned = np.flatnonzero(weight > 0.0)
        if pinned.size:
            w = weight[pinned]
            lock_p, lock_r = lock_positions[run[pinned]], lock_rotations[run[pinned]]
            positions[pinned, :2] += w[:, None] * (lock_p[:, :2] - positions[pinned, :2])
            rotations[pinned] = along_geodesic(rotations[pinned], lock_r, w)
        if swing_clearance is not None:
            floor = swing_clearance + (clearance - swing_clearance) * weight
    swing = ~contact
    lifted = positions[swing]
    lift_soles_to(lifted, rotations[swing], sole_corners, floor[swing])
    positions[swing] = lifted
    return FootTrack(positions, rotations, contact.copy())


def _join_locks(
    track: tuple[FloatArray, FloatArray],
    free: tuple[FloatArray, FloatArray],
    contact: BoolArray,
    runs: IntArray,
    locks: tuple[FloatArray, FloatArray],
    blend_frames: int,
) -> None:
    """Passes 1 and 2 (module docstring), in place on the ``track`` positions and rotations."""
    positions, rotations = track
    free_positions, free_rotations = free
    lock_positions, lock_rotations = locks
    starts, stops = runs[:, 0], runs[:, 1]
    in_contact = np.flatnonzero(contact)
    run_of = np.searchsorted(starts, in_contact, side="right") - 1
    positions[in_contact] = lock_positions[run_of]
    rotations[in_contact] = lock_rotations[run_of]

    last, first = stops - 1, starts
    shift_end = lock_positions - free_positions[last]
    shift_start = lock_positions - free_positions[first]
    turn_end = lock_rotations @ transposed(free_rotations[last])
    turn_start = lock_rotations @ transposed(free_rotations[first])

    swing = np.flatnonzero(~contact)
    between = swing[(swing > first[0]) & (swing < last[-1])]
    if between.size:
        k = np.searchsorted(stops, between, side="right") - 1
        weight = smoothstep((between - last[k]) / (first[k + 1] - last[k]).astype(float))
        positions[between] += (1.0 - weight)[:, None] * shift_end[k] + (
            weight[:, None] * shift_start[k + 1]
        )
        rotations[between] = (
            along_geodesic(turn_end[k], turn_start[k + 1], weight) @ free_rotations[between]
        )
    for frames, boundary, shift, turn in (
        (swing[swing < first[0]], first[0], shift_start[0], turn_start[0]),
        (swing[swing > last[-1]], last[-1], shift_end[-1], turn_end[-1]),
    ):
        if frames.size == 0:
            continue
        distance = np.abs(frames - boundary).astype(float)
        weight = smoothstep(1.0 - distance / (blend_frames + 1.0))
        positions[frames] += weight[:, None] * shift
        identity = np.broadcast_to(np.eye(3), (frames.size, 3, 3))
        turns = along_geodesic(identity, np.broadcast_to(turn, (frames.size, 3, 3)), weight)
        rotations[frames] = turns @ free_rotations[frames]


def sole_corners_of(
    corners: FloatArray | None,
    rest_rotation: FloatArray,
    ankle_height: float,
    foot_length: float,
) -> FloatArray:
    """The sole corners to clear the ground with: the robot's, or a stand-in when unknown.

    Args:
        corners: (C, 3) measured corners in the foot frame [m], or None.
        rest_rotation: (3, 3) the foot frame's orientation standing flat, facing +X.
        ankle_height: foot frame height above the flat sole [m].
        foot_length: sole length [m].

    Returns:
        (C, 3) corners in the foot frame [m]; the stand-in is the heel, middle and toe of a
        ``foot_length`` sole ``ankle_height`` under the foot frame.
    """
    if corners is not None:
        return np.asarray(corners, dtype=float).reshape(-1, 3)
    half = 0.5 * foot_length
    world = np.array(
        [[half, 0.0, -ankle_height], [0.0, 0.0, -ankle_height], [-half, 0.0, -ankle_height]]
    )
    return np.asarray(world @ rest_rotation)
