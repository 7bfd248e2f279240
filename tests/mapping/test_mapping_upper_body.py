"""Torso targets kept to the turn the joints between pelvis and torso allow (H1's torso yaw)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.mapping.rotations import exp_rotations, log_rotations, transposed
from retarget.mapping.targets import compute_targets
from retarget.mapping.upper_body import twist_about
from retarget.mocap.motion import load_motion
from retarget.pipeline import single_joint_axis, upper_body_within_joints
from retarget.robot import body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
Z = np.array([0.0, 0.0, 1.0])


def test_the_twist_of_a_turn_about_the_axis_is_the_turn_and_of_a_lean_none() -> None:
    turns = exp_rotations(np.array([[0.0, 0.0, 0.7], [0.4, 0.0, 0.0], [0.0, -0.3, 0.0]]))
    twists = twist_about(turns, Z)
    np.testing.assert_allclose(twists[0], turns[0], atol=1e-12)
    np.testing.assert_allclose(twists[1:], np.tile(np.eye(3), (2, 1, 1)), atol=1e-12)
    # a lean after a turn: the twist is the turn
    lean_after_turn = exp_rotations(np.array([[0.3, 0.0, 0.0]]))[0] @ turns[0]
    np.testing.assert_allclose(twist_about(lean_after_turn[None], Z)[0], turns[0], atol=1e-12)


@pytest.mark.parametrize(("name", "single"), [("h1", True), ("g1", False), ("jvrc1", False)])
def test_only_a_torso_on_one_joint_axis_is_found(name: str, single: bool) -> None:
    robot = load_robot(name)
    found = single_joint_axis(robot.model, robot.frames, robot.reference_configuration, body.TORSO)
    assert (found is not None) == single
    if found is not None:  # H1: the torso yaw joint
        np.testing.assert_allclose(np.abs(found[0]), Z, atol=1e-9)


def test_h1_torso_targets_lean_with_the_pelvis_target() -> None:
    robot = load_robot("h1")
    dims = body_dimensions(robot)
    targets = compute_targets(load_motion(LAFAN, end=2300), dims)
    rest = {b: dims.rest_transforms[b][:3, :3] for b in (body.PELVIS, body.TORSO)}

    def leans(t: object) -> np.ndarray:
        rotations = t.rotations  # type: ignore[attr-defined]
        pelvis = rotations[body.PELVIS] @ rest[body.PELVIS].T
        torso = rotations[body.TORSO] @ rest[body.TORSO].T
        vectors = log_rotations(transposed(pelvis) @ torso)
        return np.asarray(np.hypot(vectors[:, 0], vectors[:, 1]))

    assert leans(targets).max() > np.radians(30.0)  # LAFAN1's spine, off the pelvis
    kept = upper_body_within_joints(
        robot.model, robot.frames, robot.reference_configuration, targets
    )
    assert leans(kept).max() < 1e-9
    np.testing.assert_array_equal(kept.positions[body.TORSO], targets.positions[body.TORSO])
