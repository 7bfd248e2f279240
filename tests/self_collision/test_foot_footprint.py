"""The swing clearance keeps the feet's links apart, not only their soles (issue 17, LAFAN1 ->
JVRC-1: the ankle links stand 8 mm beyond the soles on each side, and feet landing with their soles
apart still put the ankles into each other)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.capsules import foot_footprints
from retarget.mapping.legs import _sole_corners
from retarget.mapping.rest import rest_pose
from retarget.mapping.swing_clearance import LOCK_GAP_SHARE, stances_apart
from retarget.robot import Robot, body_dimensions, load_robot

GAP = 0.04


@pytest.fixture(scope="module")
def jvrc1() -> Robot:
    return load_robot("jvrc1")


def test_the_footprint_bounds_the_foot_links_geometry(jvrc1: Robot) -> None:
    """Every vertex of the foot body's geometry (the exact check's shapes), placed in the foot
    frame and seen from above, is inside its footprint, and so is the sole, at whose height the
    footprint lies; JVRC-1's is wider than its sole."""
    from retarget.quality.collision_model import collision_model

    footprints = foot_footprints(jvrc1)
    assert set(footprints) == set(body.FEET)
    model = jvrc1.model.model
    links = collision_model(jvrc1).links
    for foot in body.FEET:
        box = footprints[foot]
        low, high = box.min(axis=0), box.max(axis=0)
        frame = model.frames[jvrc1.model.frame_id(jvrc1.frames[foot])]
        on_foot = [
            name
            for name in links
            if model.frames[jvrc1.model.frame_id(name)].parentJoint == frame.parentJoint
        ]
        assert on_foot, foot
        for name in on_foot:
            link = model.frames[jvrc1.model.frame_id(name)]
            link_in_foot = frame.placement.inverse() * link.placement
            points = np.vstack([s.points() for s in links[name].shapes])
            placed = points @ link_in_foot.rotation.T + link_in_foot.translation
            flat = placed[:, :2]  # seen from above
            assert np.all(flat >= low[:2] - 1e-9) and np.all(flat <= high[:2] + 1e-9), name
            # tight: each side touches the geometry or the sole (the tables' 10 um rounding)
            sole = jvrc1.soles[foot].corners()
            both = np.vstack([flat, sole[:, :2]])
            np.testing.assert_allclose(both.min(axis=0), low[:2], atol=2e-5)
            np.testing.assert_allclose(both.max(axis=0), high[:2], atol=2e-5)
        np.testing.assert_array_equal(box[:, 2], jvrc1.soles[foot].corners()[:, 2])
        sole = jvrc1.soles[foot].corners()
        assert np.ptp(box[:, 1]) > np.ptp(sole[:, 1]) + 0.01  # 100 mm against 84 mm
        assert box[:, 0].min() < sole[:, 0].min() - 0.01  # the heel


def _landing(dims: RobotBodyDimensions, across: float) -> tuple[dict, dict, dict]:
    """The left foot standing at the origin throughout, the right one standing 0.3 m behind,
    swinging and landing 0.1 m ahead with its centre ``across`` [m] to the right of the left's."""
    n = 40
    left = np.zeros((n, 3))
    right = np.zeros((n, 3))
    right[:10] = [-0.3, -0.2, 0.0]
    right[10:20] = np.linspace([-0.3, -0.2, 0.0], [0.1, -across, 0.0], 10)
    right[20:] = [0.1, -across, 0.0]
    positions = {body.LEFT_FOOT: left, body.RIGHT_FOOT: right}
    for foot in body.FEET:
        positions[foot][:, 2] += dims.ankle_height[foot]
    rotations = {foot: np.tile(rest_pose(dims, foot)[1], (n, 1, 1)) for foot in body.FEET}
    contacts = {body.LEFT_FOOT: np.ones(n, bool), body.RIGHT_FOOT: np.zeros(n, bool)}
    contacts[body.RIGHT_FOOT][:10] = contacts[body.RIGHT_FOOT][20:] = True
    return positions, rotations, contacts


def _gap(dims: RobotBodyDimensions, positions: dict, corners: dict, frame: int) -> float:
    """Sideways gap between the right foot's corners' left edge and the left foot's right edge."""
    edges = {
        foot: positions[foot][frame] + corners[foot] @ rest_pose(dims, foot)[1].T
        for foot in body.FEET
    }
    return float(edges[body.LEFT_FOOT][:, 1].min() - edges[body.RIGHT_FOOT][:, 1].max())


def test_a_landing_beside_the_soles_but_into_the_ankle_links_is_moved_clear(jvrc1: Robot) -> None:
    dims = dataclasses.replace(body_dimensions(jvrc1), foot_footprints=foot_footprints(jvrc1))
    soles = {foot: _sole_corners(dims, foot) for foot in body.FEET}
    footprints = dims.foot_footprints
    # soles 30 mm apart (beyond the lock's 20 mm), the ankle links 14 mm apart
    positions, rotations, contacts = _landing(dims, 0.042 + 0.042 + 0.030)
    assert _gap(dims, positions, soles, 30) > LOCK_GAP_SHARE * GAP
    assert _gap(dims, positions, footprints, 30) < LOCK_GAP_SHARE * GAP - 0.005

    by_soles = stances_apart(
        positions, rotations, contacts, soles, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    np.testing.assert_array_equal(by_soles[body.RIGHT_FOOT], positions[body.RIGHT_FOOT])
    by_links = stances_apart(
        positions, rotations, contacts, footprints, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    assert _gap(dims, by_links, footprints, 30) >= LOCK_GAP_SHARE * GAP - 1e-9
    moved = by_links[body.RIGHT_FOOT] - positions[body.RIGHT_FOOT]
    assert np.all(moved[20:, 1] < 0.0) and np.ptp(moved[20:], axis=0).max() == 0.0


def test_the_run_maps_with_the_footprints(jvrc1: Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    """``pipeline.targets.body_targets`` gives the mapping the robot's footprints."""
    from retarget.mocap.motion import Motion
    from retarget.pipeline import RunOptions
    from retarget.pipeline import targets as stage

    seen: list[RobotBodyDimensions] = []

    class SeenError(Exception):
        pass

    def capture(motion: Motion, dims: RobotBodyDimensions, **_: object) -> None:
        seen.append(dims)
        raise SeenError

    monkeypatch.setattr(stage, "compute_targets", capture)
    monkeypatch.setattr(stage, "whole_clip", lambda motion, options: None)
    with pytest.raises(SeenError):
        stage.body_targets(object(), jvrc1, RunOptions(robot="jvrc1"))  # type: ignore[arg-type]
    for foot, box in foot_footprints(jvrc1).items():
        np.testing.assert_array_equal(seen[0].foot_footprints[foot], box)
