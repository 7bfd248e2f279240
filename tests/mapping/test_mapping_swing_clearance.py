"""A swing foot passing the standing foot keeps clear of it sideways (JVRC-1's soles, issue 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.legs import _sole_corners
from retarget.mapping.rest import rest_pose
from retarget.mapping.swing_clearance import swing_feet_apart
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-1" / "dataset-1_walk_normal_001.bvh"
GAP = 0.04


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


def _sole_gap(
    dims: RobotBodyDimensions,
    positions: dict[str, np.ndarray],
    rotations: dict[str, np.ndarray],
    frames: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(M,) sideways gap [m] between the right sole's left edge and the left sole's right edge,
    and (M,) front-to-back overlap [m] of the soles, both along the world axes (feet facing +X)."""
    edges = {}
    for foot in body.FEET:
        corners = _sole_corners(dims, foot)
        world = positions[foot][frames][:, None, :] + np.einsum(
            "nij,cj->nci", rotations[foot][frames], corners
        )
        edges[foot] = world
    left, right = edges[body.LEFT_FOOT], edges[body.RIGHT_FOOT]
    sideways = left[..., 1].min(axis=1) - right[..., 1].max(axis=1)
    overlap = np.minimum(left[..., 0].max(axis=1), right[..., 0].max(axis=1)) - np.maximum(
        left[..., 0].min(axis=1), right[..., 0].min(axis=1)
    )
    return sideways, overlap


def test_a_swing_passing_the_standing_foot_stays_clear(jvrc1: RobotBodyDimensions) -> None:
    # the left foot stands at the origin; the right foot lifts off 0.3 m behind it, passes it
    # 70 mm beside (its sole 14 mm from the left sole: JVRC-1's soles are 84 mm wide) and lands
    # 0.3 m in front, with 5 contact frames at each end
    n = 41
    t = np.linspace(0.0, 1.0, n - 10)
    swing = np.zeros((n, 3))
    swing[:5, 0], swing[-5:, 0] = -0.3, 0.3
    swing[5:-5, 0] = -0.3 + 0.6 * t
    swing[:, 1] = -0.07
    swing[5:-5, 2] = 0.05 * np.sin(np.pi * t)
    positions = {body.LEFT_FOOT: np.zeros((n, 3)), body.RIGHT_FOOT: swing}
    for foot in body.FEET:
        positions[foot][:, 2] += jvrc1.ankle_height[foot]
    rotations = {foot: np.tile(rest_pose(jvrc1, foot)[1], (n, 1, 1)) for foot in body.FEET}
    contacts = {body.LEFT_FOOT: np.ones(n, bool), body.RIGHT_FOOT: np.zeros(n, bool)}
    contacts[body.RIGHT_FOOT][:5] = contacts[body.RIGHT_FOOT][-5:] = True
    corners = {foot: _sole_corners(jvrc1, foot) for foot in body.FEET}

    before, overlap = _sole_gap(jvrc1, positions, rotations, np.arange(n))
    assert before.min() < 0.02 and overlap.max() > 0.2  # the target passes within 14 mm
    out = swing_feet_apart(
        positions, rotations, contacts, corners, body.LEFT_FOOT, body.RIGHT_FOOT, GAP
    )
    after, overlap = _sole_gap(jvrc1, out, rotations, np.arange(n))
    passing = overlap > 0.0
    assert passing.sum() > 5
    assert after[passing].min() >= GAP - 1e-9
    moved = out[body.RIGHT_FOOT] - swing
    # only sideways, away from the standing foot, never on the contact frames nor on the first and
    # last swing frames (vertical lift-off and touch-down), and about as fast as the swing moves
    # forward (20 mm per frame; 23 mm where the overlap begins)
    assert np.all(moved[:, [0, 2]] == 0.0) and np.all(moved[:, 1] <= 0.0)
    assert np.all(moved[:6] == 0.0) and np.all(moved[-6:] == 0.0)
    assert np.abs(np.diff(moved[:, 1])).max() < 0.025
    assert out[body.LEFT_FOOT] is positions[body.LEFT_FOOT]


def test_the_walk_targets_keep_the_soles_apart(jvrc1: RobotBodyDimensions) -> None:
    # the Bandai walk on JVRC-1: feet 84-112 mm apart sideways while passing (soles touching)
    motion = load_motion(WALK)
    kept = compute_targets(motion, jvrc1)
    loose = compute_targets(motion, jvrc1, settings=MappingSettings(swing_foot_gap=None))

    def narrowest(targets: object) -> float:
        positions, rotations = targets.positions, targets.rotations  # type: ignore[attr-defined]
        contacts = targets.contacts  # type: ignore[attr-defined]
        one_swings = contacts[body.LEFT_FOOT] ^ contacts[body.RIGHT_FOOT]
        frames = np.flatnonzero(one_swings)
        # both feet face about the pelvis heading: measure in each frame's left sole frame
        heading = rotations[body.LEFT_FOOT][frames] @ rest_pose(jvrc1, body.LEFT_FOOT)[1].T
        local = {
            foot: {
                "p": np.einsum("nji,nj->ni", heading, positions[foot][frames]),
                "r": np.einsum("nji,njk->nik", heading, rotations[foot][frames]),
            }
            for foot in body.FEET
        }
        gap, overlap = _sole_gap(
            jvrc1,
            {f: np.asarray(v["p"]) for f, v in local.items()},
            {f: np.asarray(v["r"]) for f, v in local.items()},
            np.arange(frames.size),
        )
        return float(gap[overlap > 0.0].min())

    assert narrowest(loose) < 0.02
    # the gap is kept between the swing sole and the standing one; the landing lock itself and the
    # fade next to the contacts are as the stance check leaves them
    assert narrowest(kept) > narrowest(loose) + 0.01
