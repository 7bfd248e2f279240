"""The report's ``self_collision`` fields agree with each other and with the exact check (issue 17
item 3): ``min_distance_mm`` is negative exactly when some sample is in contact, ``deepest_mm`` is
its depth, on the capsule check of every run and on the exact-mesh measure alike.

JVRC-1 standing in its reference pose: its pelvis and hip-yaw capsules overlap by 30 mm (their
meshes 11 mm apart), which the pair's damper allows; before, the report gave a negative
``min_distance_mm`` with no pair in contact. Its left leg swung inward through the right one: both
checks see the legs meet.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from retarget.quality.capsule_check import REPORTED_WITHIN, check_capsule_contacts
from retarget.quality.self_collision import measure_self_collision
from retarget.robot import Robot, load_robot

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "quality"))
from quality_cases import trajectory_of  # noqa: E402

ROWS = 40


@pytest.fixture(scope="module")
def jvrc1() -> Robot:
    return load_robot("jvrc1")


def _standing(robot: Robot) -> np.ndarray:
    return np.tile(robot.reference_configuration, (ROWS, 1))


def _crossing(robot: Robot) -> np.ndarray:
    names = list(robot.model.joint_names)
    column = robot.model.joint_q_index[names.index("L_HIP_R")]
    rows = _standing(robot)
    rows[:, column] = np.linspace(
        rows[0, column], robot.model.limits.lower[names.index("L_HIP_R")], ROWS
    )
    return rows


def _consistent(section: dict[str, object]) -> None:
    """The fields of one ``self_collision`` section agree with each other."""
    least = section["min_distance_mm"]
    assert isinstance(least, float)
    in_contact = section["samples_in_contact"]
    assert isinstance(in_contact, int)
    assert (in_contact > 0) == (section["pairs_in_contact"] > 0)  # type: ignore[operator]
    assert section["deepest_mm"] == pytest.approx(max(0.0, -least))
    assert (section["deepest_pair"] is not None) == (in_contact > 0)
    assert isinstance(section["measure"], str) and section["measure"]


def test_overlap_a_damper_allows_is_not_a_negative_distance(jvrc1: Robot) -> None:
    trajectory = trajectory_of(jvrc1, _standing(jvrc1))
    check = check_capsule_contacts(jvrc1, trajectory)
    section = check.to_report()
    _consistent(section)
    assert section["min_capsule_clearance_mm"] < -20.0  # type: ignore[operator]
    assert section["samples_in_contact"] == 0
    assert 0.0 <= section["min_distance_mm"] <= REPORTED_WITHIN * 1e3  # type: ignore[operator]
    exact = measure_self_collision(jvrc1, None, trajectory).to_report()
    _consistent(exact)
    assert exact["samples_in_contact"] == 0 and exact["min_distance_mm"] >= 0.0  # type: ignore[operator]


def test_legs_through_each_other_are_negative_in_both_checks(jvrc1: Robot) -> None:
    trajectory = trajectory_of(jvrc1, _crossing(jvrc1))
    check = check_capsule_contacts(jvrc1, trajectory)
    section = check.to_report()
    _consistent(section)
    assert section["samples_in_contact"] > 0 and section["min_distance_mm"] < 0.0  # type: ignore[operator]
    # the row margins say the same as the rows in contact
    np.testing.assert_array_equal(check.margins < 0.0, check.contact_rows)
    # each listed pair: its distance beyond its own threshold (larger where the links are proven
    # apart), negative exactly when in contact
    for pair in section["pairs"]:  # type: ignore[attr-defined]
        assert pair["min_distance_mm"] >= (
            pair["capsule_clearance_mm"] - pair["contact_below_mm"] - 1e-9
        )
        assert (pair["min_distance_mm"] < 0.0) == (pair["samples_in_contact"] > 0)
    exact = measure_self_collision(jvrc1, None, trajectory).to_report()
    _consistent(exact)
    assert exact["samples_in_contact"] > 0 and exact["min_distance_mm"] < 0.0  # type: ignore[operator]
    # a mesh contact is a capsule contact: the capsules cover the meshes
    assert section["samples_in_contact"] >= exact["samples_in_contact"]  # type: ignore[operator]
