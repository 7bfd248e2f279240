"""Foot contacts on the real clips: walks 40-70 % per foot, none in the run's flight phases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.mapping.contacts import clean_contacts, detect_foot_contacts, hysteresis, intervals
from retarget.mocap.motion import Motion, load_motion

DATA = Path(__file__).resolve().parents[2] / "data"
WALKS = [
    DATA / "bandai_namco" / "dataset-1" / "dataset-1_walk_normal_001.bvh",
    DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh",
]
RUN = DATA / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh"


def _contacts(motion: Motion, side: str) -> np.ndarray:
    points = [motion.positions(f"{side}_foot"), motion.positions(f"{side}_toe")]
    return detect_foot_contacts(points, motion.frame_period)


def _lowest_point_height(motion: Motion, side: str) -> np.ndarray:
    heights = [
        p[:, 2] - np.percentile(p[:, 2], 2)
        for p in (motion.positions(f"{side}_foot"), motion.positions(f"{side}_toe"))
    ]
    return np.min(heights, axis=0)


@pytest.mark.parametrize("path", WALKS, ids=lambda p: p.name)
def test_walk_contact_fraction(path: Path) -> None:
    motion = load_motion(path)
    for side in ("left", "right"):
        share = float(np.mean(_contacts(motion, side)))
        assert 0.40 <= share <= 0.70, (side, share)
    both_off = ~_contacts(motion, "left") & ~_contacts(motion, "right")
    assert np.mean(both_off) < 0.02  # walking: always at least one foot down


def test_run_flight_phases_have_no_contact() -> None:
    motion = load_motion(RUN)
    left, right = _contacts(motion, "left"), _contacts(motion, "right")
    flight = (_lowest_point_height(motion, "left") > 0.05) & (
        _lowest_point_height(motion, "right") > 0.05
    )
    assert flight.sum() >= 8  # the clip does have flight phases
    assert not np.any(flight & (left | right))
    # and it has stance phases on both feet
    assert len(intervals(left)) >= 2 and len(intervals(right)) >= 2


def test_standing_clip_is_all_contact() -> None:
    motion = load_motion(
        DATA / "bandai_namco" / "dataset-2" / "dataset-2_wave-right-hand_normal_001.bvh"
    )
    assert _contacts(motion, "left").all() and _contacts(motion, "right").all()


def test_hysteresis_and_cleaning() -> None:
    stay = np.array([0, 1, 1, 1, 0, 0, 1, 1, 1, 1, 0, 1, 1, 0], dtype=bool)
    enter = np.array([0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0], dtype=bool)
    np.testing.assert_array_equal(
        hysteresis(enter, stay).astype(int), [0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0]
    )
    raw = np.array([1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 1, 0, 0], dtype=bool)
    np.testing.assert_array_equal(
        clean_contacts(raw, min_contact=2, min_gap=2).astype(int),
        [1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0],
    )


def test_no_chatter_on_noisy_standing_foot() -> None:
    """A foot resting on the ground with 5 mm of noise stays in one contact."""
    rng = np.random.default_rng(0)
    frames = 300
    noise = 0.005 * rng.standard_normal((frames, 3))
    ankle = np.array([0.3, 0.1, 0.08]) + noise
    contact = detect_foot_contacts([ankle], 1.0 / 120.0)
    assert intervals(contact) == [(0, frames)]
    lifted = ankle.copy()
    lifted[100:200, 2] += 0.2  # one real step up: exactly two contacts
    assert len(intervals(detect_foot_contacts([lifted], 1.0 / 120.0))) == 2
