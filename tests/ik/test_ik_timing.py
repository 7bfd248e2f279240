"""Discrete time (eqs. 10-11), the output grid, and floating-base integration (eq. 14)."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.integration import (
    integrate_paper,
    matrix_to_quaternion,
    quaternion_to_matrix,
    so3_exp,
)
from retarget.ik.model import KinematicModel
from retarget.ik.timing import discretize_step, expand_to_grid


@pytest.mark.parametrize(
    "T, n",
    [(0.001, 1), (0.0074, 1), (0.0075, 1), (0.0076, 2), (0.0125, 2), (0.0126, 3), (0.035, 7)],
)
def test_eq10_rounds_to_the_nearest_tick_at_least_one(T: float, n: int) -> None:
    # (n-1)Ts + Ts/2 < T <= n Ts + Ts/2 with Ts = 5 ms
    assert discretize_step(T, 0.005) == n


def test_grid_fill_is_constant_velocity_and_hits_the_step_ends(make_arm) -> None:
    model = make_arm([0.5, 0.5], velocity=1.0)
    configurations = np.array([[0.0, 0.0], [0.1, -0.2], [0.1, -0.1]])
    ticks = np.array([4, 2])
    times, _, _, joints, velocities = expand_to_grid(model, configurations, ticks, 0.01)
    assert times.shape == (7,)
    np.testing.assert_allclose(np.diff(times), 0.01)
    np.testing.assert_allclose(joints[[0, 4, 6]], configurations, atol=1e-12)
    np.testing.assert_allclose(velocities[:4], [[2.5, -5.0]] * 4)
    np.testing.assert_allclose(velocities[4:6], [[0.0, 5.0]] * 2)


def test_floating_base_grid_interpolates_on_se3(jvrc1: KinematicModel) -> None:
    rng = np.random.default_rng(3)
    q0 = jvrc1.neutral_configuration()
    dq = rng.normal(size=jvrc1.nv) * 0.2
    q1 = jvrc1.integrate(q0, dq)
    times, base_p, base_q, _, _ = expand_to_grid(jvrc1, np.stack([q0, q1]), np.array([5]), 0.01)
    # middle row = q0 ⊕ (k/5) dq, exactly pinocchio's integration
    for k in range(6):
        qk = jvrc1.integrate(q0, dq * k / 5)
        np.testing.assert_allclose(base_p[k], qk[:3], atol=1e-12)
        assert abs(abs(float(base_q[k] @ qk[3:7])) - 1.0) < 1e-12


def test_quaternion_round_trip() -> None:
    rng = np.random.default_rng(4)
    R = so3_exp(rng.normal(size=(50, 3)) * 2.0)
    np.testing.assert_allclose(quaternion_to_matrix(matrix_to_quaternion(R)), R, atol=1e-12)


def test_eq14_and_pinocchio_integrate_agree_to_second_order(jvrc1: KinematicModel) -> None:
    rng = np.random.default_rng(5)
    q = jvrc1.neutral_configuration()
    q[3:7] = matrix_to_quaternion(so3_exp(np.array([0.3, -0.2, 0.5])))
    direction = rng.normal(size=jvrc1.nv)
    gaps = []
    for h in (1e-1, 1e-2, 1e-3):
        a = integrate_paper(jvrc1, q, h * direction)
        b = jvrc1.integrate(q, h * direction)
        gaps.append(np.linalg.norm(jvrc1.difference(a, b)))
    # first order identical, the gap is second order: 10x smaller step -> ~100x smaller gap
    assert gaps[0] > 1e-4
    assert gaps[1] / gaps[0] == pytest.approx(1e-2, rel=0.2)
    assert gaps[2] / gaps[1] == pytest.approx(1e-2, rel=0.2)
