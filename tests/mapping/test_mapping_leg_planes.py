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
    # (not ramped into the other foot's landing either: that moves the centre towards its plane)
    exact = compute_targets(
        motion,
        dims,
        settings=MappingSettings(leg_plane_smoothing_time=0.0, landing_anticipation_time=0.0),
    )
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
        # (1.2-1.3 mm mean, 11 mm at most, with the centre moving towards the other foot's plane
        # over the 0.1 s before it lands)
        assert gaps.mean() < 1.5e-3 and gaps.max() < 1.2e-2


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
    limit = 0.43 - MappingSettings().hip_yaw_margin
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


def test_the_pelvis_turns_within_a_landing_foots_hip_yaw_before_it_lands(h1: Robot) -> None:
    # LAFAN1 frames 1436-1438: the right foot lands at 1439, turned to its lock 25° from the pelvis
    # target in yaw, beyond H1's ±0.43 rad hip yaw; the IK weighs the landing orientation 100x,
    # crouched by 0.5 m to turn it, and level 1 fell back at the touch-down
    motion = load_motion(LAFAN)
    dims = body_dimensions(h1)
    frames = np.arange(1436, 1439)
    worst = {}
    for landing_time in (0.0, 0.1):
        targets = compute_targets(
            motion, dims, settings=MappingSettings(landing_anticipation_time=landing_time)
        )
        contact = targets.contacts[body.RIGHT_FOOT]
        assert not contact[frames].any() and contact[1439]
        pelvis = (
            targets.rotations[body.PELVIS][frames] @ dims.rest_transforms[body.PELVIS][:3, :3].T
        )
        lock = (
            targets.rotations[body.RIGHT_FOOT][1439]
            @ dims.rest_transforms[body.RIGHT_FOOT][:3, :3].T
        )
        relative = np.transpose(pelvis, (0, 2, 1)) @ lock
        worst[landing_time] = float(np.abs(np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])).max())
    assert worst[0.0] > 0.43
    assert worst[0.1] < worst[0.0] - 0.05


def test_a_touch_downs_plane_move_is_ramped_in_before_it() -> None:
    from retarget.mapping.trunk import _landing_frames, _ramp_into_landings

    contact = np.zeros(12, dtype=bool)
    contact[6:9] = True
    held, frame = _landing_frames(contact, 3)
    np.testing.assert_array_equal(np.flatnonzero(held), [3, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(frame[3:9], [6, 6, 6, 6, 7, 8])
    shift = np.zeros((12, 3))
    shift[6:9, 0] = 0.4  # the move onto the landing leg's plane, from the touch-down on
    ramped = _ramp_into_landings(shift, {body.LEFT_FOOT: contact}, 3)
    np.testing.assert_allclose(ramped[:, 0], [0, 0, 0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4, 0, 0, 0])
    np.testing.assert_allclose(ramped[:, 1:], 0.0)
    # none before a contact that a short gap separates from the previous one (the foot in the
    # air for one frame only: that frame takes the next contact's move)
    contact[4] = True
    ramped = _ramp_into_landings(shift, {body.LEFT_FOOT: contact}, 3)
    np.testing.assert_allclose(ramped[:6, 0], [0, 0, 0, 0, 0, 0.3])
