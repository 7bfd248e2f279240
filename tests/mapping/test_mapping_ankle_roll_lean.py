"""Standing legs lean sideways no further than the ankle roll turns (``trunk._lean_within_ankle_roll``).

With its foot flat a leg leans sideways (its hip point off the ankle along the foot's lateral
axis) only as far as its ankle roll joint turns. G1's turns 15 deg; the performer of LAFAN1 sways
further over a standing foot, and there the pelvis gave way. The hip centre target is moved so
that each standing leg's lean stays within ``ankle_roll_margin`` of the range; where no leg leans
that far the targets are unchanged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.mapping.rest import LEG_SIDES, hip_rest, rest_pose, rotate
from retarget.mapping.settings import MappingSettings
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

DATA = Path(__file__).resolve().parents[2] / "data"
LAFAN1 = DATA / "lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"
WALK = DATA / "bandai_namco/dataset-2/dataset-2_walk_normal_001.bvh"


def _standing_leans(targets: BodyTargets, robot: RobotBodyDimensions) -> np.ndarray:
    """Every standing leg's sideways lean from its reference lean [rad], over both feet."""
    rest_hip, rest_centre = hip_rest(robot)
    pelvis_rest = rest_pose(robot, body.PELVIS)[0]
    pelvis = targets.rotations[body.PELVIS]
    centre = targets.positions[body.PELVIS] - rotate(pelvis, pelvis_rest - rest_centre)
    leans = []
    for foot, (hip, _, _) in LEG_SIDES.items():
        position, rotation = rest_pose(robot, foot)
        reference = rest_hip[hip] - position
        flat = targets.rotations[foot] @ rotation.T
        hip_point = centre + rotate(pelvis, rest_hip[hip] - rest_centre)
        leg = np.einsum("nji,nj->ni", flat, hip_point - targets.positions[foot])
        lean = np.arctan2(leg[:, 1], leg[:, 2]) - np.arctan2(reference[1], reference[2])
        leans.append(np.abs(lean[targets.contacts[foot]]))
    return np.concatenate(leans)


@pytest.fixture(scope="module")
def g1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("g1"))


def test_standing_legs_lean_within_the_ankle_roll(g1: RobotBodyDimensions) -> None:
    assert g1.ankle_roll_range == pytest.approx(np.radians(15.0), abs=1e-4)
    motion = load_motion(LAFAN1, end=1200)
    beyond = np.radians(15.5)
    before = _standing_leans(
        compute_targets(motion, g1, settings=MappingSettings(ankle_roll_margin=None)), g1
    )
    after = _standing_leans(compute_targets(motion, g1, settings=MappingSettings()), g1)
    assert (before > beyond).mean() > 0.05  # the performer sways further than G1's ankle rolls
    assert (after > beyond).mean() < 0.5 * (before > beyond).mean()
    assert np.percentile(after, 95) < np.percentile(before, 95)


def test_targets_are_unchanged_where_no_leg_leans_that_far(g1: RobotBodyDimensions) -> None:
    motion = load_motion(WALK)
    plain = compute_targets(motion, g1, settings=MappingSettings(ankle_roll_margin=None))
    kept = compute_targets(motion, g1, settings=MappingSettings())
    assert _standing_leans(plain, g1).max() < g1.ankle_roll_range - np.radians(2.0)
    for name, positions in plain.positions.items():
        np.testing.assert_array_equal(kept.positions[name], positions)
