"""Trajectories of the real shipped robots (smooth motions within limits) for the writer tests.

A plain module (unique name) that tests and benchmarks can import; the fixtures are in conftest.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio

from retarget.body import FEET, LEFT_FOOT, LEFT_HAND, PELVIS, RIGHT_FOOT, RIGHT_HAND, BodyTargets
from retarget.trajectory import FloatArray, Trajectory

ROBOTS_DIR = Path(__file__).resolve().parents[2] / "robots"
URDFS = {
    "jvrc1": ROBOTS_DIR / "jvrc1" / "jvrc_description" / "urdf" / "jvrc1.urdf",
    "g1": ROBOTS_DIR
    / "g1"
    / "example-robot-data"
    / "robots"
    / "g1_description"
    / "urdf"
    / "g1_29dof_rev_1_0.urdf",
    "h1": ROBOTS_DIR / "h1" / "h1_description" / "urdf" / "h1.urdf",
}
#: Robot frames standing in for the task bodies, per robot.
BODY_FRAMES = {
    "jvrc1": {
        PELVIS: "PELVIS_S",
        LEFT_FOOT: "L_ANKLE_P_S",
        RIGHT_FOOT: "R_ANKLE_P_S",
        LEFT_HAND: "L_WRIST_Y_S",
        RIGHT_HAND: "R_WRIST_Y_S",
    },
    "g1": {
        PELVIS: "pelvis",
        LEFT_FOOT: "left_ankle_roll_link",
        RIGHT_FOOT: "right_ankle_roll_link",
        LEFT_HAND: "left_wrist_yaw_link",
        RIGHT_HAND: "right_wrist_yaw_link",
    },
    "h1": {
        PELVIS: "pelvis",
        LEFT_FOOT: "left_ankle_link",
        RIGHT_FOOT: "right_ankle_link",
        LEFT_HAND: "left_elbow_link",
        RIGHT_HAND: "right_elbow_link",
    },
}


def load_model(urdf: Path) -> pinocchio.Model:
    """The floating-base pinocchio model of ``urdf``."""
    return pinocchio.buildModelFromUrdf(str(urdf), pinocchio.JointModelFreeFlyer())


def yaw_quaternions(yaw: FloatArray) -> FloatArray:
    """(N, 4) quaternions (x, y, z, w) of rotations by ``yaw`` [rad] about Z."""
    half = 0.5 * yaw
    zeros = np.zeros_like(yaw)
    return np.column_stack((zeros, zeros, np.sin(half), np.cos(half)))


def make_trajectory(
    robot: str,
    *,
    steps: int = 120,
    control_period: float = 0.005,
    source_frame_period: float = 1.0 / 30.0,
    seed: int = 0,
    peak_slowdown: float = 3.0,
) -> Trajectory:
    """A smooth walking-and-waving trajectory of a shipped robot, with slowed-down stretches.

    Joint angles are sinusoids inside 60 % of each joint's range, at most half as fast as the rated
    velocity limits; the base walks along +X at 0.3 m/s, bobs 1 cm and turns 0.5 rad. Steps last
    ``n * T_s`` with ``n`` the smallest integer covering the source frame period, rising to
    ``peak_slowdown`` times that in the middle third (as if limits demanded it).
    """
    rng = np.random.default_rng(seed)
    model = load_model(URDFS[robot])
    joint_names = tuple(model.names[2:])
    lower = model.lowerPositionLimit[7:].copy()
    upper = model.upperPositionLimit[7:].copy()
    velocity_limits = model.velocityLimit[6:].copy()

    n_base = int(np.ceil(source_frame_period / control_period - 1e-9))
    slowdown = 1.0 + (peak_slowdown - 1.0) * np.exp(
        -(((np.arange(steps) - steps / 2) / (steps / 8)) ** 2)
    )
    qp_durations = source_frame_period * slowdown * (1.0 - 0.1 * rng.random(steps))
    ticks = np.maximum(np.ceil(qp_durations / control_period - 1e-9).astype(np.int64), n_base // 2)
    step_durations = ticks * control_period
    step_start_ticks = np.concatenate(([0], np.cumsum(ticks)[:-1]))
    sample_count = int(ticks.sum()) + 1
    times: FloatArray = np.arange(sample_count, dtype=np.float64) * control_period

    middle = 0.5 * (lower + upper)
    amplitude = 0.3 * (upper - lower)
    frequency = 0.2 + 0.6 * rng.random(len(joint_names))  # [Hz]
    # Peak speed 2 pi f A at most half the rated limit.
    frequency = np.minimum(
        frequency, 0.5 * velocity_limits / (2.0 * np.pi * np.maximum(amplitude, 1e-9))
    )
    phase = 2.0 * np.pi * rng.random(len(joint_names))
    angle = 2.0 * np.pi * times[:, None] * frequency[None, :] + phase[None, :]
    joint_positions = middle + amplitude * np.sin(angle)
    joint_velocities = np.empty_like(joint_positions)
    joint_velocities[:-1] = np.diff(joint_positions, axis=0) / control_period
    joint_velocities[-1] = joint_velocities[-2]

    base_positions = np.column_stack(
        (0.3 * times, 0.05 * np.sin(0.5 * times), 0.8 + 0.01 * np.sin(2.0 * np.pi * times))
    )
    base_quaternions = yaw_quaternions(0.5 * times / times[-1])

    step_end = step_start_ticks + ticks
    task_errors: dict[str, FloatArray] = {}
    task_levels: dict[str, int] = {}
    for body, level, scale in (
        (LEFT_FOOT, 1, 1e-8),
        (RIGHT_FOOT, 1, 1e-8),
        (PELVIS, 2, 1e-3),
        (LEFT_HAND, 2, 1e-2),
        (RIGHT_HAND, 2, 1e-2),
    ):
        for part in ("position", "orientation"):
            name = f"{body}.{part}"
            task_errors[name] = scale * (1.0 + np.abs(np.sin(0.1 * step_end + len(name))))
            task_levels[name] = level
    fallback = np.zeros(steps, dtype=bool)
    fallback[steps // 3] = True

    return Trajectory(
        robot_name=robot,
        joint_names=joint_names,
        times=times,
        base_positions=base_positions,
        base_quaternions=base_quaternions,
        joint_positions=joint_positions,
        joint_velocities=joint_velocities,
        control_period=control_period,
        source_frame_period=source_frame_period,
        step_start_times=step_start_ticks * control_period,
        step_durations=step_durations,
        step_durations_qp=qp_durations,
        step_frames=np.arange(1, steps + 1, dtype=np.int64),
        task_errors=task_errors,
        task_levels=task_levels,
        fallback_steps=fallback,
        solve_times=1e-4 * (1.0 + rng.random(steps)),
        joint_lower_limits=lower,
        joint_upper_limits=upper,
        joint_velocity_limits=velocity_limits,
        metadata={"clip": f"synthetic_{robot}", "urdf": str(URDFS[robot])},
    )


def configuration_at(model: pinocchio.Model, trajectory: Trajectory, row: int) -> FloatArray:
    """Pinocchio configuration of ``trajectory`` at sample ``row``."""
    return np.concatenate(
        (
            trajectory.base_positions[row],
            trajectory.base_quaternions[row],
            trajectory.joint_positions[row],
        )
    )


def make_targets(robot: str, trajectory: Trajectory) -> BodyTargets:
    """Task targets (robot frames by FK at each source frame) and a 'performer' (robot frames x1.1).

    Source frame ``f`` is reached at the end of the step with ``step_frames == f`` (frame 0 at the
    first sample), so the targets coincide with the robot there.
    """
    model = load_model(URDFS[robot])
    data = model.createData()
    step_end_rows = np.rint(
        (trajectory.step_start_times + trajectory.step_durations) / trajectory.control_period
    ).astype(int)
    rows = np.concatenate(([0], step_end_rows))
    frame_ids = {body: model.getFrameId(name) for body, name in BODY_FRAMES[robot].items()}
    performer_frames = [f.name for f in model.frames if f.type == pinocchio.FrameType.BODY]
    positions = {body: np.zeros((len(rows), 3)) for body in frame_ids}
    rotations = {body: np.zeros((len(rows), 3, 3)) for body in frame_ids}
    source = {name: np.zeros((len(rows), 3)) for name in performer_frames}
    for i, row in enumerate(rows):
        pinocchio.framesForwardKinematics(model, data, configuration_at(model, trajectory, row))
        for body, frame_id in frame_ids.items():
            positions[body][i] = data.oMf[frame_id].translation
            rotations[body][i] = data.oMf[frame_id].rotation
        for name in performer_frames:
            source[name][i] = 1.1 * data.oMf[model.getFrameId(name)].translation
    contacts = {
        foot: (np.arange(len(rows)) // 15 + (0 if foot == FEET[0] else 1)) % 2 == 0 for foot in FEET
    }
    return BodyTargets(
        frame_period=trajectory.source_frame_period,
        positions=positions,
        rotations=rotations,
        contacts=contacts,
        leg_scale=1 / 1.1,
        arm_scale=1 / 1.1,
        source_positions=source,
    )
