"""Any humanoid URDF with no settings file (issue 19): one test per failure class, each on a small
URDF written by the test (``humanoid_urdf``) that reproduces it, and the training robots of
``../shared/data/robots`` as bare paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.body import FEET, HANDS, LEFT_FOOT, LEFT_HAND, RIGHT_FOOT, RIGHT_HAND
from retarget.mocap.motion import load_motion
from retarget.pipeline import RetargetResult, RunOptions, retarget_motion
from retarget.robot import Robot, body_dimensions, describe_robot, load_robot
from retarget.robot.geometry import ANKLE_HEIGHT_PER_LEG, FOOT_LENGTH_PER_LEG
from retarget.robot.reference import (
    ELBOW_BEND,
    ELBOW_STRAIGHT_MARGIN,
    KNEE_STRAIGHT_MARGIN,
)
from tests.robot.humanoid_urdf import humanoid_urdf
from tests.shared_data import SHARED_ROBOTS


def _load(tmp_path: Path, **features: bool) -> tuple[Robot, list[str]]:
    notes: list[str] = []
    robot = load_robot(humanoid_urdf(tmp_path / "tiny.urdf", **features), report=notes.append)
    return robot, notes


def _position(robot: Robot, body: str) -> np.ndarray:
    model = robot.model
    model.update_placements(robot.reference_configuration)
    return np.array(model.frame_pose(model.frame_id(robot.frames[body])).translation)


def test_the_plain_humanoid_is_detected_and_stands(tmp_path: Path) -> None:
    robot, _ = _load(tmp_path)
    assert robot.frames[LEFT_FOOT] == "l_foot" and robot.frames[RIGHT_FOOT] == "r_foot"
    assert robot.frames[LEFT_HAND] == "l_hand" and robot.frames[RIGHT_HAND] == "r_hand"
    assert robot.frames["left_hip"] == "l_hip_y"  # the three hip axes meet there
    assert _position(robot, LEFT_FOOT)[1] > 0.05 > -0.05 > _position(robot, RIGHT_FOOT)[1]


def test_an_unnamed_material_is_a_warning(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, unnamed_material=True)
    assert any("<material> without a name" in n for n in notes)
    assert robot.frames[LEFT_FOOT] == "l_foot"


def test_an_empty_texture_is_a_warning(tmp_path: Path) -> None:
    _, notes = _load(tmp_path, empty_texture=True)
    assert any("empty <texture>" in n for n in notes)


def test_a_sensor_with_a_parent_joint_is_a_warning(tmp_path: Path) -> None:
    """The structure check used to credit the sensor's <parent joint=...> to the last joint."""
    robot, notes = _load(tmp_path, sensor_with_parent_joint=True)
    assert any("top-level <sensor> with a <parent joint=...> (l_leg_ft)" in n for n in notes)
    assert "l_knee" in robot.model.joint_names


def test_a_floating_joint_from_a_world_link_is_the_free_flyer(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, world_floating_joint=True)
    assert any("'floating_base_joint' from link 'world' is the free flyer" in n for n in notes)
    assert "floating_base_joint" not in robot.model.joint_names
    assert robot.frames["pelvis"] == "base"
    assert robot.model.nq == 7 + len(robot.model.joint_names)


def test_a_continuous_body_joint_is_an_unbounded_revolute_one(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, continuous_wrist=True)
    i = robot.model.joint_index("l_wrist")
    assert robot.model.limits.lower[i] == pytest.approx(-2 * np.pi)
    assert robot.model.limits.upper[i] == pytest.approx(2 * np.pi)
    assert any("continuous joints l_wrist, r_wrist" in n for n in notes)


def test_a_continuous_joint_off_the_body_is_locked_with_a_note(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, continuous_lidar=True)
    assert "lidar_spin" not in robot.model.joint_names
    assert any(
        "locked the continuous joints off the body chains at 0: lidar_spin" in n for n in notes
    )


def test_fixed_joint_arms_make_a_legs_only_robot(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, fixed_arms=True)
    assert robot.hands == ()
    assert not any(hand in robot.frames for hand in HANDS)
    assert robot.frames[LEFT_FOOT] == "l_foot" and "pelvis" in robot.frames
    assert robot.frames["torso"] == "chest"  # legs, pelvis and torso are retargeted
    assert any("has no arms" in n for n in notes)
    assert body_dimensions(robot).arm_length == 0.0


def test_a_sole_frame_with_z_up_is_chosen_over_a_sensor_frame_with_z_down(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, sensor_frames_under_feet=True)
    assert robot.frames[LEFT_FOOT] == "l_sole" and robot.frames[RIGHT_FOOT] == "r_sole"
    assert any("not" in n and "l_ft (z down)" in n for n in notes)
    assert any("l_dh (z not up)" in n for n in notes)  # lower, but its z is horizontal
    # standing on it: the sole frame on the ground, the robot upright (head above the pelvis)
    assert _position(robot, LEFT_FOOT)[2] == pytest.approx(0.0, abs=1e-9)
    assert _position(robot, "head")[2] > _position(robot, "pelvis")[2] > 0.5


def test_a_foot_whose_frames_are_all_tilted_gets_a_level_frame(tmp_path: Path) -> None:
    """No frame on the foot has z up (AgiBot X1): the foot is a level frame on the foot link
    (z up, x forward), the sole under it as on the plain robot, the robot standing upright
    (it lay on its side: the foot frame's horizontal z taken as up)."""
    robot, notes = _load(tmp_path, sideways_foot_frames=True)
    (tmp_path / "plain").mkdir()
    plain, _ = _load(tmp_path / "plain")
    assert robot.frames[LEFT_FOOT] == "retarget_left_foot_level"
    assert any("l_foot: no frame on the foot has z up" in n for n in notes)
    for foot in FEET:
        np.testing.assert_allclose(robot.soles[foot].offset, plain.soles[foot].offset, atol=1e-9)
        assert robot.soles[foot].length == pytest.approx(plain.soles[foot].length)
    model = robot.model
    model.update_placements(robot.reference_configuration)
    foot = model.frame_pose(model.frame_id(robot.frames[LEFT_FOOT]))
    np.testing.assert_allclose(foot.rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(foot.rotation[:, 0], [1.0, 0.0, 0.0], atol=1e-6)
    assert _position(robot, "head")[2] > _position(robot, "pelvis")[2] > 0.7
    np.testing.assert_allclose(_position(robot, "pelvis"), _position(plain, "pelvis"), atol=1e-6)


def test_a_foot_without_geometry_gets_its_sole_from_the_frames_below_it(tmp_path: Path) -> None:
    """Meshes missing: the sole is not assumed at the ankle but at the toe and heel frames."""
    robot, notes = _load(tmp_path, feet_without_geometry=True)
    assert robot.frames[LEFT_FOOT] == "l_foot"  # the toe and heel are not under the ankle
    sole = robot.soles[LEFT_FOOT]
    np.testing.assert_allclose(sole.offset, [0.03, 0.0, -0.05], atol=1e-9)
    assert sole.length == pytest.approx(0.2)
    assert any("the frames fixed below the foot (l_heel, l_toe)" in n for n in notes)
    assert _position(robot, LEFT_FOOT)[2] == pytest.approx(0.05, abs=1e-9)


def test_missing_meshes_give_the_soles_of_the_feet_inertia(tmp_path: Path) -> None:
    """Meshes missing, nothing under the ankle: the sole is the bottom of the foot's equivalent
    box (its uniform inertia: exactly the 0.2 x 0.1 m box 0.05 m below), not the ankle frame."""
    robot, notes = _load(tmp_path, meshes_missing=True)
    assert robot.frames[LEFT_FOOT] == "l_foot" and robot.frames[LEFT_HAND] == "l_hand"
    for foot in FEET:
        sole = robot.soles[foot]
        np.testing.assert_allclose(sole.offset, [0.03, 0.0, -0.05], atol=1e-9)
        assert sole.length == pytest.approx(0.2) and sole.width == pytest.approx(0.1)
    assert any("measured from the inertia of l_foot" in n for n in notes)
    model = robot.model
    model.update_placements(robot.reference_configuration)
    pose = model.frame_pose(model.frame_id(robot.frames[LEFT_FOOT]))
    corners = np.array([pose.act(c) for c in robot.soles[LEFT_FOOT].corners()])
    np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-9)  # the real sole on the ground
    assert _position(robot, LEFT_FOOT)[2] == pytest.approx(0.05, abs=1e-9)


def test_a_sole_frame_without_geometry_is_the_sole(tmp_path: Path) -> None:
    """A massless sole frame (z up) fixed below the ankle, the foot without geometry, a
    force-sensor frame with z down below it (iCub): the sole is at the sole frame, sized from
    the leg."""
    robot, notes = _load(tmp_path, sole_frames_only=True)
    assert robot.frames[LEFT_FOOT] == "l_sole" and robot.frames[RIGHT_FOOT] == "r_sole"
    sole = robot.soles[LEFT_FOOT]
    np.testing.assert_allclose(sole.offset, 0.0, atol=1e-12)
    leg = 0.8 + 0.05  # hip (yaw, roll, pitch at one point) to the sole frame, neutral pose
    assert sole.length == pytest.approx(FOOT_LENGTH_PER_LEG * leg, rel=0.02)
    assert any("the foot frame itself (a massless frame 0.050 m below" in n for n in notes)
    assert _position(robot, LEFT_FOOT)[2] == pytest.approx(0.0, abs=1e-9)


def test_bare_feet_get_a_sole_from_the_leg_length(tmp_path: Path) -> None:
    """Nothing but kinematics under the ankle: the sole is put ``ANKLE_HEIGHT_PER_LEG`` of the
    leg below it (not at the ankle frame) and the note says it is a guess from the leg."""
    robot, notes = _load(tmp_path, bare_feet=True)
    sole = robot.soles[LEFT_FOOT]
    assert sole.offset[2] == pytest.approx(-ANKLE_HEIGHT_PER_LEG * 0.8, rel=1e-6)
    assert any("the leg length (0.800 m) alone" in n for n in notes)
    assert _position(robot, LEFT_FOOT)[2] > 0.04  # the ankle above the ground


def test_shoulders_on_the_midplane_are_arms_and_the_fingers_are_not(tmp_path: Path) -> None:
    """Both shoulder joints at y = 0 (inside the chest) and free finger chains on the hands: the
    arms are the long chains from the midplane, not the mirror pairs of fingers."""
    robot, _ = _load(tmp_path, shoulders_on_midplane=True)
    assert robot.frames[LEFT_HAND] == "l_hand" and robot.frames[RIGHT_HAND] == "r_hand"
    assert robot.frames["left_shoulder"] == "l_shoulder_p"
    assert _position(robot, LEFT_HAND)[1] > 0.1 > -0.1 > _position(robot, RIGHT_HAND)[1]
    assert body_dimensions(robot).arm_length > 0.4


def test_a_root_facing_minus_x_faces_plus_x_with_left_on_plus_y(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, facing_minus_x=True)
    assert any("forward (-1.00, +0.00, +0.00)" in n for n in notes)
    assert robot.frames[LEFT_FOOT] == "l_foot" and robot.frames[LEFT_HAND] == "l_hand"
    for side, sign in ((LEFT_FOOT, 1.0), (RIGHT_FOOT, -1.0), (LEFT_HAND, 1.0)):
        assert sign * _position(robot, side)[1] > 0.05
    # the toes (the sole's centre, 3 cm ahead of the ankle) point to +x
    model = robot.model
    foot = model.frame_pose(model.frame_id(robot.frames[LEFT_FOOT]))
    assert foot.act(robot.soles[LEFT_FOOT].offset)[0] > foot.translation[0] + 0.02


def test_a_hand_link_whose_origin_is_the_elbow_gets_its_hand_point(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, hand_link_at_elbow=True)
    assert robot.frames[LEFT_HAND] == "retarget_left_hand"
    assert any("its origin is an elbow" in n for n in notes)
    model = robot.model
    model.update_placements(robot.reference_configuration)
    hand = _position(robot, LEFT_HAND)
    elbow = np.array(model.frame_pose(model.frame_id("l_hand")).translation)
    assert float(np.linalg.norm(hand - elbow)) == pytest.approx(0.33, abs=0.01)


def test_a_hand_link_at_the_elbow_without_meshes_gets_its_hand_point_from_its_inertia(
    tmp_path: Path,
) -> None:
    robot, notes = _load(tmp_path, hand_link_at_elbow=True, meshes_missing=True)
    assert robot.frames[LEFT_HAND] == "retarget_left_hand"
    assert any("its inertia's equivalent box reaches" in n for n in notes)
    model = robot.model
    model.update_placements(robot.reference_configuration)
    hand = _position(robot, LEFT_HAND)
    elbow = np.array(model.frame_pose(model.frame_id("l_hand")).translation)
    assert float(np.linalg.norm(hand - elbow)) == pytest.approx(0.33, abs=0.01)


def test_a_placeholder_hand_inertia_puts_no_hand_point_metres_away(tmp_path: Path) -> None:
    """A hand whose inertia is a placeholder (an equivalent box 3.9 m long, Gepetto's simple
    humanoid): no hand geometry, the hand frame's origin (at the wrist) is the hand (the hand
    point was put 1.9 m off, the left and right hands on the same side)."""
    robot, notes = _load(tmp_path, meshes_missing=True, placeholder_hand_inertia=True)
    assert robot.frames[LEFT_HAND] == "l_hand" and robot.frames[RIGHT_HAND] == "r_hand"
    assert any("no hand's (the frame origin is the hand)" in n for n in notes)
    left, right = _position(robot, LEFT_HAND), _position(robot, RIGHT_HAND)
    assert left[1] > 0.15 and right[1] < -0.15


def test_drive_gears_and_a_knee_linkage_beside_the_limbs_leave_them_whole(
    tmp_path: Path,
) -> None:
    """Drive gears (leaf joints 0.03 m beside a shoulder joint) and a knee linkage on the thigh
    (ToddlerBot): the arms and legs are found whole, as on the plain robot (the arm chains were
    cut at the gears, "cannot tell the hands"; the legs at the linkage)."""
    robot, _ = _load(tmp_path, linkage_branches=True)
    (tmp_path / "plain").mkdir()
    plain, _ = _load(tmp_path / "plain")
    assert robot.frames == plain.frames
    assert body_dimensions(robot).leg_length == pytest.approx(body_dimensions(plain).leg_length)
    assert body_dimensions(robot).arm_length == pytest.approx(body_dimensions(plain).arm_length)


def test_a_free_thumb_joint_is_not_part_of_the_arm(tmp_path: Path) -> None:
    robot, notes = _load(tmp_path, free_thumb=True)
    assert robot.frames[LEFT_HAND] == "l_hand" and robot.frames[RIGHT_HAND] == "r_hand"
    assert "l_thumb_yaw" in robot.model.joint_names  # still a joint, just not the arm's end
    assert any("where the fingers hang" in n for n in notes)


def test_a_fingertip_named_gripper_is_not_the_hand(tmp_path: Path) -> None:
    """A fingertip fixed to the hand by a joint with a ``<mimic>`` (TALOS reduced): a finger, not
    the hand, although it is a leaf named like one (the hand was put on it)."""
    robot, notes = _load(tmp_path, mimic_gripper=True)
    assert robot.frames[LEFT_HAND] == "l_hand" and robot.frames[RIGHT_HAND] == "r_hand"
    assert any("l_gripper_joint" in n and "locked" in n for n in notes)


def test_bent_elbows_at_zero_give_a_reference_with_the_arms_down(tmp_path: Path) -> None:
    bent, notes = _load(tmp_path, bent_elbows=True)
    assert any("left arm: not natural" in n for n in notes)
    model = bent.model
    elbow = bent.reference_configuration[model.joint_q_index[model.joint_index("l_elbow")]]
    # straight at pi/2, bent ELBOW_BEND the way that takes the hand forwards (as the shipped
    # robots' reference arms)
    assert elbow == pytest.approx(np.pi / 2 - ELBOW_BEND, abs=0.1)
    hand = _position(bent, LEFT_HAND)  # (placements at the reference)
    assert hand[0] > np.array(model.frame_pose(model.frame_id("l_elbow")).translation)[0] + 0.05
    shoulder = np.array(model.frame_pose(model.frame_id("l_shoulder_p")).translation)
    reach = hand - shoulder
    # down: 6 deg outwards, the bent forearm 9 deg forwards
    assert np.degrees(np.arccos(-reach[2] / np.linalg.norm(reach))) < 12.0
    # the arm measured as long as on the same robot built straight (0.5 m to the hand frame)
    straight = load_robot(humanoid_urdf(tmp_path / "straight.urdf"))
    assert body_dimensions(bent).arm_length == pytest.approx(
        body_dimensions(straight).arm_length, abs=0.01
    )
    np.testing.assert_array_less(np.abs(bent.reference_configuration[7:]), np.pi)


def test_a_reference_holds_no_arm_joint_at_a_stop(tmp_path: Path) -> None:
    """Elbows straight at their stop in the neutral pose (iCub): the reference bends them into
    their range (``STOP_MARGIN``, then ``ELBOW_BEND`` from straight: else the posture task holds
    them at the stop, against the hand task); the arms still hang down, and the elbows stay
    ``ELBOW_STRAIGHT_MARGIN`` bent while retargeting (at a straight elbow the upper arm's twist
    drifts: bare iCub's shoulder yaw spun to its stop on CMU 01_01)."""
    robot, notes = _load(tmp_path, straight_elbow_stop=True)
    model = robot.model
    for side in ("l", "r"):
        i = model.joint_index(f"{side}_elbow")
        elbow = robot.reference_configuration[model.joint_q_index[i]]
        assert elbow == pytest.approx(ELBOW_BEND, abs=0.02)
        assert model.limits.lower[i] == pytest.approx(ELBOW_STRAIGHT_MARGIN, abs=0.02)
        assert model.limits.upper[i] == pytest.approx(2.0)
    assert any("left arm: joints at a stop moved" in n and "l_elbow +0.20" in n for n in notes)
    assert any("elbows kept bent off straight" in n for n in notes)
    hand = _position(robot, LEFT_HAND)
    shoulder = np.array(model.frame_pose(model.frame_id("l_shoulder_p")).translation)
    reach = hand - shoulder
    assert np.degrees(np.arccos(-reach[2] / np.linalg.norm(reach))) < 10.0
    (tmp_path / "plain").mkdir()
    _, plain_notes = _load(tmp_path / "plain")
    assert not any("joints at a stop" in n for n in plain_notes)  # 0.2 rad from its stop: kept


def test_a_free_upper_arm_twist_gives_a_reference_whose_elbows_bend_forwards(
    tmp_path: Path,
) -> None:
    """Elbows bent 90 deg at zero, an upper-arm twist joint and elbows that bend past straight
    (H1-2): pulled straight down the arm left the twist free, and the reference came out twisted
    (2.2 rad here, 141 deg on H1-2) with the forearm bending backwards; now the elbow is put
    below the shoulder, the forearm ``ELBOW_BEND`` forwards and the elbow's axis across the
    body, and the elbow keeps ``ELBOW_STRAIGHT_MARGIN`` short of straight on that side."""
    robot, notes = _load(tmp_path, bent_elbows=True, twisting_upper_arm=True)
    model = robot.model
    q = robot.reference_configuration
    for side in ("l", "r"):
        twist = q[model.joint_q_index[model.joint_index(f"{side}_shoulder_yaw")]]
        assert abs(twist) < 0.1
        i = model.joint_index(f"{side}_elbow")
        assert q[model.joint_q_index[i]] == pytest.approx(np.pi / 2 - ELBOW_BEND, abs=0.05)
        assert model.limits.upper[i] == pytest.approx(np.pi / 2 - ELBOW_STRAIGHT_MARGIN, abs=0.03)
        assert model.limits.lower[i] == pytest.approx(-0.2)
    hand = _position(robot, LEFT_HAND)  # (placements at the reference)
    elbow = np.array(model.frame_pose(model.frame_id("l_forearm")).translation)
    assert hand[0] - elbow[0] > 0.05  # the forearm bends forwards
    assert abs(hand[1] - elbow[1]) < 0.05  # not sideways
    assert any(
        "elbows kept bent off straight" in n and "l_elbow [-0.20, +1.37]" in n for n in notes
    )


def test_the_knees_the_reference_bends_stay_bent_off_straight(tmp_path: Path) -> None:
    """The plain humanoid's knees ([0, 2.2] rad, straight at 0) bent in the reference are kept
    ``KNEE_STRAIGHT_MARGIN`` off straight while retargeting (a straight knee is a singularity)."""
    robot, notes = _load(tmp_path)
    model = robot.model
    for side in ("l", "r"):
        i = model.joint_index(f"{side}_knee")
        assert model.limits.lower[i] == pytest.approx(KNEE_STRAIGHT_MARGIN)
        assert model.limits.upper[i] == pytest.approx(2.2)
        assert robot.reference_configuration[model.joint_q_index[i]] > KNEE_STRAIGHT_MARGIN
    assert any("knees kept bent off straight" in n and "l_knee [+0.20, +2.20]" in n for n in notes)


def test_knees_that_bend_towards_their_lower_stop_fold_the_leg(tmp_path: Path) -> None:
    """A leg whose knee axis points the other way (range [-2.2, 0] rad, as iCub's and ergoCub's)
    folds as short as the plain one: measured at the upper stop it came out longer folded than
    straight, and every swing foot was pushed out to a straight leg."""
    for name in ("plain", "reversed"):
        (tmp_path / name).mkdir()
    plain = body_dimensions(_load(tmp_path / "plain")[0])
    reversed_knees = body_dimensions(_load(tmp_path / "reversed", reversed_knees=True)[0])
    assert plain.folded_leg_length is not None and reversed_knees.folded_leg_length is not None
    assert reversed_knees.leg_length == pytest.approx(plain.leg_length, abs=1e-6)
    assert reversed_knees.folded_leg_length == pytest.approx(plain.folded_leg_length, abs=1e-6)
    assert reversed_knees.folded_leg_length < 0.6 * reversed_knees.leg_length


def test_y_up_collada_meshes_are_turned_z_up_for_the_soles_and_the_collision_model(
    tmp_path: Path,
) -> None:
    """A COLLADA mesh that declares ``Y_UP`` (iCub's) is turned z-up by the sole measure and by
    the self-collision geometry alike: read in the file's own axes, iCub's foot, thigh and
    pelvis capsules lay sideways and forwards (thighs horizontal, a foot across the other's
    ankle), the dampers held its legs and arms (LAFAN1 pose 18 deg, 37 % unlike; without
    dampers 9.6 deg)."""
    from retarget.quality.collision_model import collision_model

    robot, _ = _load(tmp_path, y_up_meshes=True)
    assert robot.soles[LEFT_FOOT].length == pytest.approx(0.2, abs=1e-6)
    assert robot.soles[LEFT_FOOT].width == pytest.approx(0.1, abs=1e-6)
    foot = collision_model(robot).links["l_foot"]
    assert foot.source == "collision"
    points = np.vstack([shape.points() for shape in foot.shapes])
    np.testing.assert_allclose(np.ptp(points, axis=0), [0.2, 0.1, 0.02], atol=1e-6)


def test_inspect_shows_each_choice_and_why(tmp_path: Path) -> None:
    path = humanoid_urdf(tmp_path / "tiny.urdf", sensor_frames_under_feet=True, bent_elbows=True)
    text = describe_robot(path)
    for words in ("forward", "z up", "the leg hangs below", "reference pose: left arm"):
        assert words in text


ROBOT_URDFS = {
    "unitree_h1_2": "h1_2_description/h1_2.urdf",
    "unitree_g1_23": "g1_description/g1_23dof.urdf",
    "booster_t1": "T1/T1_serial.urdf",
    "hightorque_hi": "hightorque_hi/hi_25dof.urdf",
    "icub": "example-robot-data/robots/icub_description/robots/icub.urdf",
}


@pytest.mark.skipif(not SHARED_ROBOTS.is_dir(), reason="../shared/data/robots is absent")
@pytest.mark.parametrize("name", sorted(ROBOT_URDFS))
def test_every_training_robot_loads_as_a_bare_urdf_and_stands(name: str) -> None:
    robot = load_robot(SHARED_ROBOTS / name / ROBOT_URDFS[name])
    dims = body_dimensions(robot)
    assert set(robot.hands) == set(HANDS)
    left, right = (_position(robot, foot) for foot in FEET)
    assert left[1] > right[1] + 0.05  # left on +y
    for foot in FEET:  # soles flat on the ground
        model = robot.model
        pose = model.frame_pose(model.frame_id(robot.frames[foot]))
        corners = np.array([pose.act(c) for c in robot.soles[foot].corners()])
        np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-5)  # iCub's rpy: 1e-6 digits
    assert _position(robot, "pelvis")[2] > 0.4
    # the two arms' reference poses are mirror images (the right arm solved from the mirror
    # images of the left's starts: H1-2's hands were 45 mm apart in y, 57 mm in x before)
    mirrored = _position(robot, RIGHT_HAND) * np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(_position(robot, LEFT_HAND), mirrored, atol=0.002)
    # arms down in the reference, measured there: hands well below the shoulders, each arm at
    # least as long as in the neutral pose where that bends the elbows (G1-23: 0.233 m there,
    # 0.296 found) and not much shorter where it stretches them sideways (T1: 0.491, 0.439 down)
    for hand, shoulder in ((LEFT_HAND, "left_shoulder"), (RIGHT_HAND, "right_shoulder")):
        drop = _position(robot, shoulder)[2] - _position(robot, hand)[2]
        assert drop > 0.75 * dims.arm_length
    model = robot.model
    model.update_placements(model.neutral_configuration())
    neutral = np.linalg.norm(
        np.array(model.frame_pose(model.frame_id(robot.frames[LEFT_HAND])).translation)
        - model.frame_pose(model.frame_id(robot.frames["left_shoulder"])).translation
    )
    assert dims.arm_length >= 0.85 * neutral


@pytest.mark.skipif(not SHARED_ROBOTS.is_dir(), reason="../shared/data/robots is absent")
def test_the_training_robots_hard_choices() -> None:
    icub = load_robot(SHARED_ROBOTS / "icub" / ROBOT_URDFS["icub"])
    assert icub.frames[LEFT_FOOT] == "l_sole" and icub.frames[RIGHT_FOOT] == "r_sole"
    # its COLLADA meshes are Y_UP: turned z-up, the foot is long forward (0.153 x 0.057 m)
    sole = icub.soles[LEFT_FOOT]
    assert sole.length == pytest.approx(0.153, abs=0.005)
    assert sole.width == pytest.approx(0.057, abs=0.005)
    h1_2 = load_robot(SHARED_ROBOTS / "unitree_h1_2" / ROBOT_URDFS["unitree_h1_2"])
    assert h1_2.frames[LEFT_HAND] == "L_hand_base_link"
    t1 = load_robot(SHARED_ROBOTS / "booster_t1" / ROBOT_URDFS["booster_t1"])
    model = t1.model
    hand = model.model.frames[model.frame_id(t1.frames[LEFT_HAND])]
    assert model.model.frames[hand.parentFrame].name == "left_hand_link"
    assert float(np.linalg.norm(hand.placement.translation)) > 0.2  # at the hand, not the elbow


WALK = (
    Path(__file__).resolve().parents[2]
    / "data/bandai_namco/dataset-2/dataset-2_walk_normal_001.bvh"
)


def _walk(robot: Robot, path: Path) -> RetargetResult:
    return retarget_motion(load_motion(WALK), robot, RunOptions(robot=str(path)))


def test_a_legs_only_robot_and_a_robot_facing_minus_x_walk_like_the_plain_one(
    tmp_path: Path,
) -> None:
    """Retargeted end to end (a Bandai walk): the legs-only robot has no hand tasks and its pose
    is measured on its legs (it was not measured: "a robot without arms"); the robot
    whose root faces -x walks the same path as the plain one (its pelvis within 1 cm); all meet
    the bars of issue 19."""
    runs = {}
    for name, features in (
        ("plain", {}),
        ("legs_only", {"fixed_arms": True}),
        ("minus_x", {"facing_minus_x": True}),
        ("sole_frames", {"sensor_frames_under_feet": True}),
    ):
        path = humanoid_urdf(tmp_path / f"{name}.urdf", **features)
        runs[name] = _walk(load_robot(path), path)
    for result in runs.values():
        quality = result.report["quality"]
        assert result.report["level1_fallback_steps"] == 0
        assert quality["position_violations"] == 0 and quality["velocity_violations"] == 0
        assert quality["ground_penetration"] <= 0.005
    assert not any("hand" in task for task in runs["legs_only"].trajectory.task_errors)
    legs_pose = runs["legs_only"].report["pose"]  # compared on what it has: thighs and shins
    assert set(legs_pose["segments"]) == {
        f"{side}_{limb}" for side in ("left", "right") for limb in ("thigh", "shin")
    }
    assert 0.0 < legs_pose["mean_deg"] < 15.0 and legs_pose["unlike_share"] <= 0.1
    assert runs["plain"].report["pose"]["mean_deg"] > 0.0
    assert any("hand" in task for task in runs["plain"].trajectory.task_errors)
    plain, turned = runs["plain"].trajectory, runs["minus_x"].trajectory
    # the base is the root link, at the pelvis on both: the same path walked (each point of one
    # within 1 cm of the other's path; the rows differ by a few where the solver slowed down)
    travel = plain.base_positions[-1, :2] - plain.base_positions[0, :2]
    assert float(np.linalg.norm(travel)) > 0.5
    a, b = plain.base_positions[::10, :2], turned.base_positions[::10, :2]
    nearest = np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2), axis=1)
    assert float(nearest.max()) < 0.01
    np.testing.assert_allclose(
        turned.base_positions[-1, :2], plain.base_positions[-1, :2], atol=0.01
    )
