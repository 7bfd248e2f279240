"""Loading shipped robots: reference configuration, limits, dimensions, errors, descriptions."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from retarget.body import FEET, HANDS, LANDMARKS, PELVIS
from retarget.errors import (
    ConfigurationError,
    RetargetError,
    RobotModelError,
    UnknownNameError,
    UnknownRobotError,
)
from retarget.robot import (
    ROBOTS_DIR,
    Robot,
    body_dimensions,
    describe_robot,
    list_robots,
    load_robot,
)

SHIPPED = ("jvrc1", "g1", "h1")


@pytest.fixture(scope="module")
def robots() -> dict[str, Robot]:
    return {name: load_robot(name) for name in SHIPPED}


def _pose(robot: Robot, body: str, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    model = robot.model
    model.update_placements(robot.reference_configuration if q is None else q)
    pose = model.frame_pose(model.frame_id(robot.frames[body]))
    return np.array(pose.rotation), np.array(pose.translation)


@pytest.mark.parametrize("name", SHIPPED)
def test_reference_configuration_stands_flat_on_the_ground(
    robots: dict[str, Robot], name: str
) -> None:
    robot = robots[name]
    for foot in FEET:
        rotation, position = _pose(robot, foot)
        corners = position + robot.soles[foot].corners() @ rotation.T
        np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-9)
        assert rotation[2, 2] > 1.0 - 1e-9  # sole level
    rotation, position = _pose(robot, PELVIS)
    np.testing.assert_allclose(position[:2], 0.0, atol=1e-12)
    heading = rotation[:2, 0] / np.linalg.norm(rotation[:2, 0])
    np.testing.assert_allclose(heading, [1.0, 0.0], atol=1e-12)
    # The joint angles alone make the soles level: the root is not tilted.
    np.testing.assert_allclose(robot.reference_configuration[3:7], [0, 0, 0, 1], atol=1e-9)


@pytest.mark.parametrize("name", SHIPPED)
def test_reference_pose_has_bent_knees_and_hanging_arms(
    robots: dict[str, Robot], name: str
) -> None:
    robot = robots[name]
    model = robot.model
    theta = model.joint_positions(robot.reference_configuration)
    assert np.all(theta >= model.limits.lower) and np.all(theta <= model.limits.upper)
    knees = [i for i, n in enumerate(model.joint_names) if "knee" in n.lower()]
    assert len(knees) == 2
    assert np.all((theta[knees] >= 0.3) & (theta[knees] <= 0.5))
    for hand, shoulder in zip(HANDS, ("left_shoulder", "right_shoulder"), strict=True):
        hand_z = _pose(robot, hand)[1][2]
        shoulder_z = _pose(robot, shoulder)[1][2]
        assert hand_z < shoulder_z - 0.25
    left_y, right_y = _pose(robot, "left_hand")[1][1], _pose(robot, "right_hand")[1][1]
    assert left_y > 0.1 and right_y < -0.1


def test_jvrc1_model_has_its_fingers_locked(robots: dict[str, Robot]) -> None:
    model = robots["jvrc1"].model
    assert len(model.joint_names) == 32
    assert not any("THUMB" in n or "INDEX" in n or "LITTLE" in n for n in model.joint_names)


@pytest.mark.parametrize("name", SHIPPED)
def test_body_dimensions_are_measured_in_the_reference_pose(
    robots: dict[str, Robot], name: str
) -> None:
    robot = robots[name]
    dims = body_dimensions(robot)
    assert set(LANDMARKS) <= set(dims.rest_transforms)
    assert {PELVIS, *FEET, *HANDS} <= set(dims.rest_transforms)
    for foot in FEET:
        assert dims.ankle_height[foot] == pytest.approx(-robot.soles[foot].offset[2], abs=1e-9)
        assert dims.rest_transforms[foot][2, 3] == pytest.approx(dims.ankle_height[foot], abs=1e-9)
    assert dims.pelvis_height == pytest.approx(dims.rest_transforms[PELVIS][2, 3])
    hip = dims.rest_transforms["left_hip"][:3, 3]
    ankle = dims.rest_transforms["left_foot"][:3, 3]
    assert dims.leg_length == pytest.approx(np.linalg.norm(hip - ankle), rel=1e-6)
    assert 0.5 < dims.leg_length < 0.9
    assert 0.25 < dims.arm_length < 0.7
    assert dims.foot_length == pytest.approx(robot.soles["left_foot"].length)


def test_velocity_scale_derates_every_limit(robots: dict[str, Robot]) -> None:
    slow = load_robot("g1", velocity_scale=0.2)
    np.testing.assert_allclose(slow.model.limits.velocity, 0.2 * robots["g1"].model.limits.velocity)
    np.testing.assert_array_equal(slow.model.limits.lower, robots["g1"].model.limits.lower)


@pytest.mark.parametrize("scale", [0.0, -0.5, 1.5, math.nan, math.inf])
def test_invalid_velocity_scale_is_a_configuration_error(scale: float) -> None:
    with pytest.raises(ConfigurationError, match="velocity scale"):
        load_robot("jvrc1", velocity_scale=scale)


def test_unknown_robot_name_lists_the_shipped_ones() -> None:
    with pytest.raises(UnknownRobotError) as info:
        load_robot("hrp4")
    message = str(info.value)
    assert "'hrp4'" in message
    for name in SHIPPED:
        assert name in message


def test_missing_and_invalid_urdf_files(tmp_path: Path) -> None:
    with pytest.raises(RobotModelError, match="not found"):
        load_robot(tmp_path / "nothing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>", encoding="utf-8")
    with pytest.raises(RobotModelError, match="broken.urdf"):
        load_robot(broken)


@pytest.fixture()
def g1_copy(tmp_path: Path) -> Path:
    """The shipped G1 folder without its settings file, in a temporary folder."""
    shutil.copytree(ROBOTS_DIR / "g1" / "example-robot-data", tmp_path / "example-robot-data")
    return tmp_path / "example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"


def test_settings_naming_a_missing_frame_name_the_settings_file(g1_copy: Path) -> None:
    settings = g1_copy.parent / "retarget.toml"
    settings.write_text(
        '[weights]\nleft_foot = 1.0\n[frames]\npelvis = "pelvis"\nleft_foot = "left_foot_link"\n',
        "utf-8",
    )
    with pytest.raises(UnknownNameError) as info:
        load_robot(g1_copy)
    message = str(info.value)
    assert "unknown frame 'left_foot_link'" in message
    assert f"{settings}:5" in message  # the line in [frames], not the weight
    assert "left_ankle_roll_link" in message  # lists the frames the URDF has


def _assert_settings_rejected(
    urdf: Path, settings_text: str, error: type[RetargetError], where: str
) -> None:
    """Loading ``urdf`` with ``settings_text`` as its ``retarget.toml`` raises ``error``, whose
    message starts with the settings file, ``:`` and ``where`` (a line number, maybe more)."""
    settings = urdf.parent / "retarget.toml"
    settings.write_text(settings_text, "utf-8")
    with pytest.raises(error, match=f"{settings}:{where}"):
        load_robot(urdf)


def test_settings_naming_a_missing_joint_name_the_settings_file(g1_copy: Path) -> None:
    _assert_settings_rejected(
        g1_copy, "[velocity_limits]\nleft_knee = 2.0\n", UnknownNameError, "2"
    )
    _assert_settings_rejected(g1_copy, "[locked_joints]\nwrist = 0.0\n", UnknownNameError, "2")
    _assert_settings_rejected(g1_copy, "[reference_pose]\n\nknee = 0.4\n", UnknownNameError, "3")


def test_operating_position_limits_narrow_the_urdf_ones(g1_copy: Path) -> None:
    settings = g1_copy.parent / "retarget.toml"
    knees = "left_knee_joint = [0.2, 2.0]\nright_knee_joint = [0.2, 2.0]\n"
    settings.write_text(f"[position_limits]\n{knees}", "utf-8")
    model = load_robot(g1_copy).model
    for knee in ("left_knee_joint", "right_knee_joint"):
        i = model.joint_index(knee)
        assert (model.limits.lower[i], model.limits.upper[i]) == (0.2, 2.0)
    _assert_settings_rejected(
        g1_copy,
        "[position_limits]\n\nleft_knee_joint = [-3.0, 2.0]\n",
        RobotModelError,
        "3: .*outside the URDF's range",
    )
    _assert_settings_rejected(
        g1_copy, "[position_limits]\nknee = [0.2, 2.0]\n", UnknownNameError, "2"
    )


def test_a_frame_offset_puts_the_task_on_a_point_of_its_frame(g1_copy: Path) -> None:
    """``[frame_offsets]`` adds a frame at that point of the body's frame (same orientation), and
    the body's task uses it; naming a body the robot has no frame for is an error."""
    settings = g1_copy.parent / "retarget.toml"
    plain = load_robot(g1_copy)
    settings.write_text("[frame_offsets]\nleft_hand = [0.05, -0.02, 0.1]\n", "utf-8")
    moved = load_robot(g1_copy)
    assert moved.frames["left_hand"] == "retarget_left_hand"
    R0, p0 = _pose(plain, "left_hand")
    # (in the same configuration: the reference found depends on where the hand point is)
    R1, p1 = _pose(moved, "left_hand", plain.reference_configuration)
    np.testing.assert_allclose(R1, R0, atol=1e-12)
    np.testing.assert_allclose(p1, p0 + R0 @ np.array([0.05, -0.02, 0.1]), atol=1e-12)
    assert body_dimensions(moved).arm_length != body_dimensions(plain).arm_length
    assert "rubber_hand + (0.05, -0.02, 0.1)" in describe_robot(g1_copy)
    settings.write_text("[frame_offsets]\nhead = [0.0, 0.0, 0.1]\n", "utf-8")
    with pytest.raises(RobotModelError, match="'head', which has no frame"):
        load_robot(g1_copy)


def test_h1_hand_tasks_act_on_its_forearm_ends(robots: dict[str, Robot]) -> None:
    """H1 has no hand link: its hand frames are points 0.26 m down the elbow links' forearms."""
    h1 = robots["h1"]
    model = h1.model
    model.update_placements(h1.reference_configuration)
    for side in ("left", "right"):
        hand = model.frame_pose(model.frame_id(h1.frames[f"{side}_hand"])).translation
        elbow = model.frame_pose(model.frame_id(f"{side}_elbow_link")).translation
        assert 0.25 < float(np.linalg.norm(hand - elbow)) < 0.27


def test_h1_knees_stay_bent(robots: dict[str, Robot]) -> None:
    # H1's URDF lets the knees bend back to -0.26 rad; its settings keep them bent 0.2 rad at least
    model = robots["h1"].model
    for knee in ("left_knee_joint", "right_knee_joint"):
        assert model.limits.lower[model.joint_index(knee)] == 0.2


def test_a_partial_settings_file_beside_a_urdf_is_completed(g1_copy: Path) -> None:
    settings = g1_copy.parent / "retarget.toml"
    settings.write_text(
        'name = "my_g1"\ncontrol_period = 0.002\n[velocity_limits]\nleft_knee_joint = 2.0\n'
        '[frames]\nleft_hand = "left_wrist_yaw_link"\n',
        "utf-8",
    )
    notes: list[str] = []
    robot = load_robot(g1_copy, velocity_scale=0.5, report=notes.append)
    assert robot.name == "my_g1"
    assert robot.settings.control_period == 0.002
    assert robot.frames["left_hand"] == "left_wrist_yaw_link"  # the file wins
    assert robot.frames["left_foot"] == "left_ankle_roll_link"  # detected
    assert robot.model.limits.velocity[robot.model.joint_index("left_knee_joint")] == 1.0
    assert any("detected" in n for n in notes)
    assert any("measured from visual geometry" in n for n in notes)


def test_list_and_describe(robots: dict[str, Robot]) -> None:
    listing = list_robots()
    assert "jvrc1 (default)" in listing
    assert "g1" in listing and "h1" in listing
    text = describe_robot("h1")
    assert "left_hand       left_elbow_link" in text
    assert "left_knee_joint" in text and "14.00" in text  # a joint with its velocity limit
    assert "sizes [m]: leg 0.784" in text


def test_every_loading_error_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "retarget.toml"
    bad.write_text("urdf = 3\n", "utf-8")
    for robot in ("nope", tmp_path / "x.urdf", bad):
        with pytest.raises(RetargetError) as info:
            load_robot(robot)
        assert "\n" not in str(info.value)
