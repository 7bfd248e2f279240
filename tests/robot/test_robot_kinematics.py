"""Batched forward kinematics over trajectory rows against pinocchio, row by row."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from retarget.ik.model import KinematicModel
from retarget.robot import load_robot
from retarget.robot.kinematics import frame_trajectories, quaternions_to_matrices


def _random_rows(model: KinematicModel, rows: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = np.array([pin.randomConfiguration(model.model) for _ in range(rows)])
    q[:, :3] = rng.normal(0.0, 2.0, (rows, 3)) if model.floating_base else q[:, :3]
    return q


def _check_against_pinocchio(model: KinematicModel, frames: list[str], q: np.ndarray) -> float:
    base_p = q[:, :3] if model.floating_base else np.zeros((q.shape[0], 3))
    base_q = q[:, 3:7] if model.floating_base else np.tile([0, 0, 0, 1.0], (q.shape[0], 1))
    poses = frame_trajectories(model, base_p, base_q, q[:, model.joint_q_index], frames)
    worst = 0.0
    for row in range(q.shape[0]):
        pin.framesForwardKinematics(model.model, model.data, q[row])
        for name in frames:
            expected = model.data.oMf[model.frame_id(name)]
            worst = max(
                worst,
                float(np.abs(poses[name].rotations[row] - expected.rotation).max()),
                float(np.abs(poses[name].positions[row] - expected.translation).max()),
            )
    return worst


@pytest.mark.parametrize("name", ["jvrc1", "g1", "h1"])
def test_batched_frames_equal_pinocchio_on_shipped_robots(name: str) -> None:
    robot = load_robot(name)
    frames = sorted(set(robot.frames.values()))
    q = _random_rows(robot.model, 50, seed=1)
    assert _check_against_pinocchio(robot.model, frames, q) < 1e-12


def test_frames_sharing_a_chain_are_placed_as_alone() -> None:
    """Frames asked together share the joints their chains have in common (placed once): each
    is bitwise what it is when asked alone."""
    robot = load_robot("jvrc1")
    model = robot.model
    frames = sorted(set(robot.frames.values()))
    q = _random_rows(model, 20, seed=2)
    args = (q[:, :3], q[:, 3:7], q[:, model.joint_q_index])
    together = frame_trajectories(model, *args, frames)
    for name in frames:
        alone = frame_trajectories(model, *args, [name])[name]
        np.testing.assert_array_equal(together[name].rotations, alone.rotations)
        np.testing.assert_array_equal(together[name].positions, alone.positions)


def test_unaligned_and_prismatic_joints(tmp_path: Path) -> None:
    urdf = tmp_path / "mixed.urdf"
    urdf.write_text(
        '<robot name="mixed"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>'
        '<link name="e"/><joint name="back" type="revolute"><parent link="d"/><child link="e"/>'
        '<origin xyz="0 0 0.1"/><axis xyz="0 -1 0"/>'
        '<limit lower="-2" upper="2" velocity="1" effort="1"/></joint>'
        '<joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>'
        '<origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint>'
        '<joint name="tilt" type="revolute"><parent link="b"/><child link="c"/>'
        '<origin xyz="0 0.3 0" rpy="0 0.2 0.1"/><axis xyz="0.6 0 0.8"/>'
        '<limit lower="-2" upper="2" velocity="1" effort="1"/></joint>'
        '<joint name="tip" type="fixed"><parent link="c"/><child link="d"/>'
        '<origin xyz="0.05 0.02 0.4"/></joint></robot>',
        encoding="utf-8",
    )
    for floating in (True, False):
        model = KinematicModel.from_urdf(urdf, floating_base=floating)
        q = _random_rows(model, 40, seed=2)
        assert _check_against_pinocchio(model, ["e", "d", "c", "b"], q) < 1e-12


def test_quaternions_to_matrices_normalises() -> None:
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(20, 4)) * 3.0
    matrices = quaternions_to_matrices(quats)
    for quat, matrix in zip(quats, matrices, strict=True):
        unit = quat / np.linalg.norm(quat)
        expected = pin.Quaternion(unit[3], unit[0], unit[1], unit[2]).toRotationMatrix()
        np.testing.assert_allclose(matrix, expected, atol=1e-12)


def test_numpy_walk_where_the_compiled_kinematics_lacks_a_joint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A model the compiled kinematics cannot build (NotImplementedError) takes the numpy walk,
    which equals pinocchio as well."""
    import retarget.robot.kinematics as kinematics

    def lacking(*_: object) -> None:
        raise NotImplementedError("a joint the compiled kinematics lacks")

    monkeypatch.setattr(kinematics, "native_kinematics", lacking)
    robot = load_robot("g1")
    frames = sorted(set(robot.frames.values()))
    q = _random_rows(robot.model, 30, seed=4)
    assert _check_against_pinocchio(robot.model, frames, q) < 1e-12
