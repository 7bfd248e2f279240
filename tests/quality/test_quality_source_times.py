"""``Trajectory.source_times`` on a real run: the performer's time of every output row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.mocap.motion import load_motion
from retarget.pipeline import RetargetResult, RunOptions, retarget_motion
from retarget.robot import load_robot

WALK = (
    Path(__file__).resolve().parents[2]
    / "data"
    / "bandai_namco"
    / "dataset-2"
    / "dataset-2_walk_normal_001.bvh"
)
FRAMES = 90


@pytest.fixture(scope="module")
def walk() -> RetargetResult:
    """The first 90 frames (3 s) of the Bandai walk on JVRC-1."""
    motion = load_motion(WALK, end=FRAMES)
    return retarget_motion(motion, load_robot("jvrc1"), RunOptions(robot="jvrc1"))


def test_source_times_span_the_clip_monotonically(walk: RetargetResult) -> None:
    trajectory = walk.trajectory
    source = trajectory.source_times()
    assert source.shape == trajectory.times.shape
    assert source[0] == pytest.approx(0.0, abs=1e-12)
    assert source[-1] == pytest.approx((FRAMES - 1) * trajectory.source_frame_period, abs=1e-9)
    assert np.all(np.diff(source) >= -1e-12)
    # dilation never speeds the performer up: source time lags robot time, never leads
    assert np.all(source <= trajectory.times + 1e-9)


def test_source_times_advance_with_robot_time_where_undilated(walk: RetargetResult) -> None:
    trajectory = walk.trajectory
    source = trajectory.source_times()
    frames = trajectory.step_frames
    shares = np.array([np.count_nonzero(frames == f) for f in frames])
    undilated = np.isclose(
        trajectory.step_durations, trajectory.source_frame_period / shares, rtol=1e-9
    )
    dilated = ~undilated
    assert undilated.any() and dilated.any()
    knots = np.concatenate([[0.0], np.cumsum(trajectory.step_durations)])
    step = np.searchsorted(knots, trajectory.times, side="right") - 1
    # pairs of consecutive rows inside one step
    same = (step[:-1] == step[1:]) & (step[:-1] < trajectory.step_count)
    rate = np.diff(source) / np.diff(trajectory.times)
    inside_undilated = same & undilated[np.minimum(step[:-1], trajectory.step_count - 1)]
    inside_dilated = same & dilated[np.minimum(step[:-1], trajectory.step_count - 1)]
    assert inside_undilated.any()
    np.testing.assert_allclose(rate[inside_undilated], 1.0, rtol=1e-9)
    # a dilated step plays the performer slower than real time
    assert np.all(rate[inside_dilated] < 1.0 - 1e-9)
