"""A pelvis target above a standing foot is one a leg without an ankle roll reaches (Unitree H1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from retarget import body
from retarget.body import BodyTargets
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import Robot, body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-1" / "dataset-1_walk_normal_001.bvh"
SIDES = {body.LEFT_FOOT: "left", body.RIGHT_FOOT: "right"}


@pytest.fixture(scope="module")
def h1() -> Robot:
    return load_robot("h1")


def test_only_legs_without_an_ankle_roll_have_a_plane(h1: Robot) -> None:
    planes = body_dimensions(h1).leg_planes
    assert set(planes) == set(body.FEET)
    # the ankle frame is 0.115 m outward of the hip roll axis, along the pitch axes (y)
    assert planes[body.LEFT_FOOT].offset == pytest.approx(0.11536, abs=1e-6)
    assert planes[body.RIGHT_FOOT].offset == pytest.approx(-0.11536, abs=1e-6)
    np.testing.assert_allclose(planes[body.LEFT_FOOT].pitch_axis, [0.0, 1.0, 0.0], atol=1e-9)
    for other in ("jvrc1", "g1"):  # 6-DoF legs: no such constraint
        assert body_dimensions(load_robot(other)).leg_planes == {}


def _plane_gaps(robot: Robot, targets: BodyTargets, foot: str, frames: np.ndarray) -> np.ndarray:
    """Distance [m] of the foot target from its leg's pitch plane, by the URDF's kinematics: the
    pelvis at its target, the hip yaw and roll turning the leg so the foot frame is as flat as the
    target (``Pᵀ F = Rz(ψ) Rx(φ) Ry(θ)``); the pitch joints cannot move the foot off that plane."""
    model = robot.model
    dims = body_dimensions(robot)
    side = SIDES[foot]
    rest_pelvis = dims.rest_transforms[body.PELVIS][:3, :3]
    rest_foot = dims.rest_transforms[foot][:3, :3]
    pitch_joint = model.model.getJointId(f"{side}_hip_pitch_joint")
    gaps = []
    for k in frames:
        pelvis = targets.rotations[body.PELVIS][k]
        relative = (pelvis @ rest_pelvis.T).T @ targets.rotations[foot][k] @ rest_foot.T
        q = np.array(robot.reference_configuration)
        q[:3] = targets.positions[body.PELVIS][k]
        q[3:7] = pin.Quaternion(pelvis).coeffs()
        for joint, angle in (
            ("hip_yaw", np.arctan2(-relative[0, 1], relative[1, 1])),
            ("hip_roll", np.arcsin(relative[2, 1])),
            ("hip_pitch", 0.0),
            ("knee", 0.4),
            ("ankle", 0.0),
        ):
            q[model.joint_q_index[model.joint_index(f"{side}_{joint}_joint")]] = angle
        model.update_placements(q)
        placement = model.data.oMi[pitch_joint]
        axis = placement.rotation @ np.array([0.0, 1.0, 0.0])
        gaps.append(float(axis @ (targets.positions[foot][k] - placement.translation)))
    return np.abs(np.asarray(gaps))


def _single_support_middles(targets: BodyTargets, margin: int) -> dict[str, np.ndarray]:
    """Frames where one foot stands alone, ``margin`` frames away from any contact change."""
    left = targets.contacts[body.LEFT_FOOT]
    right = targets.contacts[body.RIGHT_FOOT]
    alone = {body.LEFT_FOOT: left & ~right, body.RIGHT_FOOT: right & ~left}
    change = np.flatnonzero(np.diff(left.astype(int)) | np.diff(right.astype(int))) + 1
    frames = np.arange(left.size)
    far = np.min(np.abs(frames[:, None] - change[None, :]), axis=1) > margin
    return {foot: np.flatnonzero(flags & far) for foot, flags in alone.items()}


def test_the_pelvis_target_stands_on_the_standing_legs_plane(h1: Robot) -> None:
    motion = load_motion(WALK)
    dims = body_dimensions(h1)
    moved = compute_targets(motion, dims)
    exact = compute_targets(motion, dims, settings=MappingSettings(leg_plane_smoothing_time=0.0))
    performer = compute_targets(motion, dims, settings=MappingSettings(pelvis_on_leg_planes=False))
    for foot, frames in _single_support_middles(moved, margin=2).items():
        assert frames.size > 10
        # the performer's pelvis sways over the standing foot by centimetres more than H1's leg
        # can without rolling the pelvis (measured: 1.4-2.8 cm mean, 4-6 cm at most); the moved
        # target is on the plane (to the damping's 0.1 % of the move), and within 0.5 mm mean
        # (5 mm at most, on the clip's first frame) once the move is smoothed over 0.1 s
        assert _plane_gaps(h1, performer, foot, frames).mean() > 0.01
        assert _plane_gaps(h1, exact, foot, frames).max() < 1e-4
        gaps = _plane_gaps(h1, moved, foot, frames)
        assert gaps.mean() < 1e-3 and gaps.max() < 1e-2


LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


@pytest.fixture(scope="module")
def lafan_on_h1(h1: Robot) -> dict[str, BodyTargets]:
    motion = load_motion(LAFAN)
    dims = body_dimensions(h1)
    return {
        "reached": compute_targets(motion, dims),
        "performer": compute_targets(
            motion, dims, settings=MappingSettings(swing_within_leg_range=False)
        ),
    }


def _relative_turns(robot: Robot, targets: BodyTargets, foot: str) -> tuple[np.ndarray, ...]:
    """(N,) hip yaw ψ and roll φ [rad] of ``Pᵀ F = Rz(ψ) Rx(φ) Ry(θ)`` for the foot's targets."""
    dims = body_dimensions(robot)
    pelvis = targets.rotations[body.PELVIS] @ dims.rest_transforms[body.PELVIS][:3, :3].T
    turn = targets.rotations[foot] @ dims.rest_transforms[foot][:3, :3].T
    relative = np.transpose(pelvis, (0, 2, 1)) @ turn
    yaw = np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])
    roll = np.arcsin(np.clip(relative[:, 2, 1], -1.0, 1.0))
    return yaw, roll


def test_swing_feet_turn_no_further_than_the_hips_let_them(
    h1: Robot, lafan_on_h1: dict[str, BodyTargets]
) -> None:
    # H1's hip yaw and roll are -0.43..0.43 rad; LAFAN1's performer kicks and spins with swing
    # feet turned 1-2 rad from the pelvis, which the 5-DoF leg cannot follow
    reached, performer = lafan_on_h1["reached"], lafan_on_h1["performer"]
    limit = 0.43 - 0.5 * MappingSettings().foot_yaw_margin
    for foot in body.FEET:
        contact = reached.contacts[foot]
        frames = np.arange(contact.size)
        starts_and_ends = np.flatnonzero(np.diff(contact.astype(int))) + 1
        # away from the lift-off and touch-down pins (lift_time = 0.1 s = 3 frames)
        free = ~contact & (np.min(np.abs(frames[:, None] - starts_and_ends[None, :]), axis=1) > 3)
        assert free.sum() > 300
        yaw, roll = _relative_turns(h1, reached, foot)
        assert np.abs(yaw[free]).max() <= limit + 1e-9
        assert np.abs(roll[free]).max() <= limit + 1e-9
        yaw, roll = _relative_turns(h1, performer, foot)
        assert max(np.abs(yaw[free]).max(), np.abs(roll[free]).max()) > 1.0


def test_a_pirouette_on_a_standing_foot_keeps_the_pelvis_within_the_hip_yaw(
    h1: Robot, lafan_on_h1: dict[str, BodyTargets]
) -> None:
    # LAFAN1 frames 1963-1981: the performer turns 360° on the left foot. The pelvis turn once
    # averaged a flip of the range's nearest end (a 2π jump) away, and the target spun with the
    # performer, up to 2.8 rad from the standing foot; now it stays within the hip yaw range.
    targets = lafan_on_h1["reached"]
    frames = np.arange(1964, 1978)
    assert targets.contacts[body.LEFT_FOOT][frames].all()
    yaw, _ = _relative_turns(h1, targets, body.LEFT_FOOT)
    assert np.abs(yaw[frames]).max() <= 0.43
