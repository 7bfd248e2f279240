"""Pose fidelity on known answers (the robot's own kinematics as the performer) and a real run."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from quality_cases import PERIOD, WALK, robot_as_performer, trajectory_of

from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality.pose import SAMPLE_PERIOD, measure_pose
from retarget.quality.segments import SEGMENTS, performer_points, robot_points
from retarget.robot import Robot, load_robot, shipped_robots

ROWS = 60


@pytest.fixture(scope="module", params=["jvrc1", "g1", "h1"])
def robot(request: pytest.FixtureRequest) -> Robot:
    return load_robot(request.param)


def _moving(robot: Robot) -> np.ndarray:
    """The reference pose with every joint swinging 0.3 rad (within limits), the base turning."""
    q = np.tile(robot.reference_configuration, (ROWS, 1))
    model = robot.model
    phase = np.sin(np.linspace(0.0, np.pi, ROWS))[:, None]
    theta = q[:, model.joint_q_index] + 0.3 * phase
    q[:, model.joint_q_index] = np.clip(theta, model.limits.lower, model.limits.upper)
    yaw = 0.4 * np.linspace(0.0, 1.0, ROWS)
    q[:, 3:7] = np.stack([0 * yaw, 0 * yaw, np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
    return q


def _turned(motion, angle: float, shift: np.ndarray):  # type: ignore[no-untyped-def]
    c, s = np.cos(angle), np.sin(angle)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return dataclasses.replace(motion, world_positions=motion.world_positions @ yaw.T + shift)


def test_shipped_robots_have_every_segment_point() -> None:
    for name in shipped_robots():
        if name == "planar4":
            continue
        points = robot_points(load_robot(name))
        assert len({p.frame for p in points.values()}) == 12, name


def test_the_robot_itself_is_0_deg_off(robot: Robot) -> None:
    trajectory = trajectory_of(robot, _moving(robot))
    performer = _turned(robot_as_performer(robot, trajectory), 1.1, np.array([3.0, -2.0, 0.0]))
    measure = measure_pose(robot, performer, trajectory)
    assert measure.sample_count == len(range(0, ROWS, round(SAMPLE_PERIOD / PERIOD)))
    assert measure.angles.max() < 1e-6
    assert measure.unlike_share == 0.0
    assert set(measure.segments) == set(SEGMENTS)


def test_a_forearm_turned_90_deg_is_90_deg_off(robot: Robot) -> None:
    trajectory = trajectory_of(robot, _moving(robot))
    performer = robot_as_performer(robot, trajectory)
    index = performer_points(performer)
    positions = np.array(performer.world_positions)
    elbow, wrist = index["left_elbow"], index["left_wrist"]
    forearm = positions[:, wrist] - positions[:, elbow]
    # turned 90 deg about an axis normal to it: the cross product with the vertical
    normal = np.cross(forearm, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    turned = np.cross(normal, forearm) + normal * np.einsum("ij,ij->i", normal, forearm)[:, None]
    positions[:, wrist] = positions[:, elbow] + turned
    measure = measure_pose(
        robot, dataclasses.replace(performer, world_positions=positions), trajectory
    )
    column = SEGMENTS.index("left_forearm")
    np.testing.assert_allclose(measure.angles[:, column], 90.0, atol=1e-6)
    others = np.delete(measure.angles, column, axis=1)
    assert others.max() < 1e-6
    assert measure.unlike_share == 1.0
    assert measure.segments["left_forearm"].mean == pytest.approx(90.0, abs=1e-6)
    assert measure.worst[0].segment == "left_forearm"


def test_pelvis_speed_and_path_are_scaled_by_leg_length(robot: Robot) -> None:
    q = np.tile(robot.reference_configuration, (ROWS, 1))
    q[:, 0] += 2.0 * np.arange(ROWS) * PERIOD  # 2 m/s forward
    trajectory = trajectory_of(robot, q)
    measure = measure_pose(robot, robot_as_performer(robot, trajectory), trajectory)
    assert measure.root_speed_max == pytest.approx(2.0, rel=1e-9)
    assert measure.performer_hip_speed_max == pytest.approx(2.0 * measure.leg_scale, rel=1e-9)
    sampled = (ROWS - 1) // 2 * 2 * PERIOD  # the last sample is row 58
    assert measure.hip_path_length == pytest.approx(2.0 * sampled, rel=1e-9)
    assert measure.path_ratio == pytest.approx(1.0 / measure.leg_scale, rel=1e-9)


def test_pose_of_a_real_walk() -> None:
    robot = load_robot("jvrc1")
    motion = load_motion(WALK, end=90)
    result = retarget_motion(motion, robot, RunOptions(robot="jvrc1"))
    measure = measure_pose(robot, motion, result.trajectory)
    expected = len(range(0, result.trajectory.sample_count, 4))
    assert measure.sample_count == expected
    assert 0.0 < measure.mean < 45.0
    assert 0.0 <= measure.unlike_share <= 1.0
    assert measure.source_times[-1] <= motion.duration + 1e-9
    assert measure.performer_hip_speed_max > 0.0 and measure.root_speed_ratio > 0.0
    report = measure.to_report()
    json.dumps(report)
    assert set(report["segments"]) == set(SEGMENTS)  # type: ignore[arg-type]
    assert measure.summary().startswith("Pose: ")


def test_link_poses_equal_the_per_frame_kinematics(robot: Robot) -> None:
    """The tree walked once gives every link's pose exactly as ``frame_trajectories`` does."""
    import pinocchio as pin

    from retarget.quality.link_kinematics import body_frame_trajectories
    from retarget.robot.kinematics import frame_trajectories

    model = robot.model
    rng = np.random.default_rng(0)
    low = np.maximum(model.limits.lower, -3.0)
    high = np.minimum(model.limits.upper, 3.0)
    theta = rng.uniform(low, high, (40, low.size))
    base_q = rng.normal(size=(40, 4))
    base_q /= np.linalg.norm(base_q, axis=1, keepdims=True)
    base_p = rng.normal(size=(40, 3))
    names = [f.name for f in model.model.frames if f.type == pin.FrameType.BODY]
    tree = body_frame_trajectories(model, base_p, base_q, theta, names)
    chains = frame_trajectories(model, base_p, base_q, theta, names)
    for name in names:
        np.testing.assert_allclose(tree[name].positions, chains[name].positions, atol=1e-12)
        np.testing.assert_allclose(tree[name].rotations, chains[name].rotations, atol=1e-12)
