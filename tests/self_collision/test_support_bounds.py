"""The support tables that prove two links apart where their capsules overlap
(``retarget.quality.support_bounds``, the capsule check's separating-axis bound)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from retarget.capsules import robot_capsules
from retarget.quality.capsule_check import (
    CONTACT_TOLERANCE,
    SEPARATION_TOLERANCE,
    check_capsule_contacts,
)
from retarget.quality.self_collision import measure_self_collision
from retarget.quality.support_bounds import support_bounds, support_table
from retarget.robot import Robot, load_robot
from retarget.trajectory import Trajectory

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "quality"))
from quality_cases import trajectory_of  # noqa: E402


@pytest.fixture(scope="module")
def jvrc1() -> Robot:
    return load_robot("jvrc1")


def test_the_bound_is_above_the_support_and_near_it() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(size=(400, 3)) * [0.05, 0.04, 0.12] + [0.01, -0.02, -0.1]
    centre = np.array([0.0, 0.0, -0.1])
    table = support_table(points, centre)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    exact = np.max((points - centre) @ directions.T, axis=0)
    bound = support_bounds(table, directions)
    extent = np.linalg.norm(points - centre, axis=1).max()
    assert (bound >= exact - 1e-12).all()
    assert (bound - exact).max() <= 0.05 * extent
    assert np.percentile(bound - exact, 99) <= 0.025 * extent
    # along a grid direction the bound is the support itself
    axis = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(
        support_bounds(table, axis), np.max((points - centre) @ axis.T, axis=0), atol=1e-12
    )


def test_the_stored_tables_bound_every_links_geometry(jvrc1: Robot) -> None:
    """The tables in capsules.json (rounded up) bound every vertex of the exact check's shapes
    (the shapes' points: mesh vertices, primitives' bounding-box corners)."""
    from retarget.quality.collision_model import collision_model

    fitted = robot_capsules(jvrc1)
    assert fitted.supports.keys() == fitted.capsules.keys()
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(2000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    for name, geometry in collision_model(jvrc1).links.items():
        points = np.vstack([s.points() for s in geometry.shapes])
        centre = fitted.capsules[name].segment.mean(axis=0)
        exact = np.max((points - centre) @ directions.T, axis=0)
        # within the check's tolerance: the stored capsule ends are rounded to 1 um
        bound = support_bounds(fitted.supports[name], directions)
        assert (bound >= exact - SEPARATION_TOLERANCE).all(), name


def _legs_rolled_inward(robot: Robot, rows: int, roll: float) -> Trajectory:
    """``rows`` output rows of JVRC-1's reference with both hip rolls turned inward from 0 to
    ``roll`` [rad]."""
    names = list(robot.model.joint_names)
    configurations = np.tile(robot.reference_configuration, (rows, 1))
    for joint, sign in (("L_HIP_R", -1.0), ("R_HIP_R", 1.0)):
        column = robot.model.joint_q_index[names.index(joint)]
        configurations[:, column] += sign * np.linspace(0.0, roll, rows)
    return trajectory_of(robot, configurations)


def test_feet_standing_close_overlap_as_capsules_and_are_apart(jvrc1: Robot) -> None:
    """JVRC-1 with its legs rolled inward up to 0.05 rad: its feet (flat boxes in 75 mm capsules)
    stand so close that their capsules overlap by more than the contact tolerance (before the
    proof, the check found such rows in contact, as on Bandai's "byebye" before the feet were kept
    apart); the boxes are apart, on the exact meshes as here."""
    trajectory = _legs_rolled_inward(jvrc1, rows=20, roll=0.05)
    check = check_capsule_contacts(jvrc1, trajectory)
    feet = check.pairs[("L_ANKLE_P_S", "R_ANKLE_P_S")]
    assert feet.min_distance < -CONTACT_TOLERANCE
    assert feet.rows_in_contact == 0 and feet.margin > 0.0
    assert not check.contact_rows.any()
    assert not measure_self_collision(jvrc1, None, trajectory).contact_rows.any()
    reference = check_capsule_contacts(jvrc1, trajectory, compiled=False)
    np.testing.assert_allclose(check.margins, reference.margins, rtol=0, atol=1e-9)


def test_an_exact_contact_is_a_contact_of_the_check(jvrc1: Robot) -> None:
    """The legs rolled inward through each other: every row where the exact shapes meet is in
    contact for the check, on the compiled and the numpy path alike."""
    trajectory = _legs_rolled_inward(jvrc1, rows=60, roll=0.35)
    check = check_capsule_contacts(jvrc1, trajectory)
    exact = measure_self_collision(jvrc1, None, trajectory)
    assert exact.contact_rows.any() and not exact.contact_rows.all()
    assert (check.contact_rows | ~exact.contact_rows).all()
    reference = check_capsule_contacts(jvrc1, trajectory, compiled=False)
    np.testing.assert_array_equal(check.contact_rows, reference.contact_rows)
    np.testing.assert_allclose(check.margins, reference.margins, rtol=0, atol=1e-9)
