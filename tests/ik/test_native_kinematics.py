"""The compiled kinematics (``retarget.ik._native.Kinematics``) against pinocchio.

Frame poses, ``LOCAL_WORLD_ALIGNED`` frame Jacobians, ``integrate`` and ``difference`` on the shipped
robots (loaded as the product loads them, H1's ``retarget_*`` hand frames included) and on a small
model with every supported joint type; all must agree with pinocchio to 1e-12 (on x86-64 they are
bitwise equal).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from retarget.body import LEFT_FOOT
from retarget.ik.model import KinematicModel
from retarget.ik.native_model import native_kinematics
from retarget.robot import load_robot

_native = pytest.importorskip("retarget.ik._native")
if not hasattr(_native, "Kinematics"):
    pytest.skip("the compiled extension predates the kinematics", allow_module_level=True)

TOL = 1e-12
ROBOTS = ("jvrc1", "g1", "h1")
N_CONFIGURATIONS = 20


def _random_configuration(model: KinematicModel, rng: np.random.Generator) -> np.ndarray:
    """Joints uniform within their limits, root anywhere in a 4 m cube, random orientation."""
    q = model.neutral_configuration()
    q[model.joint_q_index] = rng.uniform(model.limits.lower, model.limits.upper)
    if model.floating_base:
        q[:3] = rng.uniform(-2.0, 2.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return q


def _random_tangent(model: KinematicModel, rng: np.random.Generator, size: float) -> np.ndarray:
    """A tangent vector whose root rotation has norm ``size`` [rad] (translation of like size)."""
    v = rng.normal(size=model.nv)
    if model.floating_base:
        w = rng.normal(size=3)
        v[3:6] = size * w / np.linalg.norm(w)
        v[:3] *= size
    return v


def _compared_poses(
    model: KinematicModel, kin: Any, ids: list[int], seed: int, count: int
) -> Iterator[tuple[int, int, tuple[np.ndarray, np.ndarray], Any]]:
    """(k, frame id, the compiled (R, p), pinocchio's pose) of every registered frame, at `count`
    random configurations (``kin`` placed by ``forward`` at each)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = _random_configuration(model, rng)
        model.update(q)
        kin.forward(q)
        for k, fid in enumerate(ids):
            yield k, fid, kin.frame_pose(k), model.frame_pose(fid)


@pytest.fixture(scope="module", params=ROBOTS)
def robot_frames(request: pytest.FixtureRequest) -> tuple[KinematicModel, list[int]]:
    """A shipped robot and the frames to register: the body frames, a few others, the universe."""
    robot = load_robot(request.param)
    model = robot.model
    ids = [model.frame_id(name) for name in robot.frames.values()]
    ids += [f for f in range(0, model.model.nframes, 7) if f not in ids]
    return model, ids


def test_shipped_robots_have_supported_joints_only() -> None:
    kinds = set()
    for name in ROBOTS:
        pm = load_robot(name).model.model
        kinds |= {pm.joints[i].shortname() for i in range(1, pm.njoints)}
    assert kinds <= {"JointModelFreeFlyer", "JointModelRX", "JointModelRY", "JointModelRZ"}


def test_frame_poses_and_jacobians_match_pinocchio(
    robot_frames: tuple[KinematicModel, list[int]],
) -> None:
    model, ids = robot_frames
    kin = native_kinematics(model, ids)
    assert (kin.nq, kin.nv, kin.nframes) == (model.nq, model.nv, len(ids))
    worst = 0.0
    for k, fid, (R, p), pose in _compared_poses(model, kin, ids, 7, N_CONFIGURATIONS):
        J = kin.frame_jacobian(k)
        worst = max(
            worst,
            np.abs(R - pose.rotation).max(),
            np.abs(p - pose.translation).max(),
            np.abs(J - model.frame_jacobian(fid)).max(),
        )
        rows = kin.frame_jacobian_rows(k, 2, 5)
        assert rows.shape == (3, model.nv)
        np.testing.assert_array_equal(rows, J[2:5])
    assert worst <= TOL


@pytest.mark.parametrize("name", ROBOTS)
def test_a_kinematics_of_one_leg_places_it_as_pinocchio_does(name: str) -> None:
    """Registered frames on one branch only (a foot): ``forward`` then places only the joints
    that branch hangs from, bitwise as pinocchio, whatever the other joints' values."""
    robot = load_robot(name)
    model = robot.model
    foot = model.frame_id(robot.frames[LEFT_FOOT])
    kin = native_kinematics(model, [foot])
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = _random_configuration(model, rng)
        model.update(q)
        kin.forward(q)
        R, p = kin.frame_pose(0)
        pose = model.frame_pose(foot)
        np.testing.assert_array_equal(R, pose.rotation)
        np.testing.assert_array_equal(p, pose.translation)
        np.testing.assert_array_equal(kin.frame_jacobian(0), model.frame_jacobian(foot))


def test_placements_with_and_without_rotation_are_bitwise_pinocchio() -> None:
    """Joints and frames whose placement has no rotation (or no offset) are placed by copies and
    by the two nonzero terms of each product: every frame of G1 (both kinds of joint placement,
    both kinds of frame) bitwise as pinocchio, as where the placement is rotated."""
    model = load_robot("g1").model
    pm = model.model
    identity = [
        np.array_equal(pm.jointPlacements[j].rotation, np.eye(3)) for j in range(1, pm.njoints)
    ]
    frames = [np.array_equal(f.placement.rotation, np.eye(3)) for f in pm.frames]
    assert any(identity) and not all(identity) and any(frames) and not all(frames)
    ids = list(range(pm.nframes))
    kin = native_kinematics(model, ids)
    for _, _, (R, p), pose in _compared_poses(model, kin, ids, 11, 5):
        np.testing.assert_array_equal(R, pose.rotation)
        np.testing.assert_array_equal(p, pose.translation)


def test_integrate_and_difference_match_pinocchio(
    robot_frames: tuple[KinematicModel, list[int]],
) -> None:
    model, _ = robot_frames
    kin = native_kinematics(model, [])
    pm = model.model
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(N_CONFIGURATIONS):
        q0 = _random_configuration(model, rng)
        for size in (3.0, 2.0, 0.3, 1e-3, 1e-5, 1e-9, 1e-13, 0.0):
            v = _random_tangent(model, rng, size)
            q1 = np.asarray(pin.integrate(pm, q0, v))
            worst = max(worst, np.abs(kin.integrate(q0, v) - q1).max())
            worst = max(worst, np.abs(kin.difference(q0, q1) - pin.difference(pm, q0, q1)).max())
        q2 = _random_configuration(model, rng)
        worst = max(worst, np.abs(kin.difference(q0, q2) - pin.difference(pm, q0, q2)).max())
        worst = max(worst, np.abs(kin.difference(q0, q0)).max())
    assert worst <= TOL


def _all_joint_types_model() -> KinematicModel:
    """A free-flyer root with two branches using every supported joint type, one a second free
    flyer, and off-axis joint placements."""
    rng = np.random.default_rng(3)
    model = pin.Model()
    model.name = "zoo"

    def placement() -> pin.SE3:
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        return pin.SE3(pin.Quaternion(quat).matrix(), rng.normal(size=3))

    def unit() -> np.ndarray:
        a = rng.normal(size=3)
        return a / np.linalg.norm(a)

    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    chain = [
        pin.JointModelRX(),
        pin.JointModelRevoluteUnaligned(unit()),
        pin.JointModelPY(),
        pin.JointModelRZ(),
        pin.JointModelPrismaticUnaligned(unit()),
        pin.JointModelRY(),
        pin.JointModelPX(),
        pin.JointModelPZ(),
    ]
    parent = root
    names = []
    for k, joint in enumerate(chain):
        parent = model.addJoint(parent, joint, placement(), f"a{k}")
        names.append(f"a{k}")
        model.addFrame(pin.Frame(f"fa{k}", parent, 0, placement(), pin.FrameType.OP_FRAME))
    branch = model.addJoint(root, pin.JointModelRevoluteUnaligned(unit()), placement(), "b0")
    names.append("b0")
    flyer = model.addJoint(branch, pin.JointModelFreeFlyer(), placement(), "b1")
    tip = model.addJoint(flyer, pin.JointModelRY(), placement(), "b2")
    names.append("b2")
    for j in (branch, flyer, tip):
        model.addFrame(pin.Frame(f"f{j}", j, 0, placement(), pin.FrameType.OP_FRAME))
    model.lowerPositionLimit[:] = -3.0
    model.upperPositionLimit[:] = 3.0
    return KinematicModel(model, floating_base=True, joint_names=tuple(names), name="zoo")


def test_every_supported_joint_type_matches_pinocchio() -> None:
    model = _all_joint_types_model()
    pm = model.model
    ids = list(range(pm.nframes))
    kin = native_kinematics(model, ids)
    rng = np.random.default_rng(5)
    flyer = pm.joints[pm.getJointId("b1")].idx_v
    worst = 0.0
    for _ in range(N_CONFIGURATIONS):
        q = np.asarray(pin.randomConfiguration(pm))
        model.update(q)
        kin.forward(q)
        for k, fid in enumerate(ids):
            R, p = kin.frame_pose(k)
            pose = model.frame_pose(fid)
            worst = max(
                worst,
                np.abs(R - pose.rotation).max(),
                np.abs(p - pose.translation).max(),
                np.abs(kin.frame_jacobian(k) - model.frame_jacobian(fid)).max(),
            )
        for size in (2.0, 1e-9):
            v = _random_tangent(model, rng, size)
            v[flyer : flyer + 6] = size * rng.normal(size=6)  # the second free flyer
            q1 = np.asarray(pin.integrate(pm, q, v))
            worst = max(worst, np.abs(kin.integrate(q, v) - q1).max())
            worst = max(worst, np.abs(kin.difference(q, q1) - pin.difference(pm, q, q1)).max())
    assert worst <= TOL


def test_unsupported_joint_is_named() -> None:
    model = pin.Model()
    model.name = "ball"
    j = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "hinge")
    model.addJoint(j, pin.JointModelSpherical(), pin.SE3.Identity(), "shoulder")
    km = KinematicModel(model, floating_base=False, joint_names=("hinge",), name="ball")
    with pytest.raises(NotImplementedError, match="'shoulder' is a JointModelSpherical"):
        native_kinematics(km, [])


def test_bad_frame_and_sizes_are_refused(robot_frames: tuple[KinematicModel, list[int]]) -> None:
    model, ids = robot_frames
    with pytest.raises(IndexError):
        native_kinematics(model, [model.model.nframes])
    kin = native_kinematics(model, ids[:2])
    with pytest.raises(IndexError):
        kin.frame_jacobian(2)
    with pytest.raises(ValueError):
        kin.forward(np.zeros(model.nq - 1))
