"""Each method on tiny problems with known answers (planar arms generated in conftest)."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import PositionTask, PostureTask


def _one_link(make_arm, velocity: float) -> tuple[KinematicModel, PositionTask, np.ndarray]:
    model = make_arm([1.0], velocity=velocity)
    q = np.array([0.0])
    task = PositionTask("tip", model, "tip", mask=(False, True, False))
    return model, task, q


@pytest.mark.parametrize("velocity, expected_T", [(100.0, 0.01), (0.5, 0.1 / 0.5)])
def test_decoupled_step_duration_grows_exactly_when_velocity_limit_binds(
    make_arm, velocity: float, expected_T: float
) -> None:
    # Tip at (1, 0); ask for y = sin(0.1): a rotation of exactly 0.1 rad.
    model, task, q = _one_link(make_arm, velocity)
    task.set_target(np.zeros(3), np.array([0.0, np.sin(0.1), 0.0]))
    settings = SolverSettings(min_step_duration=0.01, corrective_solve=False)
    ik = PrioritizedIK(model, [task], settings=settings)
    res = ik.step(q)
    # one linearised step: J Δq = Δr → Δθ = sin(0.1) (J = [1] at θ = 0)
    assert res.increment[0] == pytest.approx(np.sin(0.1), rel=1e-9)
    expected = max(0.01, np.sin(0.1) / velocity)
    assert res.step_duration_qp == pytest.approx(expected, rel=1e-7)
    assert expected == pytest.approx(expected_T, rel=0.01)


def test_corrective_solve_removes_the_linearisation_remainder(make_arm) -> None:
    model, task, q = _one_link(make_arm, 100.0)
    target = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    task.set_target(np.array([1.0, 0.0, 0.0]), target)
    errors = {}
    for iterations in (0, 1, 2):
        settings = SolverSettings(
            min_step_duration=0.05,
            corrective_solve=iterations > 0,
            corrective_iterations=max(iterations, 1),
        )
        ik = PrioritizedIK(model, [task], settings=settings)
        res = ik.step(q)
        model.update(model.integrate(q, res.increment))
        errors[iterations] = abs(target[1] - model.frame_pose(task.frame_id).translation[1])
    assert errors[0] > 1e-3  # sin(sin 0.3) vs sin 0.3: the first-order remainder
    assert errors[1] < 1e-5  # Newton: quadratic convergence
    assert errors[2] < 1e-10


def test_corrective_solve_has_velocity_headroom_when_the_limit_binds(make_arm) -> None:
    # 0.3 rad at 1 rad/s: T is set by the velocity limit, yet the correction still fits.
    model, task, q = _one_link(make_arm, 1.0)
    target = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    task.set_target(np.array([1.0, 0.0, 0.0]), target)
    settings = SolverSettings(min_step_duration=0.01, corrective_iterations=2)
    ik = PrioritizedIK(model, [task], settings=settings)
    res = ik.step(q)
    assert res.step_duration_qp > 0.29  # limit-bound
    model.update(model.integrate(q, res.increment))
    assert abs(target[1] - model.frame_pose(task.frame_id).translation[1]) < 1e-10
    assert abs(res.increment[0]) <= 1.0 * res.step_duration * (1 + 1e-9)


def test_level1_met_to_solver_precision_while_level2_gives_way(make_arm) -> None:
    # 2-link arm: level 1 = tip position (fixes both joints), level 2 = a posture far away.
    model = make_arm([0.5, 0.5], velocity=10.0)
    q = np.array([0.3, 0.6])
    model.update(q)
    tip_id = model.frame_id("tip")
    tip = model.frame_pose(tip_id).translation.copy()
    tip_task = PositionTask("tip", model, "tip", mask=(True, True, False))
    target = tip + np.array([0.01, -0.02, 0.0])
    tip_task.set_target(tip, target)
    posture = PostureTask("posture", model, np.array([-1.0, 2.0]), weight=1.0)
    settings = SolverSettings(min_step_duration=0.01, corrective_iterations=2)
    ik = PrioritizedIK(model, [tip_task], [posture], settings=settings)
    res = ik.step(q)
    q1 = model.integrate(q, res.increment)
    model.update(q1)
    assert np.linalg.norm(model.frame_pose(tip_id).translation[:2] - target[:2]) < 1e-9
    assert np.linalg.norm(q1 - np.array([-1.0, 2.0])) > 1.0  # level 2 gave way
    assert not res.fallback


def test_infeasible_level1_falls_back_and_is_reported(make_arm) -> None:
    # Joint limited to ±0.2 rad: a tip target at 90° is infeasible even with free T.
    model = make_arm([1.0], velocity=1.0, limit=0.2)
    task = PositionTask("tip", model, "tip", mask=(True, True, False))
    q = np.array([0.0])
    task.set_target(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    ik = PrioritizedIK(model, [task], settings=SolverSettings(position_limit_gain=1.0))
    res = ik.step(q)
    assert res.fallback
    theta = q[0] + res.increment[0]
    assert -0.2 - 1e-9 <= theta <= 0.2 + 1e-9


def test_in_a_level1_fallback_the_heavier_task_gives_way_least(make_arm) -> None:
    """Two level-1 targets for one tip cannot both hold: the slack fallback weighs them by their
    task weights (retarget.problem.CONTACT_FALLBACK_WEIGHT keeps a standing foot in place)."""
    model = make_arm([0.5, 0.5], velocity=10.0)
    q = np.array([0.3, 0.6])
    model.update(q)
    tip = model.frame_pose(model.frame_id("tip")).translation.copy()
    heavy = PositionTask("heavy", model, "tip", mask=(True, True, False), weight=100.0)
    light = PositionTask("light", model, "tip", mask=(True, True, False))
    heavy.set_target(tip, tip + np.array([0.01, 0.0, 0.0]))
    light.set_target(tip, tip + np.array([-0.01, 0.0, 0.0]))
    ik = PrioritizedIK(model, [heavy, light], settings=SolverSettings(corrective_solve=False))
    res = ik.step(q)
    assert res.fallback
    model.update(model.integrate(q, res.increment))
    moved = model.frame_pose(model.frame_id("tip")).translation - tip
    assert moved[0] > 0.009  # the heavy task's target, within 1 % of its 10 mm move


def test_conventional_fixed_T_respects_limits_and_leaves_the_path(make_arm) -> None:
    model, task, q = _one_link(make_arm, 0.5)
    task.set_target(np.zeros(3), np.array([0.0, np.sin(0.1), 0.0]))
    ik = PrioritizedIK(
        model,
        [task],
        settings=SolverSettings(method="conventional", fixed_step_duration=0.05),
    )
    res = ik.step(q)
    assert res.step_duration_qp == 0.05
    assert abs(res.increment[0]) <= 0.5 * 0.05 + 1e-9  # velocity bound held
    assert abs(res.increment[0]) < np.sin(0.1) - 0.05  # so the path increment is not met


def test_pseudoinverse_matches_the_closed_form(make_arm) -> None:
    model = make_arm([0.5, 0.5], velocity=10.0)
    q = np.array([0.3, 0.6])
    model.update(q)
    tip = model.frame_pose(model.frame_id("tip")).translation.copy()
    task = PositionTask("tip", model, "tip", mask=(True, True, False), gain=0.0)
    step = np.array([0.01, -0.02, 0.0])
    task.set_target(tip, tip + step)
    ik = PrioritizedIK(
        model, [task], settings=SolverSettings(method="pseudoinverse", regularization=1.0)
    )
    res = ik.step(q)
    J = np.empty((2, 2))  # the tip's planar Jacobian, by central differences of pinocchio's FK
    for i, h in enumerate(np.eye(2) * 1e-6):
        ends = []
        for sign in (1.0, -1.0):
            model.update(q + sign * h)
            ends.append(model.frame_pose(task.frame_id).translation[:2].copy())
        J[:, i] = (ends[0] - ends[1]) / 2e-6
    np.testing.assert_allclose(res.increment, np.linalg.solve(J, step[:2]), atol=1e-7)


@pytest.mark.parametrize("backend", ["clarabel", "quadprog"])
def test_backends_agree_with_daqp(make_arm, backend: str) -> None:
    pytest.importorskip(backend)
    model = make_arm([0.5, 0.5, 0.5], velocity=0.5)
    q = np.array([0.3, 0.6, -0.4])
    model.update(q)
    tip = model.frame_pose(model.frame_id("tip")).translation.copy()
    x = PositionTask("xy", model, "tip", mask=(True, True, False))
    x.set_target(tip, tip + np.array([0.03, 0.02, 0.0]))
    results = {}
    for name in ("daqp", backend):
        ik = PrioritizedIK(
            model, [x], settings=SolverSettings(qp_solver=name, corrective_solve=False)
        )
        results[name] = ik.step(q)
    np.testing.assert_allclose(results[backend].increment, results["daqp"].increment, atol=1e-5)
    assert results[backend].step_duration_qp == pytest.approx(
        results["daqp"].step_duration_qp, rel=1e-4
    )


def test_unknown_backend_is_a_clear_error(make_arm) -> None:
    from retarget.errors import SolverError

    model = make_arm([1.0])
    task = PositionTask("tip", model, "tip")
    with pytest.raises(SolverError, match="not installed; installed: .*daqp"):
        PrioritizedIK(model, [task], settings=SolverSettings(qp_solver="nosuchsolver"))
