"""Quality metrics on trajectories built from a real robot's reference pose, with known answers."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from retarget.errors import ConfigurationError
from retarget.quality import evaluate_trajectory, interval_contacts
from retarget.robot import Robot, load_robot
from retarget.trajectory import Trajectory

PERIOD = 0.01


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("jvrc1")


def _trajectory(robot: Robot, q: np.ndarray, **extra: object) -> Trajectory:
    """A trajectory whose rows are the configurations ``q`` (K, nq), one solver step per row."""
    k = q.shape[0]
    model = robot.model
    times = np.arange(k) * PERIOD
    theta = q[:, model.joint_q_index]
    fields: dict[str, object] = dict(
        robot_name=robot.name,
        joint_names=model.joint_names,
        times=times,
        base_positions=q[:, :3],
        base_quaternions=q[:, 3:7],
        joint_positions=theta,
        joint_velocities=np.vstack([np.diff(theta, axis=0), np.zeros((1, theta.shape[1]))])
        / PERIOD,
        control_period=PERIOD,
        source_frame_period=PERIOD,
        step_start_times=times[:-1],
        step_durations=np.full(k - 1, PERIOD),
        step_durations_qp=np.full(k - 1, PERIOD),
        step_frames=np.arange(1, k, dtype=np.int64),
        task_errors={
            "left_foot.position": np.full(k - 1, 1e-8),
            "left_hand.position": np.linspace(0.0, 0.02, k - 1),
        },
        task_levels={"left_foot.position": 1, "left_hand.position": 2},
        fallback_steps=np.zeros(k - 1, dtype=bool),
        solve_times=np.full(k - 1, 1e-4),
        joint_lower_limits=model.limits.lower,
        joint_upper_limits=model.limits.upper,
        joint_velocity_limits=model.limits.velocity,
    )
    fields.update(extra)
    return Trajectory(**fields)  # type: ignore[arg-type]


def _standing(robot: Robot, rows: int) -> np.ndarray:
    return np.tile(robot.reference_configuration, (rows, 1))


def test_standing_still_is_perfect(robot: Robot) -> None:
    metrics = evaluate_trajectory(robot, _trajectory(robot, _standing(robot, 50)))
    assert metrics.limit_violations == 0
    assert metrics.ground_penetration < 1e-9
    for foot in ("left_foot", "right_foot"):
        assert metrics.foot_skating[foot].contact_steps == 49
        assert metrics.foot_skating[foot].max < 1e-9
    assert metrics.time_dilation == pytest.approx(1.0)
    assert metrics.level1_error_max == pytest.approx(1e-8)
    assert metrics.task_errors["left_hand.position"].max == pytest.approx(0.02)
    assert metrics.task_errors["left_hand.position"].level == 2
    json.dumps(metrics.as_dict())  # report-ready


def test_sliding_base_skates_at_its_speed(robot: Robot) -> None:
    q = _standing(robot, 40)
    q[:, 0] += 0.012 * np.arange(40) * PERIOD  # 12 mm/s forward
    q[:, 1] -= 0.005 * np.arange(40) * PERIOD  # 5 mm/s sideways
    metrics = evaluate_trajectory(robot, _trajectory(robot, q))
    assert metrics.foot_skating_mean == pytest.approx(13.0, rel=1e-9)
    assert metrics.foot_skating_max == pytest.approx(13.0, rel=1e-9)


def test_lifted_feet_do_not_count_as_skating(robot: Robot) -> None:
    q = _standing(robot, 30)
    q[:, 2] += 0.006  # 6 mm above the ground: not in contact
    q[:, 0] += 0.5 * np.arange(30) * PERIOD
    metrics = evaluate_trajectory(robot, _trajectory(robot, q))
    assert metrics.foot_skating["left_foot"].contact_steps == 0
    assert metrics.foot_skating_mean == 0.0


def test_ground_penetration_is_the_deepest_corner(robot: Robot) -> None:
    q = _standing(robot, 20)
    q[7:9, 2] -= 0.003
    metrics = evaluate_trajectory(robot, _trajectory(robot, q))
    assert metrics.ground_penetration == pytest.approx(0.003, abs=1e-12)


def test_rolling_over_the_toes_is_not_skating(robot: Robot) -> None:
    """Pitch the robot about the line through the soles' front edges: heels rise, toes stay."""
    model = robot.model
    q0 = robot.reference_configuration
    model.update_placements(q0)
    foot = model.frame_pose(model.frame_id(robot.frames["left_foot"]))
    toe = foot.act(robot.soles["left_foot"].corners()[0])
    rows = []
    for angle in np.linspace(0.0, 0.3, 30):
        pivot = pin.SE3(pin.utils.rotate("y", angle), toe - pin.utils.rotate("y", angle) @ toe)
        base = pivot * pin.XYZQUATToSE3(q0[:7])
        q = q0.copy()
        q[:7] = pin.SE3ToXYZQUAT(base)
        rows.append(q)
    metrics = evaluate_trajectory(robot, _trajectory(robot, np.array(rows)))
    assert metrics.foot_skating["left_foot"].contact_steps == 29
    assert metrics.foot_skating_max < 1e-9
    assert metrics.ground_penetration < 1e-9


def test_position_violations_count_joint_samples(robot: Robot) -> None:
    model = robot.model
    q = _standing(robot, 10)
    knee = model.joint_index("L_KNEE")
    q[3:6, model.joint_q_index[knee]] = model.limits.upper[knee] + 0.01
    q[4, model.joint_q_index[model.joint_index("R_KNEE")]] = -5e-7  # within tolerance
    metrics = evaluate_trajectory(robot, _trajectory(robot, q))
    assert metrics.position_violations == 3
    assert metrics.worst_position_excess == pytest.approx(0.01)
    assert metrics.worst_position_joint == "L_KNEE"


def test_velocity_violations_count_joint_steps(robot: Robot) -> None:
    model = robot.model
    q = _standing(robot, 12)
    elbow = model.joint_index("R_ELBOW_P")
    limit = model.limits.velocity[elbow]
    steps = np.array([0.0, 1.5, 1.0005, 0.9, 1.2, 0.0, 0, 0, 0, 0, 0])  # speed / limit per step
    column = model.joint_q_index[elbow]
    q[:, column] = -0.3 - np.concatenate([[0.0], np.cumsum(steps * limit * PERIOD)])
    metrics = evaluate_trajectory(robot, _trajectory(robot, q))
    assert metrics.velocity_violations == 2  # 1.5 and 1.2; 1.0005 is within the 0.1 % tolerance
    assert metrics.worst_velocity_ratio == pytest.approx(1.5)
    assert metrics.worst_velocity_joint == "R_ELBOW_P"


def test_derated_limits_in_the_trajectory_are_the_ones_checked(robot: Robot) -> None:
    model = robot.model
    q = _standing(robot, 5)
    joint = model.joint_index("WAIST_Y")
    q[:, model.joint_q_index[joint]] = np.arange(5) * 1.0 * PERIOD  # 1 rad/s
    derated = model.limits.velocity.copy()
    derated[joint] = 0.5
    metrics = evaluate_trajectory(robot, _trajectory(robot, q, joint_velocity_limits=derated))
    assert metrics.velocity_violations == 4
    assert metrics.worst_velocity_ratio == pytest.approx(2.0)


def test_contact_flags_replace_the_height_test(robot: Robot) -> None:
    q = _standing(robot, 21)
    q[:, 2] += 0.02  # in the air ...
    q[:, 0] += 0.01 * np.arange(21) * PERIOD  # ... moving at 10 mm/s
    traj = _trajectory(robot, q)
    per_row = np.zeros(21, dtype=bool)
    per_row[5:11] = True
    metrics = evaluate_trajectory(robot, traj, {"left_foot": per_row})
    assert metrics.foot_skating["left_foot"].contact_steps == 5
    assert metrics.foot_skating["left_foot"].mean == pytest.approx(10.0)
    assert metrics.foot_skating["right_foot"].contact_steps == 0


def test_contact_flags_per_source_frame_map_to_steps(robot: Robot) -> None:
    """Two output rows per source frame: a slowed-down trajectory (time dilation 2)."""
    q = _standing(robot, 21)
    k = 21
    times = np.arange(k) * PERIOD
    traj = _trajectory(
        robot,
        q,
        step_start_times=times[:-1:2],
        step_durations=np.full(10, 2 * PERIOD),
        step_durations_qp=np.full(10, 2 * PERIOD),
        step_frames=np.arange(1, 11, dtype=np.int64),
        source_frame_period=PERIOD,
        task_errors={},
        task_levels={},
        fallback_steps=np.zeros(10, dtype=bool),
        solve_times=np.full(10, 1e-4),
    )
    frames = np.zeros(11, dtype=bool)
    frames[2:5] = True  # steps 2->3 and 3->4 are in contact: rows 4..7
    flags = interval_contacts(traj, frames)
    np.testing.assert_array_equal(np.flatnonzero(flags), [4, 5, 6, 7])
    metrics = evaluate_trajectory(robot, traj, {"left_foot": frames})
    assert metrics.time_dilation == pytest.approx(2.0)
    assert metrics.foot_skating["left_foot"].contact_steps == 4
    with pytest.raises(ConfigurationError, match="length 5"):
        interval_contacts(traj, np.ones(5, dtype=bool))


def test_trajectory_of_another_robot_is_rejected(robot: Robot) -> None:
    other = load_robot("h1")
    traj = _trajectory(other, _standing(other, 5))
    with pytest.raises(ConfigurationError, match="lacks joints"):
        evaluate_trajectory(robot, traj)
