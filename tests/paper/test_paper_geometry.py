"""The planar arm and the geometry helpers of the scenarios, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.paper import (
    END_EFFECTOR_FRAME,
    PLANAR4_URDF,
    VERTICAL_JOINT_FRAME,
    PaperSetup,
    bezier_curve,
    desired_path,
    distance_to_polyline,
    frame_positions,
    load_arm,
    segment_circle_clearance,
)


def test_planar4_urdf_is_a_planar_four_link_arm(setup: PaperSetup) -> None:
    model = load_arm(setup, setup.velocity_limits)
    assert PLANAR4_URDF.is_file()
    assert model.joint_names == ("joint1", "joint2", "joint3", "joint4")
    assert not model.floating_base
    np.testing.assert_allclose(model.limits.velocity, 0.5)
    np.testing.assert_allclose(model.limits.upper, np.pi)
    q = np.array(
        [[0.0, 0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0, 0.0], [0.0, np.pi / 2, 0.0, -np.pi / 2]]
    )
    points = frame_positions(
        model, q, ["joint2", VERTICAL_JOINT_FRAME, "joint4", END_EFFECTOR_FRAME]
    )
    np.testing.assert_allclose(points[0, :, 0], [0.5, 1.0, 1.5, 2.0], atol=1e-12)
    np.testing.assert_allclose(points[1, :, 1], [0.5, 1.0, 1.5, 2.0], atol=1e-12)
    np.testing.assert_allclose(points[2, -1], [1.0, 1.0, 0.0], atol=1e-12)
    assert np.all(points[:, :, 2] == 0.0)  # the arm stays in the x-y plane


def test_start_configuration_matches_the_documented_points(setup: PaperSetup) -> None:
    model = load_arm(setup, setup.velocity_limits)
    q0 = np.asarray(setup.start_configuration)[None, :]
    joint3, end_effector = frame_positions(model, q0, [VERTICAL_JOINT_FRAME, END_EFFECTOR_FRAME])[0]
    np.testing.assert_allclose(joint3[:2], [0.642, 0.661], atol=5e-4)
    np.testing.assert_allclose(end_effector[:2], [1.430, 0.121], atol=5e-4)


def test_bezier_curve_ends_and_midpoint() -> None:
    control = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0], [4.0, 0.0]])
    curve = bezier_curve(control, 5)
    np.testing.assert_allclose(curve[0], control[0])
    np.testing.assert_allclose(curve[-1], control[-1])
    # cubic at u = 1/2: (P0 + 3 P1 + 3 P2 + P3) / 8
    np.testing.assert_allclose(
        curve[2], (control[0] + 3 * control[1] + 3 * control[2] + control[3]) / 8
    )


def test_desired_path_starts_at_the_end_effector(setup: PaperSetup) -> None:
    path = desired_path(setup)
    assert path.shape == (setup.sample_count, 3)
    np.testing.assert_allclose(path[0, :2], [1.430, 0.121], atol=5e-4)
    np.testing.assert_allclose(path[-1, :2], setup.control_points[-1])
    spacing = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert 1.4e-3 < spacing.min() < spacing.max() < 2.8e-3
    assert spacing.sum() == pytest.approx(1.215, abs=1e-3)


def test_distance_to_polyline_against_known_points() -> None:
    polyline = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    points = np.array(
        [
            [0.5, 0.3, 0.0],  # above the first segment
            [2.0, 0.5, 0.0],  # right of the second segment
            [-1.0, -1.0, 0.0],  # beyond the first vertex
            [1.0, 0.5, 0.0],  # on the path
        ]
    )
    np.testing.assert_allclose(
        distance_to_polyline(points, polyline), [0.3, 1.0, np.sqrt(2.0), 0.0], atol=1e-15
    )


def test_distance_to_polyline_matches_dense_sampling() -> None:
    rng = np.random.default_rng(7)
    polyline = np.cumsum(rng.normal(size=(30, 3)), axis=0)
    points = rng.normal(scale=3.0, size=(50, 3))
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    dense = np.concatenate(
        [a + t * (b - a) for a, b in zip(polyline[:-1], polyline[1:], strict=True)]
    )
    brute = np.linalg.norm(points[:, None] - dense[None], axis=2).min(axis=1)
    exact = distance_to_polyline(points, polyline)
    assert np.all(exact <= brute + 1e-12)
    np.testing.assert_allclose(exact, brute, atol=5e-3)


def test_segment_circle_clearance_cases() -> None:
    starts = np.array([[0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    ends = np.array([[3.0, 1.0, 0.0], [3.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    clearance = segment_circle_clearance(starts, ends, np.zeros(3), 0.25)
    # interior closest point, closest end point, segment through the circle
    np.testing.assert_allclose(clearance, [0.75, 1.75, -0.25], atol=1e-15)
