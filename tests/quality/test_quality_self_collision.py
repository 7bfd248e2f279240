"""Self-collision on known answers (two boxes driven into each other) and on real robots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from quality_cases import PERIOD, WALK, trajectory_of

from retarget.errors import ConfigurationError
from retarget.ik.model import KinematicModel
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.quality.collision_model import collision_model
from retarget.quality.self_collision import measure_self_collision
from retarget.robot import Robot, RobotSettings, load_robot

BOXES_URDF = """<?xml version="1.0"?>
<robot name="boxes">
  <link name="base"/>
  <link name="link_a">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="link_b">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <joint name="slide_a" type="prismatic">
    <parent link="base"/><child link="link_a"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="slide_b" type="prismatic">
    <parent link="base"/><child link="link_b"/><origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="1" velocity="1"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def boxes(tmp_path_factory: pytest.TempPathFactory) -> Robot:
    """Two 10 cm cubes on parallel slides, 10 cm apart at zero (fixed base)."""
    path = Path(tmp_path_factory.mktemp("boxes")) / "boxes.urdf"
    path.write_text(BOXES_URDF, encoding="utf-8")
    model = KinematicModel.from_urdf(path, floating_base=False)
    settings = RobotSettings(name="boxes", urdf=path, frames={}, soles={})
    return Robot("boxes", settings, model, path, {}, np.zeros(model.nq))


def test_two_boxes_10_mm_into_each_other(boxes: Robot) -> None:
    model = collision_model(boxes)
    assert model.pairs == (("link_a", "link_b"),)
    assert model.links["link_a"].source == "collision"
    # link_a slides towards link_b: they touch at 100 mm, 10.3 mm inside at 110.3 mm
    slide = np.linspace(0.0, 0.1103, 200)  # never exactly touching
    q = np.zeros((slide.size, 2))
    q[:, model_index(boxes, "slide_a")] = slide
    measure = measure_self_collision(boxes, None, trajectory_of(boxes, q))
    assert measure.deepest == pytest.approx(slide[-1] - 0.1, abs=1e-9)
    assert measure.deepest * 1e3 == pytest.approx(10.3, abs=1e-6)
    inside = slide > 0.1
    np.testing.assert_array_equal(measure.contact_rows, inside)
    pair = measure.pairs[("link_a", "link_b")]
    assert pair.convex_depth == pytest.approx(pair.deepest, abs=1e-12)  # boxes: convex
    assert pair.rows_in_contact == int(inside.sum())
    assert pair.first_time == pytest.approx(np.argmax(inside) * PERIOD)
    assert measure.contact_share == pytest.approx(inside.mean())
    json.dumps(measure.to_report())
    assert "10 mm" in measure.summary() or "11 mm" in measure.summary()


def test_every_other_row(boxes: Robot) -> None:
    slide = np.linspace(0.0, 0.1103, 200)
    q = np.zeros((slide.size, 2))
    q[:, model_index(boxes, "slide_a")] = slide
    trajectory = trajectory_of(boxes, q)
    measure = measure_self_collision(boxes, None, trajectory, row_stride=2)
    assert measure.sample_count == 100
    np.testing.assert_array_equal(measure.contact_rows, slide[::2] > 0.1)
    with pytest.raises(ConfigurationError, match="row_stride"):
        measure_self_collision(boxes, None, trajectory, row_stride=0)


def test_boxes_apart_are_measured_at_few_rows(boxes: Robot) -> None:
    q = np.zeros((500, 2))
    q[:, model_index(boxes, "slide_b")] = np.linspace(0.0, 0.05, 500)  # moving away
    measure = measure_self_collision(boxes, None, trajectory_of(boxes, q))
    assert not measure.contact_rows.any()
    assert measure.summary().startswith("Self-collision: none")
    assert measure.measured_distances == 0  # bounding spheres never within reach


def model_index(robot: Robot, joint: str) -> int:
    return robot.model.joint_names.index(joint)


@pytest.mark.parametrize("name", ["jvrc1", "g1", "h1"])
def test_shipped_robots_have_geometry_and_pairs(name: str) -> None:
    robot = load_robot(name)
    model = collision_model(robot)
    assert len(model.links) >= 20
    assert len(model.pairs) >= 50
    assert model.excluded["adjacent"] and model.excluded["never in contact"]
    kept = set(model.pairs)
    assert not kept & {p for pairs in model.excluded.values() for p in pairs}
    # the feet can meet (legs crossing): their links' pair is checked
    pm = robot.model.model

    def foot_links(foot: str) -> set[str]:
        joint = pm.frames[robot.model.frame_id(robot.frames[foot])].parentJoint
        return {name for name, g in model.links.items() if g.joint == joint}

    feet = {
        tuple(sorted((a, b))) for a in foot_links("left_foot") for b in foot_links("right_foot")
    }
    assert feet and feet <= kept


def test_h1_torso_is_its_visual_hull() -> None:
    """H1's collision box (8 x 16 x 10 cm) covers little of its torso: the visual hull is used."""
    model = collision_model(load_robot("h1"))
    torso = model.links["torso_link"]
    assert torso.source == "visual" and torso.coverage < 0.5


def test_self_collision_of_a_real_walk() -> None:
    robot = load_robot("jvrc1")
    motion = load_motion(WALK, end=90)
    result = retarget_motion(motion, robot, RunOptions(robot="jvrc1"))
    measure = measure_self_collision(robot, motion, result.trajectory)
    assert measure.sample_count == result.trajectory.sample_count
    assert 0.0 <= measure.contact_share <= 1.0
    assert measure.measured_distances < measure.sample_count * measure.pairs_checked / 5
    report = measure.to_report()
    json.dumps(report)
    assert report["pairs_checked"] == measure.pairs_checked


def test_settings_add_and_drop_pairs(tmp_path: Path) -> None:
    """``[self_collision]`` in a robot's settings adds a pair the sampling left out, drops another."""
    from retarget.robot.settings import parse_settings

    source = load_robot("jvrc1").settings.source
    assert source is not None
    automatic = collision_model(load_robot("jvrc1"))
    never = automatic.excluded["never in contact"][0]
    dropped = automatic.pairs[0]
    text = source.read_text(encoding="utf-8").replace('urdf = "', f'urdf = "{source.parent}/', 1)
    text += (
        f'\n[self_collision]\nadd = [["{never[1]}", "{never[0]}"]]\n'
        f'drop = [["{dropped[0]}", "{dropped[1]}"]]\n'
    )
    path = tmp_path / "retarget.toml"
    path.write_text(text, encoding="utf-8")
    settings = parse_settings(path)
    assert settings.self_collision_add == ((never[1], never[0]),)
    robot = load_robot("jvrc1")
    robot.settings = settings
    model = collision_model(robot)
    assert never in model.pairs and dropped not in model.pairs
    assert model.excluded["dropped by the settings"] == (dropped,)
    assert len(model.pairs) == len(automatic.pairs)


def test_settings_reject_a_bad_pair(tmp_path: Path) -> None:
    from retarget.errors import RobotModelError
    from retarget.robot.settings import parse_settings

    path = tmp_path / "retarget.toml"
    path.write_text('urdf = "robot.urdf"\n[self_collision]\nadd = [["only_one"]]\n', "utf-8")
    with pytest.raises(RobotModelError, match=r"\[name, name\] pairs"):
        parse_settings(path)


def test_reference_poses_free_of_contact() -> None:
    """Issue 17: H1's reference pose put a forearm 44 mm into a thigh, G1's the hands into the
    hips (found with the arms hanging at shoulder roll 0); their arms now stand 0.2 rad out and
    every shipped robot's reference pose is free of contact on the exact meshes."""
    for name in ("h1", "g1", "jvrc1"):
        robot = load_robot(name)
        still = trajectory_of(robot, np.tile(robot.reference_configuration, (3, 1)))
        measure = measure_self_collision(robot, None, still)
        assert not measure.contact_rows.any(), (name, sorted(measure.pairs))
    h1 = load_robot("h1")
    q = h1.reference_configuration.copy()
    for joint in ("left_shoulder_roll_joint", "right_shoulder_roll_joint"):
        q[h1.model.joint_q_index[h1.model.joint_index(joint)]] = 0.0
    measure = measure_self_collision(h1, None, trajectory_of(h1, np.tile(q, (3, 1))))
    pair = measure.pairs[("left_elbow_link", "left_hip_pitch_link")]
    # 44 mm of the convex hulls, as issue 17 measured; less on the meshes (the hulls fill hollows)
    assert pair.convex_depth * 1e3 == pytest.approx(44.0, abs=1.0)
    assert 0.0 < pair.deepest < pair.convex_depth


def test_mesh_depth_of_two_box_meshes(tmp_path: Path) -> None:
    """Two cube meshes (STL) 10 mm into each other: 10 mm on the meshes as on their hulls."""
    import trimesh

    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "cube.stl")
    urdf = BOXES_URDF.replace('<box size="0.1 0.1 0.1"/>', '<mesh filename="cube.stl"/>')
    path = tmp_path / "meshes.urdf"
    path.write_text(urdf, encoding="utf-8")
    model = KinematicModel.from_urdf(path, floating_base=False)
    settings = RobotSettings(name="meshes", urdf=path, frames={}, soles={})
    robot = Robot("meshes", settings, model, path, {}, np.zeros(model.nq))
    q = np.zeros((3, 2))
    q[:, model_index(robot, "slide_a")] = [0.0, 0.105, 0.11]
    measure = measure_self_collision(robot, None, trajectory_of(robot, q))
    np.testing.assert_array_equal(measure.contact_rows, [False, True, True])
    assert measure.deepest == pytest.approx(0.010, abs=1e-6)  # STL: float32 vertices
    assert measure.pairs[("link_a", "link_b")].deepest_time == pytest.approx(2 * PERIOD)
