"""Trajectories and performers built from a real robot's own kinematics, for known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget.mocap.motion import Motion
from retarget.quality.segments import robot_points
from retarget.robot import Robot
from retarget.robot.kinematics import frame_trajectories
from retarget.trajectory import Trajectory

PERIOD = 0.01
DATA = Path(__file__).resolve().parents[2] / "data"
WALK = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"

#: The performer skeleton built from a robot: (joint, parent index, robot point or "" for a link).
_SKELETON = (
    ("pelvis", -1, ""),
    ("left_hip", 0, "left_hip"),
    ("left_knee", 1, "left_knee"),
    ("left_foot", 2, "left_ankle"),
    ("right_hip", 0, "right_hip"),
    ("right_knee", 4, "right_knee"),
    ("right_foot", 5, "right_ankle"),
    ("chest", 0, ""),
    ("left_shoulder", 7, "left_shoulder"),
    ("left_elbow", 8, "left_elbow"),
    ("left_hand", 9, "left_wrist"),
    ("right_shoulder", 7, "right_shoulder"),
    ("right_elbow", 11, "right_elbow"),
    ("right_hand", 12, "right_wrist"),
)


def trajectory_of(robot: Robot, q: np.ndarray) -> Trajectory:
    """A trajectory whose rows are the configurations ``q`` (K, nq), one solver step per row."""
    k = q.shape[0]
    model = robot.model
    times = np.arange(k) * PERIOD
    theta = q[:, model.joint_q_index]
    return Trajectory(
        robot_name=robot.name,
        joint_names=model.joint_names,
        times=times,
        base_positions=q[:, :3],
        base_quaternions=q[:, 3:7],
        joint_positions=theta,
        joint_velocities=np.zeros_like(theta),
        control_period=PERIOD,
        source_frame_period=PERIOD,
        step_start_times=times[:-1],
        step_durations=np.full(k - 1, PERIOD),
        step_durations_qp=np.full(k - 1, PERIOD),
        step_frames=np.arange(1, k, dtype=np.int64),
        task_errors={},
        task_levels={},
        fallback_steps=np.zeros(k - 1, dtype=bool),
        solve_times=np.full(k - 1, 1e-4),
        joint_lower_limits=model.limits.lower,
        joint_upper_limits=model.limits.upper,
        joint_velocity_limits=model.limits.velocity,
    )


def robot_as_performer(robot: Robot, trajectory: Trajectory) -> Motion:
    """A performer whose joints are the robot's own segment points along ``trajectory`` (one
    frame per row), its pelvis the robot's root link and its chest the mid-shoulders."""
    points = robot_points(robot)
    frames = sorted({p.frame for p in points.values()})
    poses = frame_trajectories(
        robot.model,
        trajectory.base_positions,
        trajectory.base_quaternions,
        trajectory.joint_positions,
        frames,
    )
    at = {name: poses[p.frame].positions for name, p in points.items()}
    at["chest"] = 0.5 * (at["left_shoulder"] + at["right_shoulder"])
    columns = [
        trajectory.base_positions if name == "pelvis" else at[point or name]
        for name, _, point in _SKELETON
    ]
    positions = np.stack(columns, axis=1)
    n, j = positions.shape[:2]
    names = tuple(name for name, _, _ in _SKELETON)
    return Motion(
        source=Path(f"{robot.name}-fk.bvh"),
        joint_names=names,
        parents=tuple(parent for _, parent, _ in _SKELETON),
        world_positions=positions,
        world_rotations=np.tile(np.eye(3), (n, j, 1, 1)),
        frame_period=trajectory.source_frame_period,
        convention="user",
        body_joints={name: name for name in names if name not in ("left_knee", "right_knee")},
        units="m",
        unit_scale=1.0,
        up_axis="z",
    )
