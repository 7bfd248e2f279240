"""Re-steps: a standing foot whose lock lags the performer's pivoting foot is lifted and put down
again while the other foot stands (``stance.restep_lagging_contacts``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget import body
from retarget.mapping.calibration import body_rotations, calibrate
from retarget.mapping.contacts import intervals
from retarget.mapping.legs import foot_contacts
from retarget.mapping.rest import rest_pose
from retarget.mapping.settings import MappingSettings
from retarget.mapping.stance import (
    RELEASE_FLIGHT_TIME,
    RELEASE_LANDING_TIME,
    RELEASE_TIME,
    RESTEP_LAG,
    relative_yaw_range,
    release_short_overlaps,
    restep_lagging_contacts,
    wrap_angle,
)
from retarget.mapping.targets import targets_from_calibration
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

LAFAN = (
    Path(__file__).resolve().parents[2]
    / "data"
    / "lafan1"
    / "lafan1_clip_3945f__bvhtools_test2.bvh"
)

RANGE = (np.radians(-40.0), np.radians(40.0))


def _pivot(turn_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """60 frames, both feet down; the performer's left foot pivots from 0 to ``turn_deg`` over
    frames 10-30 and stays; the right foot stands at 0. Locks: left at 0 (as a lock held back),
    right at 0."""
    count = 60
    left = np.ones(count, dtype=bool)
    right = np.ones(count, dtype=bool)
    yaw_left = np.radians(np.clip((np.arange(count) - 10) / 20.0, 0.0, 1.0) * turn_deg)
    return left, right, yaw_left, np.zeros(count)


def test_lagging_lock_is_restepped_where_the_other_foot_stands() -> None:
    left, right, yaw_left, yaw_right = _pivot(60.0)
    cut_left, cut_right = restep_lagging_contacts(
        (left, right), (np.zeros(1), np.zeros(1)), (yaw_left, yaw_right), RANGE, 3, 2
    )
    assert np.array_equal(cut_right, right)  # the standing foot is never lifted
    runs = intervals(cut_left)
    assert len(runs) == 2
    gap = runs[0][1]
    assert runs[1][0] - gap == 3
    # cut at the first frame the lag exceeds RESTEP_LAG
    lag = np.abs(yaw_left)
    assert lag[gap] > RESTEP_LAG >= lag[gap - 1]


def test_no_restep_without_lag_or_gain() -> None:
    left, right, yaw_left, yaw_right = _pivot(20.0)  # lags 20 deg at most: under RESTEP_LAG
    out = restep_lagging_contacts(
        (left, right), (np.zeros(1), np.zeros(1)), (yaw_left, yaw_right), RANGE, 3, 2
    )
    assert np.array_equal(out[0], left) and np.array_equal(out[1], right)
    # lagging 60 deg, but the robot's feet stand at most 5 deg apart: a new lock gains 5 deg only
    left, right, yaw_left, yaw_right = _pivot(60.0)
    narrow = (np.radians(-5.0), np.radians(5.0))
    out = restep_lagging_contacts(
        (left, right), (np.zeros(1), np.zeros(1)), (yaw_left, yaw_right), narrow, 3, 2
    )
    assert np.array_equal(out[0], left)


def test_no_restep_while_the_other_foot_swings() -> None:
    left, right, yaw_left, yaw_right = _pivot(60.0)
    right[15:] = False  # the right foot lifts as the left one pivots: single support
    out = restep_lagging_contacts(
        (left, right), (np.zeros(1), np.zeros(1)), (yaw_left, yaw_right), RANGE, 3, 2
    )
    assert np.array_equal(out[0], left)


def test_feet_never_both_lifted() -> None:
    """Both feet lag (both pivot together): the right foot's re-step is taken only where the left
    foot, re-stepped first, is down again."""
    left, right, yaw_left, _ = _pivot(60.0)
    cut_left, cut_right = restep_lagging_contacts(
        (left, right), (np.zeros(1), np.zeros(1)), (yaw_left, yaw_left.copy()), RANGE, 3, 2
    )
    assert len(intervals(cut_left)) == 2 and len(intervals(cut_right)) == 2
    assert not np.any(~cut_left & ~cut_right)
    # the right foot's swing starts at least a frame after the left one has landed
    assert intervals(cut_right)[0][1] >= intervals(cut_left)[1][0] + 1


def test_relative_yaw_range() -> None:
    assert relative_yaw_range(None, 0.1) is None
    low, high = relative_yaw_range((-0.8, 0.6), 0.1) or (0.0, 0.0)
    assert np.isclose(low, -0.7) and np.isclose(high, 0.5)
    # the margin is at most a quarter of the range, and the range keeps 0
    assert np.allclose(relative_yaw_range((-0.2, 0.2), 1.0) or (0.0, 0.0), (-0.1, 0.1))
    assert np.allclose(relative_yaw_range((0.1, 0.5), 0.05) or (1.0, 1.0), (0.0, 0.45))


def _landing_on_a_short_overlap(landing_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The right foot stands 0-22, the left one lands at 20 (both down for 2 frames) turned
    ``landing_deg`` from it; the performer's yaws."""
    count = 40
    right = np.zeros(count, dtype=bool)
    right[0:22] = True
    left = np.zeros(count, dtype=bool)
    left[20:40] = True
    yaw_left = np.full(count, np.radians(landing_deg))
    return left, right, yaw_left


def test_short_overlap_released_where_the_landing_would_be_turned_back() -> None:
    left, right, yaw_left = _landing_on_a_short_overlap(70.0)
    out_left, out_right = release_short_overlaps(
        (left, right),
        (np.radians([70.0]), np.zeros(1)),
        (yaw_left, np.zeros(40)),
        RANGE,
        3,
        2,
        1,
        5,
    )
    assert np.array_equal(out_left, left)  # the landing foot lands as the performer's
    assert intervals(out_right) == [(0, 19)]  # the standing foot lifts the frame before
    # within the range, or a longer overlap: kept
    left, right, yaw_left = _landing_on_a_short_overlap(30.0)
    out = release_short_overlaps(
        (left, right),
        (np.radians([30.0]), np.zeros(1)),
        (yaw_left, np.zeros(40)),
        RANGE,
        3,
        2,
        1,
        5,
    )
    assert np.array_equal(out[1], right)
    left, right, yaw_left = _landing_on_a_short_overlap(70.0)
    out = release_short_overlaps(
        (left, right),
        (np.radians([70.0]), np.zeros(1)),
        (yaw_left, np.zeros(40)),
        RANGE,
        1,
        2,
        1,
        5,
    )
    assert np.array_equal(out[1], right)


def test_released_flight_keeps_the_shortened_contact() -> None:
    """A 3-frame flight before the landing; never shorter than ``min_frames`` of contact."""
    left, right, yaw_left = _landing_on_a_short_overlap(70.0)
    yaws = (np.radians([70.0]), np.zeros(1))
    _, out_right = release_short_overlaps(
        (left, right), yaws, (yaw_left, np.zeros(40)), RANGE, 3, 2, 3, 5
    )
    assert intervals(out_right) == [(0, 17)]
    _, out_right = release_short_overlaps(
        (left, right), yaws, (yaw_left, np.zeros(40)), RANGE, 3, 18, 3, 5
    )
    assert intervals(out_right) == [(0, 18)]


def test_a_fifth_of_a_second_together_is_released_at_the_module_settings() -> None:
    """At 30 Hz (LAFAN1) with ``RELEASE_TIME`` and ``RELEASE_FLIGHT_TIME`` as
    ``targets._restepped_locks`` converts them: a landing that shares 6 frames (0.2 s) with the
    standing foot is released (H1, LAFAN1: landings turned back shared 4-8 frames with the
    foot that lifts; 0.1 s released none of them), the standing foot lifting
    ``RELEASE_FLIGHT_TIME`` before the landing; one sharing 0.4 s is kept."""
    period = 1.0 / 30.0
    overlap = int(round(RELEASE_TIME / period))
    flight = int(round(RELEASE_FLIGHT_TIME / period))
    landing = int(round(RELEASE_LANDING_TIME / period))
    count = 80
    yaws = (np.radians([70.0]), np.zeros(1))
    yaw_left = np.full(count, np.radians(70.0))
    for shared, released in ((6, True), (12, False)):
        right = np.zeros(count, dtype=bool)
        right[0 : 40 + shared] = True
        left = np.zeros(count, dtype=bool)
        left[40:] = True
        _, out_right = release_short_overlaps(
            (left, right), yaws, (yaw_left, np.zeros(count)), RANGE, overlap, 2, flight, landing
        )
        expected = [(0, 40 - flight)] if released else [(0, 40 + shared)]
        assert intervals(out_right) == expected


def test_no_release_for_a_touch() -> None:
    """The landing foot's contact lasts 20 frames: not released when it must last 21."""
    left, right, yaw_left = _landing_on_a_short_overlap(70.0)
    yaws = (np.radians([70.0]), np.zeros(1))
    out = release_short_overlaps((left, right), yaws, (yaw_left, np.zeros(40)), RANGE, 3, 2, 1, 21)
    assert np.array_equal(out[1], right)


def test_pelvis_target_turns_with_the_performer_on_h1() -> None:
    """LAFAN1 -> H1 (hip yaw +-0.43 rad, no ankle roll): the pelvis target faces more than 30 deg
    away from the performer's pelvis on 8.2 % of the frames (30 % without re-steps and released
    stances, main d3f981f; 11.5 % with stances of 0.1 s or less released, main 71ba6ac)."""
    motion = load_motion(LAFAN)
    dims = body_dimensions(load_robot("h1"))
    settings = MappingSettings()
    calibration = calibrate(
        motion,
        dims,
        reference_frame=settings.reference_frame,
        max_arm_correction=settings.max_arm_correction,
        foot_contacts=foot_contacts(motion, settings),
    )
    performer = body_rotations(motion, calibration)[body.PELVIS] @ rest_pose(dims, body.PELVIS)[1]
    targets = targets_from_calibration(motion, dims, calibration, settings)
    target = targets.rotations[body.PELVIS]
    off = np.abs(
        wrap_angle(
            np.arctan2(target[:, 1, 0], target[:, 0, 0])
            - np.arctan2(performer[:, 1, 0], performer[:, 0, 0])
        )
    )
    assert np.mean(off > np.radians(30.0)) < 0.09
    # the released stances' flights: both feet in the air on 14.8 % of the frames (3.0 % as
    # detected; 9.5 % with stances of 0.1 s released and 0.2 s flights, main 71ba6ac), no more
    both_up = ~targets.contacts[body.LEFT_FOOT] & ~targets.contacts[body.RIGHT_FOOT]
    assert both_up.mean() < 0.16
