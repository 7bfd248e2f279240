"""A foot's orientation is calibrated where it stands on the ground, not where it is in the air."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.mapping.calibration import calibrate
from retarget.mapping.contacts import intervals
from retarget.mapping.targets import MappingSettings, compute_targets, foot_contacts
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh"
WALK = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"


def _yaw(rotations: np.ndarray) -> np.ndarray:
    return np.asarray(np.arctan2(rotations[..., 1, 0], rotations[..., 0, 0]))


@pytest.fixture(scope="module")
def jvrc1():
    return body_dimensions(load_robot("jvrc1"))


def test_a_foot_in_the_air_at_the_reference_is_calibrated_at_one_of_its_contacts(jvrc1) -> None:
    # a run has no standing frame: its most standing-like one is a flight phase, with the
    # left foot pointed down (its ankle -> toe line 70° below the horizontal, pointing back)
    motion = load_motion(RUN)
    contacts = foot_contacts(motion, MappingSettings())
    calibration = calibrate(motion, jvrc1, foot_contacts=contacts)
    reference = calibration.reference_frame
    for foot, contact in contacts.items():
        assert not contact[reference]
        assert contact[calibration.foot_reference_frames[foot]]


def test_locked_feet_of_a_run_point_where_the_runner_goes(jvrc1) -> None:
    targets = compute_targets(load_motion(RUN), jvrc1)
    pelvis = _yaw(targets.rotations["pelvis"])
    rest = jvrc1.rest_transforms
    for foot in ("left_foot", "right_foot"):
        rest_yaw = float(_yaw(np.asarray(rest[foot])[:3, :3]))
        for start, _ in intervals(targets.contacts[foot]):
            turn = _yaw(targets.rotations[foot][start]) - rest_yaw - pelvis[start]
            # the runner runs straight: a foot turned ~130° (the air-calibrated left foot) fails
            assert abs(np.angle(np.exp(1j * turn))) < np.radians(30.0), (foot, start)


def test_a_standing_reference_calibrates_both_feet_there(jvrc1) -> None:
    motion = load_motion(WALK)
    contacts = foot_contacts(motion, MappingSettings())
    with_contacts = calibrate(motion, jvrc1, foot_contacts=contacts)
    plain = calibrate(motion, jvrc1)
    assert set(with_contacts.foot_reference_frames.values()) == {with_contacts.reference_frame}
    for foot in contacts:
        np.testing.assert_allclose(
            with_contacts.orientation_offsets[foot], plain.orientation_offsets[foot]
        )
