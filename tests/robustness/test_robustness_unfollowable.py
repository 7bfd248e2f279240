"""Motions the robot cannot follow, made from a real clip, finish within limits.

From the Bandai Namco wave clip (which JVRC-1 follows to a few cm): the root teleports 3 m
mid-clip, the clip plays 10x too fast (frame time / 10), and both hands are pushed out of reach
(the hand joints' position channels x 8) for the middle third. Each run must finish, with no
position or velocity limit exceeded, and the soft-task errors must show where they gave way.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from robustness_catalogue import DATA, source_text

from retarget.mocap.bvh import BVHClip, read_bvh
from retarget.mocap.motion import load_motion
from retarget.pipeline import RetargetResult, RunOptions, retarget_motion
from retarget.robot import Robot, load_robot

WAVE = DATA / "bandai_namco" / "dataset-2" / "dataset-2_wave-right-hand_normal_001.bvh"
#: A soft position task "gives way" where its error exceeds this [m].
GIVE_WAY = 0.02
Edit = Callable[[BVHClip, np.ndarray], float]


def column(clip: BVHClip, joint: str, channel: str) -> int:
    found = next(j for j in clip.joints if j.name == joint)
    return found.first_channel + found.channels.index(channel)


def teleport(clip: BVHClip, values: np.ndarray) -> float:
    values[len(values) // 2 :, column(clip, "joint_Root", "Xposition")] += 300.0  # cm
    return clip.frame_period


def ten_times_faster(clip: BVHClip, values: np.ndarray) -> float:
    return clip.frame_period / 10.0


def hands_out_of_reach(clip: BVHClip, values: np.ndarray) -> float:
    n = len(values)
    for side in "LR":
        for axis in "XYZ":
            values[n // 3 : 2 * n // 3, column(clip, f"Hand_{side}", f"{axis}position")] *= 8.0
    return clip.frame_period


def rewrite(edit: Edit, path: Path) -> Path:
    clip = read_bvh(WAVE)
    values = clip.channel_values.copy()
    period = edit(clip, values)
    text = source_text(WAVE)
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in values)
    head = text[: text.index("MOTION")]
    path.write_text(f"{head}MOTION\nFrames: {len(values)}\nFrame Time: {period!r}\n{rows}\n")
    return path


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("jvrc1")


@pytest.fixture(scope="module")
def runs(robot: Robot, tmp_path_factory: pytest.TempPathFactory) -> dict[str, RetargetResult]:
    directory = tmp_path_factory.mktemp("unfollowable")
    edits = {
        "original": lambda clip, values: clip.frame_period,
        "teleport": teleport,
        "fast": ten_times_faster,
        "reach": hands_out_of_reach,
    }
    return {
        name: retarget_motion(
            load_motion(rewrite(edit, directory / f"{name}.bvh")), robot, RunOptions()
        )
        for name, edit in edits.items()
    }


def give_way_frames(result: RetargetResult, task: str) -> np.ndarray:
    """Source frames whose step left ``task`` more than ``GIVE_WAY`` off its target."""
    trajectory = result.trajectory
    return np.unique(trajectory.step_frames[trajectory.task_errors[task] > GIVE_WAY])


@pytest.mark.parametrize("name", ["original", "teleport", "fast", "reach"])
def test_finishes_within_limits(runs: dict[str, RetargetResult], name: str) -> None:
    report = runs[name].report
    quality = report["quality"]
    assert report["frames_in"] == 187
    assert quality["position_violations"] == 0
    assert quality["velocity_violations"] == 0
    assert quality["worst_velocity_ratio"] <= 1.001
    assert np.all(np.isfinite(runs[name].trajectory.joint_positions))


def test_teleport_is_followed_by_the_free_floating_root(runs: dict[str, RetargetResult]) -> None:
    # the root is unbounded by default (SPEC 1): the robot jumps with the performer
    base = runs["teleport"].trajectory.base_positions[-1, :2]
    original = runs["original"].trajectory.base_positions[-1, :2]
    assert np.linalg.norm(base - original) > 2.0  # 3 m x leg scale, horizontally
    assert runs["teleport"].report["level1_fallback_steps"] == 0


def test_ten_times_faster_is_slowed_down(runs: dict[str, RetargetResult]) -> None:
    fast, original = runs["fast"].report, runs["original"].report
    assert fast["duration_in"] == pytest.approx(original["duration_in"] / 10.0)
    # the robot takes longer than the 10x clip, since its velocity limits forbid that pace
    assert fast["time_dilation"] > 3.0
    assert fast["duration_out"] > 0.3 * original["duration_out"]


def test_hands_out_of_reach_give_way_where_they_were_pushed(
    runs: dict[str, RetargetResult],
) -> None:
    frames = 187
    for hand in ("left_hand.position", "right_hand.position"):
        over = give_way_frames(runs["reach"], hand)
        inside = over[(over >= frames // 3) & (over < 2 * frames // 3)]
        assert inside.size > 0.8 * (frames // 3), (hand, over)
        error = runs["reach"].report["quality"]["task_errors"][hand]
        assert error["max"] > 0.3  # [m]: the hands really are out of reach
        assert error["level"] == 2
    # feet (level 1) hold while the soft tasks give way
    assert runs["reach"].report["level1_fallback_steps"] == 0


def test_report_says_where_the_soft_tasks_gave_way(runs: dict[str, RetargetResult]) -> None:
    report = runs["reach"].report
    give_way = report["soft_task_give_way"]["right_hand.position"]
    spans = give_way["intervals"]
    assert spans and give_way["max"] > 0.3
    start_frame, end_frame = 187 // 3, 2 * 187 // 3
    assert any(s["from_frame"] <= end_frame and s["to_frame"] >= start_frame for s in spans)
