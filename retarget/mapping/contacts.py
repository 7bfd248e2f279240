"""Foot contact detection from the performer's foot height and speed, with hysteresis.

A foot is watched at two points, its ankle (the heel side) and its toe joint. Each point's
*ground level* is its lowest height in the clip (a low percentile, robust to noise). A point is
"down" when it is close to its ground level and slow; the foot is in contact while one of its points
is down. Two thresholds per quantity give hysteresis: a contact starts only when a point is within
``enter_height`` and slower than ``enter_speed``, and lasts while it stays within ``exit_height``
and slower than ``exit_speed``. Contacts shorter than ``min_contact_time`` are dropped and gaps
shorter than ``min_gap_time`` (and than 2 frames) are closed, so there is no chatter.

A detected contact may still drift: the performer's foot slides or pivots while on the ground (the
mocap solve, or a shuffle). A lock over the whole contact then sits far from the performer's foot
at its ends. ``split_drifting_contacts`` cuts such a contact where both watched points have moved
more than ``split_distance`` (or the foot has turned more than ``split_yaw``) since the piece began,
with a short swing of ``step_time`` between the pieces: a small step, taken only while the other
foot is down.

Vectorised: the hysteresis state is "inside a run of *stay* frames, at or after the run's first
*enter* frame", computed with cumulative sums, no loop over frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class ContactSettings:
    """Thresholds of contact detection (performer's scale, before any robot scaling).

    Attributes:
        enter_height: height above the point's ground level under which a contact may start [m].
        exit_height: height above the ground level over which a contact ends [m].
        enter_speed: speed under which a contact may start [m/s].
        exit_speed: speed over which a contact ends [m/s].
        ground_percentile: percentile of a point's height over the clip taken as its ground level.
        smoothing_time: width of the moving average applied to speeds [s].
        min_contact_time: contacts shorter than this are dropped [s].
        min_gap_time: gaps between contacts shorter than this are closed [s].
        split_distance: a contact is split when both watched points have moved more than this,
            horizontally, since the start of the current piece [m].
        split_yaw: a contact is split when the foot's heading (ankle -> toe) has turned more than
            this since the start of the current piece [rad].
        step_time: duration of the swing inserted at a split [s] (at least 2 frames).
    """

    enter_height: float = 0.03
    exit_height: float = 0.06
    enter_speed: float = 0.5
    exit_speed: float = 1.0
    ground_percentile: float = 2.0
    smoothing_time: float = 0.1
    min_contact_time: float = 0.06
    min_gap_time: float = 0.05
    split_distance: float = 0.05
    split_yaw: float = 0.4
    step_time: float = 0.1


def moving_average(values: FloatArray, width: int) -> FloatArray:
    """Centred moving average along axis 0 (edges use the available samples).

    Args:
        values: (N, ...) samples.
        width: window length in samples (odd works best; 1 returns the input).

    Returns:
        (N, ...) smoothed samples.
    """
    if width <= 1 or values.shape[0] < 2:
        return values
    half = width // 2
    padded = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    count = values.shape[0]
    low = np.clip(np.arange(count) - half, 0, count)
    high = np.clip(np.arange(count) + half + 1, 0, count)
    shape = (-1,) + (1,) * (values.ndim - 1)
    return (padded[high] - padded[low]) / (high - low).reshape(shape)


def point_speeds(positions: FloatArray, frame_period: float, smoothing_time: float) -> FloatArray:
    """Smoothed speed of a point.

    Args:
        positions: (N, 3) positions [m].
        frame_period: time between frames [s].
        smoothing_time: moving-average width [s].

    Returns:
        (N,) speeds [m/s].
    """
    if positions.shape[0] < 2:
        return np.zeros(positions.shape[0])
    velocity = np.gradient(positions, frame_period, axis=0)
    width = max(1, int(round(smoothing_time / frame_period)) | 1)
    return np.asarray(np.linalg.norm(moving_average(velocity, width), axis=1))


def hysteresis(enter: BoolArray, stay: BoolArray) -> BoolArray:
    """Two-threshold switch: on at an ``enter`` frame, off at the first frame that is not ``stay``.

    Args:
        enter: (N,) frames where the state may switch on (implies ``stay``).
        stay: (N,) frames where an on state stays on.

    Returns:
        (N,) the state.
    """
    enter = enter & stay
    run_start = stay & ~np.concatenate([[False], stay[:-1]])
    run_id = np.cumsum(run_start)
    entered = np.cumsum(enter)
    # number of enter frames before the start of each frame's run
    before_run = np.zeros(int(run_id.max()) + 1 if run_id.size else 1, dtype=entered.dtype)
    starts = np.flatnonzero(run_start)
    before_run[run_id[starts]] = entered[starts] - enter[starts]
    return stay & (entered - before_run[run_id] > 0)


def intervals(mask: BoolArray) -> list[tuple[int, int]]:
    """Runs of True as half-open index intervals.

    Args:
        mask: (N,) booleans.

    Returns:
        [(start, stop), ...] with ``mask[start:stop]`` all True.
    """
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def clean_contacts(mask: BoolArray, min_contact: int, min_gap: int) -> BoolArray:
    """Close short gaps, then drop short contacts.

    Args:
        mask: (N,) raw contact flags.
        min_contact: contacts with fewer frames are dropped.
        min_gap: gaps with fewer frames between two contacts are closed.

    Returns:
        (N,) cleaned flags.
    """
    out = mask.copy()
    runs = intervals(out)
    for (_, stop), (start, _) in zip(runs[:-1], runs[1:], strict=True):
        if start - stop < min_gap:
            out[stop:start] = True
    for start, stop in intervals(out):
        if stop - start < min_contact:
            out[start:stop] = False
    return out


def ground_level(heights: FloatArray, percentile: float) -> float:
    """A point's height when it rests on the ground: a low percentile over the clip [m].

    Args:
        heights: (N,) heights [m].
        percentile: the percentile (0-100).

    Returns:
        The level [m].
    """
    return float(np.percentile(heights, percentile))


def detect_foot_contacts(
    points: list[FloatArray], frame_period: float, settings: ContactSettings | None = None
) -> BoolArray:
    """Contact flags of one foot watched at several points (ankle, toe).

    Args:
        points: (N, 3) positions of each watched point [m], Z up.
        frame_period: time between frames [s].
        settings: thresholds; defaults when None.

    Returns:
        (N,) True while the foot is in contact.
    """
    settings = settings or ContactSettings()
    count = points[0].shape[0]
    enter = np.zeros(count, dtype=bool)
    stay = np.zeros(count, dtype=bool)
    for positions in points:
        height = positions[:, 2] - ground_level(positions[:, 2], settings.ground_percentile)
        speed = point_speeds(positions, frame_period, settings.smoothing_time)
        point_stay = (height < settings.exit_height) & (speed < settings.exit_speed)
        point_enter = (height < settings.enter_height) & (speed < settings.enter_speed)
        stay |= point_stay
        enter |= point_enter
    raw = hysteresis(enter, stay)
    return clean_contacts(
        raw,
        min_contact=min(count, int(round(settings.min_contact_time / frame_period))),
        min_gap=max(2, int(round(settings.min_gap_time / frame_period))),
    )


def _window_all(mask: BoolArray, start: IntArray, stop: IntArray) -> BoolArray:
    """For each ``[start, stop)`` window (clipped to the array), whether ``mask`` is all True."""
    count = np.concatenate([[0], np.cumsum(mask)])
    start = np.clip(start, 0, mask.size)
    stop = np.clip(stop, 0, mask.size)
    return np.asarray(count[stop] - count[start] == stop - start)


def _headings(points: list[FloatArray]) -> FloatArray | None:
    """(N,) unwrapped-free heading of the first -> second point [rad], None with one point."""
    if len(points) < 2:
        return None
    direction = points[1][:, :2] - points[0][:, :2]
    return np.asarray(np.arctan2(direction[:, 1], direction[:, 0]))


def split_drifting_contacts(
    points: list[FloatArray],
    contact: BoolArray,
    frame_period: float,
    settings: ContactSettings | None = None,
    *,
    other_contact: BoolArray | None = None,
) -> BoolArray:
    """Cut contacts whose foot drifts into pieces separated by a short step (module docstring).

    A piece ends at the first frame where every watched point is farther than ``split_distance``
    from where it was at the piece's start, or the heading has turned by more than ``split_yaw``.
    The step's swing (``step_time``, at least 2 frames) is centred there; it is taken only where
    both pieces keep ``min_contact_time`` and, when ``other_contact`` is given, the other foot is
    in contact from the frame before the step to the frame after it (else the next frame where
    that holds is used; none: the contact is left whole from there on).

    Args:
        points: (N, 3) positions of each watched point (ankle first, then toe) [m].
        contact: (N,) contact flags (e.g. from ``detect_foot_contacts``).
        frame_period: time between frames [s].
        settings: thresholds; defaults when None.
        other_contact: (N,) contact flags of the other foot, or None.

    Returns:
        (N,) contact flags with the steps cut out.
    """
    settings = settings or ContactSettings()
    out = contact.copy()
    step = max(2, int(round(settings.step_time / frame_period)))
    min_piece = max(1, int(round(settings.min_contact_time / frame_period)))
    heading = _headings(points)
    for start, stop in intervals(contact):
        anchor = start
        while stop - anchor >= 2 * min_piece + step:
            frames = np.arange(anchor, stop)
            drift = np.min(
                [np.linalg.norm(p[frames, :2] - p[anchor, :2], axis=1) for p in points], axis=0
            )
            moved = drift > settings.split_distance
            if heading is not None:
                turn = np.angle(np.exp(1j * (heading[frames] - heading[anchor])))
                moved |= np.abs(turn) > settings.split_yaw
            gap_start = frames - step // 2
            feasible = (
                moved & (gap_start - anchor >= min_piece) & (stop - (gap_start + step) >= min_piece)
            )
            if other_contact is not None:
                feasible &= _window_all(other_contact, gap_start - 1, gap_start + step + 1)
            hits = np.flatnonzero(feasible)
            if hits.size == 0:
                break
            cut = int(gap_start[hits[0]])
            out[cut : cut + step] = False
            anchor = cut + step
    return out
