"""Foot contact detection from the performer's foot height and speed, with hysteresis.

A foot is watched at two points, its ankle (the heel side) and its toe joint. Each point's
*ground level* is its lowest height in the clip (a low percentile, robust to noise). A point is
"down" when it is close to its ground level and slow; the foot is in contact while one of its points
is down. Two thresholds per quantity give hysteresis: a contact starts only when a point is within
``enter_height`` and slower than ``enter_speed``, and lasts while it stays within ``exit_height``
and slower than ``exit_speed``. Contacts shorter than ``min_contact_time`` are dropped and gaps
shorter than ``min_gap_time`` are closed, so there is no chatter.

Vectorised: the hysteresis state is "inside a run of *stay* frames, at or after the run's first
*enter* frame", computed with cumulative sums, no loop over frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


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
    """

    enter_height: float = 0.03
    exit_height: float = 0.06
    enter_speed: float = 0.5
    exit_speed: float = 1.0
    ground_percentile: float = 2.0
    smoothing_time: float = 0.1
    min_contact_time: float = 0.06
    min_gap_time: float = 0.05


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
        min_gap=int(round(settings.min_gap_time / frame_period)),
    )
