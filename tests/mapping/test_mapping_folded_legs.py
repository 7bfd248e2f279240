"""No leg is asked to fold further than its knee's range allows (LAFAN1's crouches and high knees)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.mapping.targets import MappingSettings, compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
HIPS = {body.LEFT_FOOT: body.LEFT_HIP, body.RIGHT_FOOT: body.RIGHT_HIP}


@pytest.fixture(scope="module")
def h1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("h1"))


def test_a_folded_leg_is_measured_with_the_knee_inside_its_range(h1: RobotBodyDimensions) -> None:
    # H1: 0.4 m thigh and shin, knee stopping at 2.05 rad, measured 0.1 rad inside it
    assert h1.folded_leg_length == pytest.approx(0.8 * np.cos(0.5 * 1.95), abs=1e-3)
    jvrc1 = body_dimensions(load_robot("jvrc1")).folded_leg_length
    assert jvrc1 is not None and 0.2 < jvrc1 < 0.4


def _leg_lengths(dims: RobotBodyDimensions, targets: BodyTargets, foot: str) -> np.ndarray:
    """(N,) distance [m] from the hip (on the pelvis target) to the foot target."""
    rest = dims.rest_transforms
    pelvis = np.tile(np.eye(4), (targets.frame_count, 1, 1))
    pelvis[:, :3, :3] = targets.rotations[body.PELVIS]
    pelvis[:, :3, 3] = targets.positions[body.PELVIS]
    hip = (pelvis @ np.linalg.inv(rest[body.PELVIS]) @ rest[HIPS[foot]])[:, :3, 3]
    return np.asarray(np.linalg.norm(targets.positions[foot] - hip, axis=1))


def test_crouches_and_high_knees_stay_within_the_knee_range(h1: RobotBodyDimensions) -> None:
    motion = load_motion(LAFAN)
    kept = compute_targets(motion, h1)
    performer = compute_targets(
        motion,
        h1,
        settings=MappingSettings(keep_legs_foldable=False, swing_feet_within_reach=False),
    )
    assert h1.folded_leg_length is not None
    shortest = h1.folded_leg_length - 1e-3
    for foot in body.FEET:
        contact = kept.contacts[foot]
        lengths = _leg_lengths(h1, kept, foot)
        before = _leg_lengths(h1, performer, foot)
        # the performer folds H1's legs to 0.19-0.22 m in swing, 0.31 m standing (its knees would
        # need 2.4 rad and more); swing feet are moved out to the folded length (a little less
        # where the sole is then lifted clear of the ground again), the hips raised over
        # standing feet (except on 2 frames where the other leg is stretched as far as it goes, and
        # on 2 more of the kick and crouch at frames 3240 and 3319-3320, where a landing's
        # leg-plane move ramped in before the touch-down leaves the other leg stretched)
        assert before[~contact].min() < 0.25
        # (0.32 m: at the kick landing at 3208 both feet are in the air for 0.2 s, a released
        # stance, mapping.stance.release_short_overlaps: no standing leg raises the hips; 0.321 m)
        assert lengths[~contact].min() > 0.32
        assert np.count_nonzero(before[contact] < shortest) > np.count_nonzero(
            lengths[contact] < shortest
        )
        assert np.count_nonzero(lengths[contact] < shortest) <= 4
