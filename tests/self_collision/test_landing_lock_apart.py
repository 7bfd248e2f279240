"""A foot landing inside the standing foot's place is locked clear of it (issue 17, LAFAN1 -> JVRC-1:
the performer's feet land 75 mm apart sideways where JVRC-1's soles are 84 mm wide, and the two
feet targets, hard, put the ankles 43 mm into each other on both feet)."""

from __future__ import annotations

import numpy as np
import pytest

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.legs import _sole_corners
from retarget.mapping.rest import rest_pose
from retarget.mapping.swing_clearance import LOCK_GAP_SHARE, stances_apart, swing_feet_apart
from retarget.robot import body_dimensions, load_robot

GAP = 0.04


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


def _sideways_gap(dims: RobotBodyDimensions, positions: dict[str, np.ndarray], frame: int) -> float:
    """The sideways gap between the right sole's left edge and the left sole's right edge [m]
    (feet facing +X, as the rest pose)."""
    edges = {}
    for foot in body.FEET:
        rotation = rest_pose(dims, foot)[1]
        edges[foot] = positions[foot][frame] + _sole_corners(dims, foot) @ rotation.T
    return float(edges[body.LEFT_FOOT][:, 1].min() - edges[body.RIGHT_FOOT][:, 1].max())


def test_a_landing_lock_moves_clear_and_stays_a_lock(jvrc1: RobotBodyDimensions) -> None:
    # the left foot stands throughout at the origin; the right foot stands 0.3 m behind, swings
    # and lands 0.1 m ahead and 75 mm to the right of the left foot (its sole 9 mm from the left
    # sole), stands, swings again and lands far to the right
    n = 60
    left = np.zeros((n, 3))
    right = np.zeros((n, 3))
    right[:10] = [-0.3, -0.2, 0.0]
    right[10:20] = np.linspace([-0.3, -0.2, 0.0], [0.1, -0.075, 0.0], 10)
    right[20:40] = [0.1, -0.075, 0.0]
    right[40:50] = np.linspace([0.1, -0.075, 0.0], [0.4, -0.2, 0.0], 10)
    right[50:] = [0.4, -0.2, 0.0]
    positions = {body.LEFT_FOOT: left, body.RIGHT_FOOT: right}
    for foot in body.FEET:
        positions[foot][:, 2] += jvrc1.ankle_height[foot]
    rotations = {foot: np.tile(rest_pose(jvrc1, foot)[1], (n, 1, 1)) for foot in body.FEET}
    contacts = {body.LEFT_FOOT: np.ones(n, bool), body.RIGHT_FOOT: np.zeros(n, bool)}
    contacts[body.RIGHT_FOOT][:10] = contacts[body.RIGHT_FOOT][20:40] = True
    contacts[body.RIGHT_FOOT][50:] = True
    corners = {foot: _sole_corners(jvrc1, foot) for foot in body.FEET}
    assert _sideways_gap(jvrc1, positions, 30) < 0.01

    out = stances_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    moved = out[body.RIGHT_FOOT] - right
    # the landing lock: moved sideways away from the standing foot, the same on all its frames
    assert np.all(moved[20:40, 1] < 0.0) and np.ptp(moved[20:40], axis=0).max() == 0.0
    assert np.all(moved[:, [0, 2]] == 0.0)
    assert _sideways_gap(jvrc1, out, 30) >= LOCK_GAP_SHARE * GAP - 1e-9
    # the other locks unchanged, the swings blending the move in and out smoothly
    assert np.all(moved[:10] == 0.0) and np.all(moved[50:] == 0.0)
    assert np.abs(np.diff(moved[:, 1])).max() < 0.5 * np.abs(moved[30, 1]) + 1e-12
    assert out[body.LEFT_FOOT] is positions[body.LEFT_FOOT] or np.array_equal(
        out[body.LEFT_FOOT], left
    )
    # the swing step keeps the moved lock (it moves only swing frames)
    both = swing_feet_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    np.testing.assert_array_equal(both[body.RIGHT_FOOT][20:40], out[body.RIGHT_FOOT][20:40])


def test_a_crossed_landing_is_moved_all_the_way_beside(jvrc1: RobotBodyDimensions) -> None:
    # the right foot lands 0.1 m ahead of the standing left foot and crossed over it, its centre
    # 50 mm to the left of the left foot's (a cross-over step): 154 mm to move, more than the
    # gap and a sole's width (124 mm), and the hard feet targets would otherwise cross the legs
    positions, rotations, contacts, corners = _landing_beside(jvrc1, 0.1, 0.05)
    assert _sideways_gap(jvrc1, positions, 30) < -0.1
    out = stances_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    assert _sideways_gap(jvrc1, out, 30) == pytest.approx(LOCK_GAP_SHARE * GAP, abs=1e-9)
    moved = out[body.RIGHT_FOOT] - positions[body.RIGHT_FOOT]
    assert np.ptp(moved[20:], axis=0).max() == 0.0 and np.all(moved[:10] == 0.0)


def test_feet_landing_apart_are_left_alone(jvrc1: RobotBodyDimensions) -> None:
    n = 30
    positions = {
        body.LEFT_FOOT: np.tile([0.0, 0.1, jvrc1.ankle_height[body.LEFT_FOOT]], (n, 1)),
        body.RIGHT_FOOT: np.tile([0.2, -0.1, jvrc1.ankle_height[body.RIGHT_FOOT]], (n, 1)),
    }
    rotations = {foot: np.tile(rest_pose(jvrc1, foot)[1], (n, 1, 1)) for foot in body.FEET}
    contacts = {foot: np.ones(n, bool) for foot in body.FEET}
    contacts[body.RIGHT_FOOT][:10] = False
    corners = {foot: _sole_corners(jvrc1, foot) for foot in body.FEET}
    out = stances_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    for foot in body.FEET:
        np.testing.assert_array_equal(out[foot], positions[foot])


def test_a_landing_crossed_beyond_the_bound_is_moved_ahead(jvrc1: RobotBodyDimensions) -> None:
    # the right foot lands 0.12 m ahead of the standing left foot and 0.25 m to its left (a
    # cross-over step further than the sideways bound, 2 x (gap + sole width) = 248 mm, can
    # undo): moved ahead along the left foot's heading until its heel is clear of the left toe
    positions, rotations, contacts, corners = _landing_beside(jvrc1, 0.12, 0.25)
    out = stances_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    moved = out[body.RIGHT_FOOT] - positions[body.RIGHT_FOOT]
    assert np.all(moved[20:, 0] > 0.0) and np.all(moved[:, 1:] == 0.0)
    assert np.ptp(moved[20:], axis=0).max() == 0.0 and np.all(moved[:10] == 0.0)
    heel = out[body.RIGHT_FOOT][30, 0] + corners[body.RIGHT_FOOT][:, 0].min()
    toe = out[body.LEFT_FOOT][30, 0] + corners[body.LEFT_FOOT][:, 0].max()
    assert heel - toe == pytest.approx(LOCK_GAP_SHARE * GAP, abs=1e-9)


def _landing_beside(
    dims: RobotBodyDimensions, ahead: float, across: float
) -> tuple[dict, dict, dict, dict]:
    """The left foot standing at the origin throughout; the right one standing 0.3 m behind it,
    swinging over frames 10-19 and landing ``ahead`` [m] ahead and ``across`` [m] to the left of
    it (40 frames): positions, rotations, contacts, sole corners."""
    n = 40
    right = np.zeros((n, 3))
    right[:10] = [-0.3, -0.2, 0.0]
    right[10:20] = np.linspace([-0.3, -0.2, 0.0], [ahead, across, 0.0], 10)
    right[20:] = [ahead, across, 0.0]
    positions = {body.LEFT_FOOT: np.zeros((n, 3)), body.RIGHT_FOOT: right}
    for foot in body.FEET:
        positions[foot][:, 2] += dims.ankle_height[foot]
    rotations = {foot: np.tile(rest_pose(dims, foot)[1], (n, 1, 1)) for foot in body.FEET}
    contacts = {body.LEFT_FOOT: np.ones(n, bool), body.RIGHT_FOOT: np.ones(n, bool)}
    contacts[body.RIGHT_FOOT][10:20] = False
    corners = {foot: _sole_corners(dims, foot) for foot in body.FEET}
    return positions, rotations, contacts, corners
