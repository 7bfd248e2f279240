"""Shoulders kept on their reference pose's side of the gimbal singularity
(``retarget.robot.shoulder_branches``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from retarget.ik.model import JointLimits
from retarget.mocap.motion import ClipBound, load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality.segments import SEGMENTS, robot_points
from retarget.robot import Robot, load_robot
from retarget.robot.shoulder_branches import (
    MAX_REACH_LOSS,
    SINGULAR_MARGIN,
    SINGULAR_TOLERANCE,
    keep_shoulders_on_reference_side,
    shoulder_branches,
    upper_arm_joints,
)

LAFAN1 = Path(__file__).parents[2] / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


@pytest.fixture(scope="module")
def g1() -> Robot:
    return load_robot("g1")


@pytest.fixture()
def urdf_g1() -> Robot:
    """G1 with the URDF's position ranges back (its settings give no operating ones)."""
    robot = load_robot("g1")
    model = robot.model.model
    index = robot.model.joint_q_index
    robot.model.with_limits(
        JointLimits(
            lower=np.array(model.lowerPositionLimit[index]),
            upper=np.array(model.upperPositionLimit[index]),
            velocity=robot.model.limits.velocity,
        )
    )
    return robot


def _upper_arm_points(robot: Robot) -> dict[str, tuple[int, int]]:
    points = robot_points(robot)
    model = robot.model.model
    return {
        hand: (
            model.getJointId(points[f"{side}_shoulder"].joint),
            model.getJointId(points[f"{side}_elbow"].joint),
        )
        for hand, side in (("left_hand", "left"), ("right_hand", "right"))
    }


def test_g1_shoulder_roll_stops_short_of_where_the_upper_arm_lies_along_the_pitch_axis(
    g1: Robot, urdf_g1: Robot
) -> None:
    assert (
        keep_shoulders_on_reference_side(g1.model, g1.frames, g1.reference_configuration) == []
    )  # applied at loading; once is enough
    branches = keep_shoulders_on_reference_side(
        urdf_g1.model, urdf_g1.frames, urdf_g1.reference_configuration
    )
    model = g1.model.model
    assert [b.middle for b in branches] == ["left_shoulder_roll_joint", "right_shoulder_roll_joint"]
    data = model.createData()
    for branch, (shoulder, elbow) in zip(branches, _upper_arm_points(g1).values(), strict=True):
        i = g1.model.joint_index(branch.middle)
        assert g1.model.limits.lower[i] == pytest.approx(branch.lower)
        assert g1.model.limits.upper[i] == pytest.approx(branch.upper)
        rest = g1.reference_configuration[g1.model.joint_q_index[i]]
        assert branch.lower < rest < branch.upper
        assert branch.reach_loss <= MAX_REACH_LOSS
        nearest = min(abs(branch.singular - branch.lower), abs(branch.singular - branch.upper))
        assert nearest == pytest.approx(SINGULAR_MARGIN)
        # at the singular angle the upper arm lies (nearly) along the first joint's axis
        q = np.array(g1.reference_configuration)
        q[g1.model.joint_q_index[i]] = branch.singular
        pin.computeJointJacobians(model, data, q)
        upper_arm = data.oMi[elbow].translation - data.oMi[shoulder].translation
        first = model.joints[model.getJointId(branch.first)]
        axis = data.J[3:6, first.idx_v]
        cosine = abs(upper_arm @ axis) / np.linalg.norm(upper_arm) / np.linalg.norm(axis)
        assert np.arccos(min(cosine, 1.0)) < SINGULAR_TOLERANCE


@pytest.mark.parametrize("name", ["g1", "jvrc1", "h1"])
def test_the_upper_arms_are_the_pose_measures(name: str) -> None:
    robot = load_robot(name)
    found = upper_arm_joints(robot.model, robot.frames, robot.reference_configuration)
    assert found == _upper_arm_points(robot)


def test_a_range_the_settings_give_is_left_as_they_say(urdf_g1: Robot) -> None:
    fixed = {"left_shoulder_roll_joint"}
    kept = shoulder_branches(
        urdf_g1.model,
        urdf_g1.frames,
        urdf_g1.reference_configuration,
        _upper_arm_points(urdf_g1),
        fixed=fixed,
    )
    assert [b.middle for b in kept] == ["right_shoulder_roll_joint"]


def test_lafan1_g1_left_arm_comes_down_in_front_after_passing_sideways(g1: Robot) -> None:
    """LAFAN1 23-25 s: the performer's left arm rises out sideways and comes down in front. With
    the roll free past its singular angle the robot's arm followed on the far side and stayed
    out, 66 deg off (max) and 41 deg mean; kept on the near side, 28 / 9 deg."""
    start, end = ClipBound(23.0, "s"), ClipBound(25.0, "s")
    motion = load_motion(LAFAN1, start=start, end=end)
    result = retarget_motion(motion, g1, RunOptions(robot="g1", start=start, end=end))
    angles = result.pose.angles[:, SEGMENTS.index("left_upper_arm")]
    assert angles.max() < 45.0
    assert angles.mean() < 15.0
    assert result.quality.position_violations == 0
    assert result.quality.velocity_violations == 0
