"""Training robots on short excerpts of the shipped clips where level 1 has fallen back (issue 19).

Each test retargets a few dozen source frames of a clip onto a bare training URDF
(``../shared/data/robots``) and asserts the hard tasks are met. A known failure is marked
``xfail(strict=True)`` with its measured cause, so that the fix makes it pass (and the mark must
then go).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.robot import load_robot
from tests.shared_data import SHARED_ROBOTS

ROOT = Path(__file__).resolve().parents[2]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
ICUB = SHARED_ROBOTS / "icub" / "example-robot-data/robots/icub_description/robots/icub.urdf"


@pytest.mark.skipif(not ICUB.is_file(), reason="../shared/data/robots is absent")
def test_icub_lands_the_turned_left_foot_of_lafan1_without_a_fallback() -> None:
    """Issue 19, iCub LAFAN1 1960-1962: the performer spins on both feet (the right foot pivots
    -0.51 -> +0.54 rad on the ground over 1951-1963, the left lands and pivots on). Each lock is
    its contact's mean yaw, so the left locks landed 78 deg from the standing right one where the
    performer's feet stood 28-62 deg apart; the left hip yaw was at its stop and level 1 fell back
    on 4 steps. The landing is now turned back to within ``PIVOT_YAW_TOLERANCE`` of the
    performer's feet's relative yaw (``mapping.stance``)."""
    options = RunOptions(robot=str(ICUB), start="1940", end="1972")
    robot = load_robot(ICUB)
    motion = load_motion(LAFAN, start=options.start, end=options.end)
    result = retarget_motion(motion, robot, options)
    assert int(result.trajectory.fallback_steps.sum()) == 0, result.hard_tasks.describe()
    assert result.hard_tasks.met, result.hard_tasks.describe()
