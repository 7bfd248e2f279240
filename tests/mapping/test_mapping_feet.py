"""Foot targets on a real robot (JVRC-1 soles): no penetration, no grazing, vertical lift-off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.mapping.contacts import intervals
from retarget.mapping.feet import foot_track, lowest_corner_heights
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

DATA = Path(__file__).resolve().parents[2] / "data"
WALK = DATA / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
LAFAN1 = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
#: SPEC §5: a sole whose lowest corner is at most this high is on the ground [m].
CONTACT_BAND = 0.005


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


@pytest.fixture(scope="module", params=[WALK, LAFAN1], ids=["walk", "lafan1"])
def targets(request: pytest.FixtureRequest, jvrc1: RobotBodyDimensions) -> BodyTargets:
    return compute_targets(load_motion(request.param, end=900), jvrc1)


def test_dimensions_carry_the_sole_corners(jvrc1: RobotBodyDimensions) -> None:
    for foot in body.FEET:
        corners = jvrc1.sole_corners[foot]
        assert corners.shape == (4, 3)
        # at the reference pose the soles lie on the ground
        rest = jvrc1.rest_transforms[foot]
        heights = rest[2, 3] + corners @ rest[2, :3]
        np.testing.assert_allclose(heights, 0.0, atol=1e-3)


def test_no_sole_corner_below_the_ground(targets: BodyTargets, jvrc1: RobotBodyDimensions) -> None:
    for foot in body.FEET:
        lowest = lowest_corner_heights(
            targets.positions[foot], targets.rotations[foot], jvrc1.sole_corners[foot]
        )
        contact = targets.contacts[foot]
        assert lowest.min() >= -1e-3
        assert lowest[~contact].min() >= MappingSettings().swing_clearance - 1e-9
        # locked: flat on the ground, within the flatness of the measured sole
        assert np.abs(lowest[contact]).max() <= 1e-3


def test_sole_never_moves_horizontally_on_the_ground(
    targets: BodyTargets, jvrc1: RobotBodyDimensions
) -> None:
    """SPEC §5 skating on the targets, frame to frame: zero (exact lock, swing above the band)."""
    for foot in body.FEET:
        positions, rotations = targets.positions[foot], targets.rotations[foot]
        corners_local = jvrc1.sole_corners[foot]
        corners = np.einsum("nij,cj->nci", rotations, corners_local) + positions[:, None, :]
        heights = corners[:, :, 2]
        lowest = np.argmin(heights, axis=1)
        low_height = heights[np.arange(len(heights)), lowest]
        on_ground = (low_height <= CONTACT_BAND)[:-1] & (low_height <= CONTACT_BAND)[1:]
        rows = np.arange(len(heights) - 1)
        slide = np.linalg.norm(
            corners[rows + 1, lowest[:-1], :2] - corners[rows, lowest[:-1], :2], axis=1
        )
        assert on_ground.sum() > 0.3 * len(rows)
        assert slide[on_ground].max() <= 1e-9


def test_lift_off_and_landing_are_vertical(targets: BodyTargets) -> None:
    for foot in body.FEET:
        positions, rotations = targets.positions[foot], targets.rotations[foot]
        runs = intervals(targets.contacts[foot])
        checked = 0
        for (_, stop), (start, _) in zip(runs[:-1], runs[1:], strict=True):
            # first swing frame above the lock before, last one above the lock after
            np.testing.assert_allclose(positions[stop, :2], positions[stop - 1, :2], atol=1e-12)
            np.testing.assert_allclose(rotations[stop], rotations[stop - 1], atol=1e-9)
            np.testing.assert_allclose(positions[start - 1, :2], positions[start, :2], atol=1e-12)
            np.testing.assert_allclose(rotations[start - 1], rotations[start], atol=1e-9)
            assert positions[stop, 2] > positions[stop - 1, 2]
            assert positions[start - 1, 2] > positions[start, 2]
            checked += 1
        assert checked >= 3


def test_pitched_swing_foot_is_raised_by_its_lowest_corner(jvrc1: RobotBodyDimensions) -> None:
    """A toe-down foot at ankle height would dig its toe in: it is raised until the toe clears."""
    foot = body.LEFT_FOOT
    rest = jvrc1.rest_transforms[foot][:3, :3]
    ankle = jvrc1.ankle_height[foot]
    pitch = np.radians(40.0)
    c, s = np.cos(pitch), np.sin(pitch)
    toe_down = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ rest
    frames = 5
    positions = np.column_stack(
        [np.linspace(0.0, 0.4, frames), np.zeros(frames), np.full(frames, ankle)]
    )
    rotations = np.broadcast_to(toe_down, (frames, 3, 3)).copy()
    corners = jvrc1.sole_corners[foot]
    assert lowest_corner_heights(positions, rotations, corners).min() < -0.05
    track = foot_track(
        positions,
        rotations,
        np.zeros(frames, dtype=bool),
        rest_rotation=rest,
        ankle_height=ankle,
        sole_corners=corners,
        blend_frames=3,
        lift_frames=3.0,
        clearance=0.01,
    )
    np.testing.assert_allclose(
        lowest_corner_heights(track.positions, track.rotations, corners), 0.01
    )
    np.testing.assert_array_equal(track.positions[:, :2], positions[:, :2])
    np.testing.assert_array_equal(track.rotations, rotations)


def _shuffle(jvrc1: RobotBodyDimensions, swing_clearance: float | None) -> tuple:
    """A step whose performer foot never leaves the ground: 0.3 m slid flat between two contacts."""
    foot = body.LEFT_FOOT
    rest = jvrc1.rest_transforms[foot][:3, :3]
    ankle = jvrc1.ankle_height[foot]
    frames = 30
    contact = np.zeros(frames, dtype=bool)
    contact[:8] = contact[22:] = True
    x = np.interp(np.arange(frames), [7, 22], [0.0, 0.3])
    positions = np.column_stack([x, np.zeros(frames), np.full(frames, ankle)])
    rotations = np.broadcast_to(rest, (frames, 3, 3)).copy()
    track = foot_track(
        positions,
        rotations,
        contact,
        rest_rotation=rest,
        ankle_height=ankle,
        sole_corners=jvrc1.sole_corners[foot],
        blend_frames=3,
        lift_frames=3.0,
        clearance=0.01,
        swing_clearance=swing_clearance,
    )
    return track, lowest_corner_heights(track.positions, track.rotations, jvrc1.sole_corners[foot])


def test_a_shuffling_swing_foot_rises_clear_of_the_ground_before_it_moves(
    jvrc1: RobotBodyDimensions,
) -> None:
    """The robot tracks a swing foot's orientation only softly: a sole kept 10 mm up while it slides
    dips into SPEC §5's 5 mm band (measured: g1 CMU 131_01 shuffles, 3-6° off, 0-5 mm up, 0.4 m/s).
    The floor rises from ``clearance`` at lift-off / touch-down to ``swing_clearance`` as the pin
    fades, so the foot moves horizontally only once it is well clear."""
    track, lowest = _shuffle(jvrc1, swing_clearance=0.025)
    swing = ~track.contact
    assert lowest[swing].min() >= 0.01 - 1e-9
    # first / last swing frame: at the transition clearance, straight above the lock
    assert lowest[8] == pytest.approx(0.01) and lowest[21] == pytest.approx(0.01)
    # away from the transitions (pin faded out): at the swing clearance
    np.testing.assert_allclose(lowest[11:19], 0.025, atol=1e-9)
    # the sole moves horizontally only while it is at least 12 mm up at one end of a frame
    # interval, and mostly while it is that high at both
    step = np.linalg.norm(np.diff(track.positions[:, :2], axis=0), axis=1)
    assert step[np.maximum(lowest[:-1], lowest[1:]) < 0.012].max() <= 1e-12
    assert step[np.minimum(lowest[:-1], lowest[1:]) >= 0.012].sum() >= 0.8 * step.sum()
    assert track.positions[21, 0] == pytest.approx(track.positions[22, 0])
    # without the raised floor the slide happens 10 mm up (what the robot grazed the floor with)
    _, flat = _shuffle(jvrc1, swing_clearance=None)
    np.testing.assert_allclose(flat[~track.contact], 0.01, atol=1e-9)
