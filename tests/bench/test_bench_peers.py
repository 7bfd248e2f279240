"""Smoke tests of the peer benchmark: the adapters run on a few frames and are measured like ours.

A peer whose package is not installed (extra ``bench``) is skipped with the reason.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pinocchio as pin
import pytest
from peers_lib.metrics import JSON_KEYS, frame_end_errors, ours_row, peer_row, peer_trajectory
from peers_lib.problem import PeerProblem
from peers_lib.report import markdown, peer_wins
from peers_lib.run import CLIPS, peer_solver

from retarget.mocap.motion import Motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality import evaluate_trajectory
from retarget.robot import Robot

#: The keys issue 7 asks for, in its order.
ISSUE_KEYS = [
    "method",
    "robot",
    "clip",
    "frames",
    "frames_per_second",
    "position_violations",
    "velocity_violations",
    "feet_error_max_m",
    "hands_error_mean_m",
    "pelvis_error_mean_m",
    "skate_mean_mm_s",
    "time_dilation",
]


def _require(module: str) -> None:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"peer package '{module}' is not installed (pip install -e '.[bench]')")


def _random_configuration(robot: Robot, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = np.array(robot.reference_configuration, dtype=float)
    limits = robot.model.limits
    q[robot.model.joint_q_index] = rng.uniform(limits.lower, limits.upper)
    q[:3] += rng.uniform(-0.5, 0.5, 3)
    q[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(*rng.uniform(-0.5, 0.5, 3))).coeffs()
    return q


def _pinocchio_frames(robot: Robot, q: np.ndarray) -> dict[str, pin.SE3]:
    model = robot.model.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return {f: data.oMf[model.getFrameId(f)].copy() for f in robot.frames.values()}


def test_mujoco_model_has_our_kinematics(bench_robot: Robot) -> None:
    _require("mink")
    import mujoco
    from peers_lib.mink_peer import MujocoRobot

    mj = MujocoRobot(bench_robot)
    q = _random_configuration(bench_robot, 3)
    data = mujoco.MjData(mj.model)
    data.qpos[:] = mj.to_qpos(q)
    mujoco.mj_kinematics(mj.model, data)
    for frame, pose in _pinocchio_frames(bench_robot, q).items():
        body = mj.model.body(frame).id
        assert np.allclose(data.xpos[body], pose.translation, atol=1e-9), frame
        assert np.allclose(data.xmat[body].reshape(3, 3), pose.rotation, atol=1e-9), frame
    assert np.allclose(mj.to_configurations(mj.to_qpos(q)[None])[0], q)


def test_placo_model_has_our_kinematics(bench_robot: Robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _require("placo")
    from peers_lib.placo_peer import _placo_robot

    problem = type("P", (), {"robot": bench_robot})()
    wrapper, joint_q = _placo_robot(problem, tmp_path)  # type: ignore[arg-type]
    q = _random_configuration(bench_robot, 4)
    state = np.array(wrapper.state.q)
    state[:7] = q[:7]
    state[joint_q] = q[bench_robot.model.joint_q_index]
    wrapper.state.q = state
    wrapper.update_kinematics()
    for frame, pose in _pinocchio_frames(bench_robot, q).items():
        assert np.allclose(wrapper.get_T_world_frame(frame), pose.homogeneous, atol=1e-9), frame


@pytest.mark.parametrize("peer", ["pink", "mink", "placo"])
def test_peer_tracks_the_targets_within_limits(peer: str, bench_problem: PeerProblem) -> None:
    _require({"pink": "pink", "mink": "mink", "placo": "placo"}[peer])
    run = peer_solver(peer)(bench_problem)
    n, nq = bench_problem.frame_count, bench_problem.robot.model.nq
    assert run.configurations.shape == (n, nq)
    assert np.isfinite(run.configurations).all()
    assert np.allclose(np.linalg.norm(run.configurations[:, 3:7], axis=1), 1.0, atol=1e-9)
    assert run.failed_frames == 0
    row = peer_row(bench_problem, run, "smoke")
    assert row.frames == n
    assert row.position_violations == 0
    assert row.time_dilation == pytest.approx(1.0)
    # a walk's first frames are easy: every peer follows the feet and the hands closely (placo on
    # JVRC-1: 5.7 mm since swing soles are kept 20 mm up, a faster first lift than at 10 mm)
    assert row.feet_error_max_m < 1e-2
    assert row.hands_error_mean_m < 2e-2
    assert row.pelvis_error_mean_m < 2e-2
    assert row.frames_per_second > 0.0


def test_peer_trajectory_is_measured_like_ours(bench_problem: PeerProblem) -> None:
    _require("pink")
    run = peer_solver("pink")(bench_problem)
    trajectory = peer_trajectory(bench_problem, run)
    n = bench_problem.frame_count
    assert trajectory.sample_count == n
    assert np.allclose(np.diff(trajectory.times), bench_problem.frame_period)
    assert trajectory.step_count == n - 1
    quality = evaluate_trajectory(bench_problem.robot, trajectory)
    assert quality.time_dilation == pytest.approx(1.0)
    assert quality.level1_error_max == pytest.approx(
        max(
            trajectory.task_errors["left_foot.position"].max(),
            trajectory.task_errors["right_foot.position"].max(),
            trajectory.task_errors["left_foot.orientation"].max(),
            trajectory.task_errors["right_foot.orientation"].max(),
        )
    )


def test_ours_row_and_report(
    bench_robot: Robot, bench_motion: Motion, bench_problem: PeerProblem
) -> None:
    result = retarget_motion(bench_motion, bench_robot, RunOptions(robot=bench_robot.name))
    row = ours_row(result, bench_robot, "smoke", "decoupled")
    assert list(row.as_json()) == ISSUE_KEYS == list(JSON_KEYS)
    errors = frame_end_errors(result.trajectory)
    assert errors["left_foot.position"].shape == (bench_motion.frame_count - 1,)
    feet = np.concatenate([errors["left_foot.position"], errors["right_foot.position"]])
    assert row.feet_error_max_m == pytest.approx(float(feet.max()))
    assert row.feet_error_max_m <= result.quality.level1_error_max + 1e-15
    assert row.position_violations == 0 and row.velocity_violations == 0
    assert row.time_dilation >= 1.0 - 1e-9

    # a peer better on the hands is named in the section, one worse is not
    better = dataclasses.replace(row, method="pink", hands_error_mean_m=row.hands_error_mean_m / 2)
    worse = dataclasses.replace(row, method="mink", hands_error_mean_m=row.hands_error_mean_m * 2)
    wins = peer_wins([row, better, worse])
    assert any("**pink** beats decoupled on hands error mean" in line for line in wins)
    assert not any("**mink**" in line for line in wins)
    text = markdown(
        [row, better, worse], command="python benchmarks/peers.py", clips=CLIPS, notes={}
    )
    assert f"| {bench_robot.name} | smoke | decoupled | {row.frames} |" in text
    assert "pin-pink" in text and "python benchmarks/peers.py" in text


def test_pose_and_self_collision_are_measured_alike(
    bench_robot: Robot, bench_motion: Motion, bench_problem: PeerProblem
) -> None:
    """Ours and the mink peer get the same pose and self-collision figures, in the section too."""
    _require("mink")
    from peers_lib.metrics import FIDELITY_KEYS

    result = retarget_motion(bench_motion, bench_robot, RunOptions(robot=bench_robot.name))
    ours = ours_row(result, bench_robot, "smoke", "decoupled", bench_motion)
    peer = peer_row(bench_problem, peer_solver("mink")(bench_problem), "smoke", bench_motion)
    for row in (ours, peer):
        for key, *_ in FIDELITY_KEYS:
            assert np.isfinite(row.extras[key]), (row.method, key)
        # a walk's first frames: both stay near the performer's pose (degrees, not tens)
        assert 0.0 < row.extras["pose_mean_deg"] < 30.0
        assert 0.0 <= row.extras["contact_share"] <= 1.0
    assert list(peer.as_json()) == list(JSON_KEYS)  # the issue's keys stay as they are
    text = markdown([ours, peer], command="python benchmarks/peers.py", clips=CLIPS, notes={})
    assert "### Pose fidelity and self-collision" in text
    assert f"| {bench_robot.name} | smoke | mink | {peer.extras['pose_mean_deg']:.1f} |" in text
