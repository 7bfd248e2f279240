"""The robot moves like the performer (issue 16): limb directions followed, the root bounded.

Measured by ``retarget.quality.pose.measure_pose`` on real clips and robots: before the
segment-direction tasks JVRC-1's arms spread on the Bandai bye-bye where the performer's hang
(29.3 deg mean, 86 % unlike; ``benchmarks/results/quality.md``); G1 on the Bandai run kept its
upper arms 72 deg off when the settle drove the direction tasks along their frames' positions.
"""

from __future__ import annotations

import numpy as np
import pytest
from pipeline_cases import BYE_BYE, RUN, WALK, retargeted

from retarget.ik.tasks import SegmentDirectionTask
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot
from retarget.pipeline.solve import ROOT_SPEED_MARGIN, robot_problem
from retarget.pipeline.targets import body_targets
from retarget.quality.pose import measure_pose


@pytest.mark.parametrize(("clip", "robot"), [(BYE_BYE, "jvrc1"), (RUN, "g1")])
def test_limbs_follow_the_performer(clip: object, robot: str) -> None:
    result = retargeted(clip, robot)  # type: ignore[arg-type]
    motion = load_motion(clip, end=150)  # type: ignore[arg-type]
    pose = measure_pose(load_run_robot(RunOptions(robot=robot)), motion, result.trajectory)
    assert pose.mean < 8.0, pose.summary()
    assert pose.unlike_share < 0.01, pose.summary()
    errors = result.report["quality"]["task_errors"]
    for hand in ("left_hand.position", "right_hand.position"):
        assert errors[hand]["mean"] < 0.05  # hands stay near their targets [m]


def test_every_limb_segment_is_a_level_2_direction_task() -> None:
    options = RunOptions(robot="g1")
    robot = load_run_robot(options)
    motion = load_motion(WALK, end=20)
    targets = body_targets(motion, robot, options)
    directions = targets.directions
    assert len(directions) == 8
    for d in directions.values():
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    problem = robot_problem(robot, targets)
    names = {t.name for t in problem.level2 if isinstance(t, SegmentDirectionTask)}
    assert names == set(directions)


def test_the_root_stays_within_twice_the_performers_hip_speed() -> None:
    result = retargeted(WALK, "g1")
    motion = load_motion(WALK, end=150)
    pose = measure_pose(load_run_robot(RunOptions(robot="g1")), motion, result.trajectory)
    assert pose.root_speed_max <= 2.0 * pose.performer_hip_speed_max + ROOT_SPEED_MARGIN
