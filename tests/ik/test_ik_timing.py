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


def test_so3_and_se3_exp_are_pinocchios_exponentials() -> None:
    """The entry-by-entry Rodrigues forms equal pinocchio's exp3 / exp6 (also below θ = 1e-8)."""
    import pinocchio as pin

    from retarget.ik.integration import se3_exp

    rng = np.random.default_rng(6)
    twists = rng.normal(size=(40, 6)) * 0.7
    twists[:5, 3:] *= 1e-10  # the series branch
    R, p = se3_exp(twists)
    for k, twist in enumerate(twists):
        M = pin.exp6(pin.Motion(twist[:3], twist[3:]))
        np.testing.assert_allclose(R[k], M.rotation, atol=1e-14)
        np.testing.assert_allclose(p[k], M.translation, atol=1e-14)
        np.testing.assert_allclose(so3_exp(twist[3:]), pin.exp3(twist[3:]), atol=1e-14)


@pytest.mark.parametrize("curved", [False, True])
def test_resampled_grid_rows_are_the_steps_motion_at_grid_times(
    jvrc1: KinematicModel, curved: bool
) -> None:
    """Each grid row of the compiled resampler is its step's start ⊕ the quadratic (or straight)
    tangent at that row's fraction of the step, joints clipped to their limits, the last row the
    final configuration; velocities are forward differences."""
    from retarget.ik.timing import resample_to_grid

    rng = np.random.default_rng(7)
    S, period = 5, 0.005
    durations = np.array([0.012, 0.004, 0.0, 0.021, 0.0075])
    increments = rng.normal(size=(S, jvrc1.nv)) * 0.05
    midpoints = 0.5 * increments + rng.normal(size=(S, jvrc1.nv)) * 0.01 if curved else None
    q = [jvrc1.neutral_configuration()]
    for s in range(S):
        q.append(jvrc1.integrate(q[-1], increments[s]))
    configurations = np.stack(q)
    times, base_p, base_q, joints, velocities = resample_to_grid(
        jvrc1, configurations, durations, period, midpoints=midpoints, increments=increments
    )
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    assert times.shape == (int(np.ceil(knots[-1] / period - 1e-9)) + 1,)
    lower, upper = jvrc1.limits.lower, jvrc1.limits.upper
    for k, t in enumerate(times[:-1]):
        s = min(int(np.searchsorted(knots, t, side="right")) - 1, S - 1)
        tau = min(max((t - knots[s]) / max(durations[s], 1e-300), 0.0), 1.0)
        tangent = tau * increments[s]
        if curved:
            tangent = 4 * tau * (1 - tau) * midpoints[s] + tau * (2 * tau - 1) * increments[s]
        expected = jvrc1.integrate(configurations[s], tangent)
        theta = expected[jvrc1.joint_q_index]
        if curved:
            theta = np.clip(theta, lower, upper)
        np.testing.assert_allclose(joints[k], theta, atol=1e-12)
        np.testing.assert_allclose(base_p[k], expected[:3], atol=1e-12)
        assert abs(abs(float(base_q[k] @ expected[3:7])) - 1.0) < 1e-12
    np.testing.assert_array_equal(joints[-1], configurations[-1, jvrc1.joint_q_index])
    np.testing.assert_allclose(base_p[-1], configurations[-1, :3], atol=1e-15)
    np.testing.assert_allclose(velocities[:-1], np.diff(joints, axis=0) / period, atol=1e-9)
    np.testing.assert_array_equal(velocities[-1], velocities[-2])
