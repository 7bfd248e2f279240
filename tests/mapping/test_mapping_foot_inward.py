"""Feet stand no further inward of the robot's hips than ``[weights] foot_inward`` lets them.

JVRC-1's thighs meet its pelvis where its hips turn the legs inwards past their reference (the
pelvis-thigh self-collision dampers hold the legs there, and the pelvis gave way); a performer
who puts a foot under the body's midline asks just that. ``MappingSettings.foot_inward`` keeps
each foot at most that far inward of its hip (in the pelvis heading); a robot sets it in its
``[weights]`` (``robot_mapping_settings``), which ``pipeline.targets.body_targets`` reads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget import body
from retarget.mapping.calibration import body_rotations, calibrate, heading_rotations
from retarget.mapping.legs import free_foot_targets
from retarget.mapping.rest import LEG_SIDES, hip_rest
from retarget.mapping.settings import MappingSettings, robot_mapping_settings
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, load_run_robot
from retarget.pipeline.targets import body_targets
from retarget.robot import body_dimensions

LAFAN1 = Path(__file__).resolve().parents[2] / "data/lafan1/lafan1_clip_3945f__bvhtools_test2.bvh"


def test_a_robot_sets_it_in_its_weights() -> None:
    assert robot_mapping_settings({"foot_inward": 0.03}).foot_inward == 0.03
    assert robot_mapping_settings({"pelvis": 1.0}).foot_inward is None
    assert robot_mapping_settings({}) == MappingSettings()


def _inward(inward: float | None) -> np.ndarray:
    """(2N,) how far each free foot target stands inward of its hip offset [m], JVRC-1, LAFAN1."""
    robot = body_dimensions(load_run_robot(RunOptions(robot="jvrc1")))
    motion = load_motion(LAFAN1, end=900)
    calibration = calibrate(motion, robot)
    rotations = body_rotations(motion, calibration)
    heading = heading_rotations(rotations[body.PELVIS])
    rest_hip, _ = hip_rest(robot)
    settings = MappingSettings(foot_inward=inward)
    free, _ = free_foot_targets(motion, robot, calibration, rotations, heading, rest_hip, settings)
    half_width = 0.5 * float(
        np.linalg.norm((rest_hip[body.LEFT_HIP] - rest_hip[body.RIGHT_HIP])[:2])
    )
    centre = (
        calibration.leg_scale
        * 0.5
        * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    )
    out = []
    for foot, (_, _, side_sign) in LEG_SIDES.items():
        relative = free[foot][0][:, :2] - centre[:, :2]
        offset = side_sign * np.einsum("ij,ij->i", relative, heading[:, :2, 1])
        out.append(half_width - offset)
    return np.concatenate(out)


def test_feet_stand_at_most_foot_inward_inside_the_hips() -> None:
    before = _inward(None)
    after = _inward(0.03)
    assert (before > 0.04).mean() > 0.01  # the performer's feet come under the midline
    assert after.max() < 0.03 + 1e-9
    np.testing.assert_allclose(after[before <= 0.03], before[before <= 0.03], atol=1e-12)


def test_body_targets_read_the_robots_foot_inward() -> None:
    options = RunOptions(robot="jvrc1")
    robot = load_run_robot(options)
    motion = load_motion(LAFAN1, end=300)
    robot.settings.weights.pop("foot_inward", None)
    free = body_targets(motion, robot, options)
    robot.settings.weights["foot_inward"] = 0.0
    held = body_targets(motion, robot, options)
    moved = max(np.abs(held.positions[f] - free.positions[f]).max() for f in body.FEET)
    assert moved > 1e-3
