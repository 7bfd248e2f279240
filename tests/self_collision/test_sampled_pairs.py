"""Capsule pairs of few joints bounded by where their exact shapes meet, and capsules kept apart
per where the URDF's meshes resolve."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from retarget.capsules import (
    checked_pairs,
    contact_clearances,
    relative_joints,
    robot_capsules,
    segment_distances,
)
from retarget.ik.model import KinematicModel
from retarget.quality.collision_model import collision_model, exact_distance, link_poses
from retarget.robot import Robot, RobotSettings, load_robot

ROOT = Path(__file__).resolve().parents[2]

#: An arm folding at a two-axis joint: two 30 x 2 x 2 cm bars whose ends stand 2 cm either side of
#: the joint (4 cm apart straight). Their capsules (radius 14 mm) overlap from about 100 deg of
#: fold; the bars meet much later.
FOLDING_URDF = """<?xml version="1.0"?>
<robot name="folding">
  <link name="base"/>
  <link name="upper">
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.02 0.02"/></geometry></collision>
  </link>
  <link name="knuckle"/>
  <link name="fore">
    <collision><origin xyz="0.17 0 0"/><geometry><box size="0.3 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="yaw" type="revolute">
    <parent link="upper"/><child link="knuckle"/><origin xyz="0.32 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.4" upper="0.4" effort="1" velocity="1"/>
  </joint>
  <joint name="fold" type="revolute">
    <parent link="knuckle"/><child link="fore"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="1" velocity="1"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module")
def folding(tmp_path_factory: pytest.TempPathFactory) -> Robot:
    path = Path(tmp_path_factory.mktemp("folding")) / "folding.urdf"
    path.write_text(FOLDING_URDF, encoding="utf-8")
    model = KinematicModel.from_urdf(path, floating_base=False)
    settings = RobotSettings(name="folding", urdf=path, frames={}, soles={})
    return Robot("folding", settings, model, path, {}, np.zeros(model.nq))


def _sweep(robot: Robot, fold: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(capsule clearance, exact distance) [m] of the bars over ``fold`` [rad], yaw 0."""
    names = list(robot.model.joint_names)
    theta = np.zeros((fold.size, len(names)))
    theta[:, names.index("fold")] = fold
    k = fold.size
    poses = link_poses(
        robot, ["upper", "fore"], np.zeros((k, 3)), np.tile([0.0, 0, 0, 1], (k, 1)), theta
    )
    capsules = robot_capsules(robot).capsules
    ends = {
        n: np.einsum("kij,nj->kni", poses[n].rotations, capsules[n].segment)
        + poses[n].positions[:, None]
        for n in ("upper", "fore")
    }
    radii = capsules["upper"].radius + capsules["fore"].radius
    clearance = segment_distances(ends["upper"], ends["fore"]) - radii
    links = collision_model(robot).links
    exact = np.array(
        [
            exact_distance(
                links["upper"],
                (poses["upper"].rotations[i], poses["upper"].positions[i]),
                links["fore"],
                (poses["fore"].rotations[i], poses["fore"].positions[i]),
            )
            for i in range(k)
        ]
    )
    return clearance, exact


def test_a_two_joint_pair_keeps_its_capsules_apart_only_where_the_bars_would_meet(
    folding: Robot,
) -> None:
    pair = ("fore", "upper")
    assert len(relative_joints(folding, *pair)) == 2
    fitted = robot_capsules(folding)
    assert pair in fitted.pairs
    at_contact = fitted.contact_clearances[pair]
    assert at_contact is not None and at_contact < -0.005  # capsules overlap where bars touch
    checked = checked_pairs(folding, fitted)
    d_s = folding.settings.self_collision_security
    floor = float(checked.floors[checked.pairs.index(pair)])
    assert floor == pytest.approx(at_contact + d_s)
    clearance, exact = _sweep(folding, np.linspace(0.0, 3.0, 301))
    # the old floor (d_s) stopped the fold where the bars were still far apart ...
    assert exact[np.argmax(clearance < d_s)] > 0.01
    # ... this one lets it fold further, and still forbids every pose where the bars meet
    # (up to the samples' spacing: 1 mm of capsule clearance)
    assert np.argmax(clearance < floor) > np.argmax(clearance < d_s) + 20
    assert np.all(clearance[exact <= 1e-6] < floor + 0.001)


def test_a_pair_whose_exact_shapes_never_meet_is_left_out(folding: Robot) -> None:
    fitted = robot_capsules(folding)
    pair = ("fore", "upper")
    never = type(fitted)(fitted.capsules, fitted.pairs, fitted.reference_gaps, {pair: None})
    assert pair not in checked_pairs(folding, never).pairs
    assert (
        contact_clearances(folding, collision_model(folding), fitted.capsules)[pair]
        == (fitted.contact_clearances[pair])
    )


def test_a_urdf_copied_without_its_meshes_does_not_reuse_the_meshes_capsules(
    tmp_path: Path,
) -> None:
    original = ROOT / "robots/jvrc1/jvrc_description/urdf/jvrc1.urdf"
    shutil.copy(original, tmp_path / "jvrc1.urdf")
    with_meshes = robot_capsules(load_robot(original))
    assert with_meshes.capsules
    without = robot_capsules(load_robot(tmp_path / "jvrc1.urdf"))
    # jvrc1's links have only meshes: the copy has no geometry, so no capsules
    assert without is not with_meshes
    assert not without.capsules and not without.pairs


def test_a_link_named_like_a_joint(tmp_path: Path) -> None:
    """A link sharing its name with a joint (Booster T1's ``Waist``): the link's own body frame is
    the one whose joints count (pinocchio refuses an untyped lookup of such a name)."""
    text = FOLDING_URDF.replace('"knuckle"', '"yaw"')  # link "yaw" beside joint "yaw"
    path = tmp_path / "named.urdf"
    path.write_text(text, encoding="utf-8")
    model = KinematicModel.from_urdf(path, floating_base=False)
    settings = RobotSettings(name="named", urdf=path, frames={}, soles={})
    robot = Robot("named", settings, model, path, {}, np.zeros(model.nq))
    pm = model.model
    assert set(relative_joints(robot, "upper", "fore")) == {
        pm.getJointId("yaw"),
        pm.getJointId("fold"),
    }
    assert set(relative_joints(robot, "yaw", "fore")) == {pm.getJointId("fold")}
