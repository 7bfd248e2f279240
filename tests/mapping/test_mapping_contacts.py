"""Foot contacts on the real clips: walks 40-70 % per foot, none in the run's flight phases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.mapping.contacts import (
    ContactSettings,
    clean_contacts,
    detect_foot_contacts,
    hysteresis,
    intervals,
    split_drifting_contacts,
)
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


def _sliding_foot(frames: int, rate: float, slide: float) -> list[np.ndarray]:
    """Ankle and toe of a foot resting on the ground while sliding ``slide`` metres along x."""
    x = np.linspace(0.0, slide, frames)
    ankle = np.column_stack([x, np.full(frames, 0.1), np.full(frames, 0.08)])
    toe = ankle + [0.15, 0.0, -0.05]
    return [ankle, toe]


def test_a_sliding_contact_becomes_small_steps() -> None:
    rate, frames = 120.0, 240
    points = _sliding_foot(frames, rate, 0.3)
    contact = np.ones(frames, dtype=bool)
    settings = ContactSettings()
    split = split_drifting_contacts(points, contact, 1.0 / rate, settings, other_contact=contact)
    pieces = intervals(split)
    assert len(pieces) >= 5
    step = int(round(settings.step_time * rate))
    for (_, stop), (start, _) in zip(pieces[:-1], pieces[1:], strict=True):
        assert start - stop == step
    for start, stop in pieces:
        drift = np.abs(points[0][stop - 1, 0] - points[0][start, 0])
        assert drift <= settings.split_distance + 0.3 / frames * (step // 2 + 1)


def test_no_split_step_while_the_other_foot_is_lifted() -> None:
    rate, frames = 120.0, 240
    points = _sliding_foot(frames, rate, 0.3)
    contact = np.ones(frames, dtype=bool)
    other = np.zeros(frames, dtype=bool)
    split = split_drifting_contacts(points, contact, 1.0 / rate, other_contact=other)
    np.testing.assert_array_equal(split, contact)


def test_a_pivot_is_split_by_the_turn() -> None:
    rate, frames = 120.0, 240
    yaw = np.linspace(0.0, 1.5, frames)
    toe = np.tile([0.15, 0.1, 0.03], (frames, 1))  # pivoting on the ball of the foot
    ankle = toe - 0.15 * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(frames)])
    contact = np.ones(frames, dtype=bool)
    split = split_drifting_contacts([ankle, toe], contact, 1.0 / rate, other_contact=contact)
    pieces = intervals(split)
    assert len(pieces) >= 3
    for start, stop in pieces:
        assert yaw[stop - 1] - yaw[start] <= ContactSettings().split_yaw + 0.05


def test_lafan1_splits_take_steps_only_in_support_and_shrink_drift() -> None:
    motion = load_motion(DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh")
    from retarget.mapping.targets import MappingSettings, foot_contacts

    whole = foot_contacts(motion, MappingSettings(split_contacts=False))
    split = foot_contacts(motion, MappingSettings())
    spreads: dict[str, list[float]] = {}
    for side, other in (("left", "right"), ("right", "left")):
        foot, other_foot = f"{side}_foot", f"{other}_foot"
        cut = whole[foot] & ~split[foot]
        assert cut.sum() > 0
        assert np.all(split[other_foot][cut])  # the other foot is down during every split step
        assert not np.any(split[foot] & ~whole[foot])  # splitting only removes contact frames
        points = [motion.positions(foot)[:, :2], motion.positions(f"{side}_toe")[:, :2]]
        for name, flags in (("whole", whole[foot]), ("split", split[foot])):
            spreads.setdefault(name, []).extend(
                min(float(np.linalg.norm(p[a:b] - p[a:b].mean(0), axis=1).max()) for p in points)
                for a, b in intervals(flags)
            )
    assert np.percentile(spreads["split"], 90) < 0.75 * np.percentile(spreads["whole"], 90)
