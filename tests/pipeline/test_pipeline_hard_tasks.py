"""The hard-task verdict of a run, on a real clip and robot: met on a shipped walk; failed, at the
right source frames, where a foot target is made unreachable or put under the ground."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pipeline_cases import WALK

from retarget.body import LEFT_FOOT, RIGHT_FOOT, BodyTargets
from retarget.mocap.motion import Motion, load_motion
from retarget.pipeline import RunOptions, load_run_robot, retarget_targets
from retarget.pipeline.hard_tasks import LEVEL1_TOLERANCE, PENETRATION_TOLERANCE, frame_ranges
from retarget.pipeline.targets import body_targets
from retarget.robot import Robot

OPTIONS = RunOptions(robot="jvrc1")
#: The clip starts at this frame of the file: frames are named by their index in the file.
START = 20
#: Frames of the clip (not the file) whose left-foot target is edited; the left foot stands there.
EDITED = slice(30, 40)


@pytest.fixture(scope="module")
def walk() -> tuple[Motion, Robot, BodyTargets]:
    robot = load_run_robot(OPTIONS)
    motion = load_motion(WALK, start=START, end=START + 60)
    targets = body_targets(motion, robot, OPTIONS)
    assert targets.contacts[LEFT_FOOT][EDITED].all()
    return motion, robot, targets


def _moved(targets: BodyTargets, foot: str, offset: np.ndarray) -> BodyTargets:
    positions = {name: p.copy() for name, p in targets.positions.items()}
    positions[foot][EDITED] += offset
    return dataclasses.replace(targets, positions=positions)


def test_the_shipped_walk_meets_its_hard_tasks(walk: tuple[Motion, Robot, BodyTargets]) -> None:
    motion, robot, targets = walk
    result = retarget_targets(motion, robot, targets, OPTIONS)
    assert result.hard_tasks.met and result.hard_tasks.failures == ()
    assert result.report["hard_tasks"] == {
        "met": True,
        "description": "hard tasks met",
        "failures": {},
    }
    assert result.quality.level1_error_max <= LEVEL1_TOLERANCE
    assert "FAILED" not in result.summary


def test_an_unreachable_foot_fails_the_run_at_its_frames(
    walk: tuple[Motion, Robot, BodyTargets],
) -> None:
    motion, robot, targets = walk
    result = retarget_targets(
        motion, robot, _moved(targets, LEFT_FOOT, np.array([1.0, 0, 0])), OPTIONS
    )
    kinds = {f.kind: f for f in result.hard_tasks.failures}
    assert not result.hard_tasks.met
    assert set(kinds) >= {"level1_error", "level1_fallback"}
    edited = set(range(START + EDITED.start, START + EDITED.stop))
    for failure in (kinds["level1_error"], kinds["level1_fallback"]):
        assert failure.frames and set(failure.frames) <= edited, failure.frames
    assert kinds["level1_error"].worst > 10 * LEVEL1_TOLERANCE  # far off, not a near miss
    assert result.report["hard_tasks"]["met"] is False
    assert f"at frame{'s' if len(kinds['level1_fallback'].frames) > 1 else ''} " in result.summary
    assert "FAILED: hard tasks failed" in result.summary


def test_feet_under_the_ground_fail_the_run_at_their_frames(
    walk: tuple[Motion, Robot, BodyTargets],
) -> None:
    motion, robot, targets = walk
    down = np.array([0.0, 0.0, -0.03])
    sunk = _moved(_moved(targets, LEFT_FOOT, down), RIGHT_FOOT, down)
    result = retarget_targets(motion, robot, sunk, OPTIONS)
    kinds = {f.kind: f for f in result.hard_tasks.failures}
    assert set(kinds) == {"ground_penetration"}  # the feet follow their (hard) targets down
    penetration = kinds["ground_penetration"]
    assert penetration.worst == pytest.approx(result.quality.ground_penetration)
    assert penetration.worst > PENETRATION_TOLERANCE
    # rows are named by the frame their step moves towards: the step out of the edit counts too
    edited = range(START + EDITED.start, START + EDITED.stop + 1)
    assert set(penetration.frames) <= set(edited) and len(penetration.frames) >= 8
    assert "under the ground" in result.summary


def test_frame_ranges_names_runs_of_frames() -> None:
    assert frame_ranges((3, 4, 5, 7, 10, 11)) == "3-5, 7, 10-11"
    assert frame_ranges(tuple(range(0, 40, 2)), limit=3) == "0, 2, 4, … (20 frames)"
