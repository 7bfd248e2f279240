"""The solver's fast paths give what the plain definitions give, on the real JVRC-1 model."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.constraints import FramePointHeightDamper
from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import FrameTask, OrientationTask, PositionTask, PostureTask


def _pose(model: KinematicModel, frame_id: int, offset: float, angle: float) -> np.ndarray:
    pose = model.frame_pose(frame_id).homogeneous.copy()
    pose[:3, 3] += offset
    c, s = np.cos(angle), np.sin(angle)
    pose[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
    return pose


@pytest.mark.parametrize("fraction", [None, 0.5, 1.0])
def test_write_rows_matches_the_task_definitions(jvrc1: KinematicModel, fraction) -> None:
    q = jvrc1.neutral_configuration()
    jvrc1.update(q)
    fid = jvrc1.frame_id("l_ankle")
    tasks = [
        FrameTask("full", jvrc1, "l_ankle"),
        PositionTask("position", jvrc1, "l_ankle"),
        OrientationTask("orientation", jvrc1, "l_ankle"),
        FrameTask("masked", jvrc1, "l_ankle", mask=(True, False, True, False, False, True)),
    ]
    for task in tasks:
        task.set_target(_pose(jvrc1, fid, 0.01, 0.1), _pose(jvrc1, fid, 0.03, 0.3))
    posture = PostureTask("posture", jvrc1, np.full(len(jvrc1.joint_names), 0.1))
    posture.set_target(np.full(len(jvrc1.joint_names), 0.1), np.full(len(jvrc1.joint_names), 0.2))
    posture.observe(q)
    for task in [*tasks, posture]:
        J = np.full((task.dim + 2, jvrc1.nv), np.nan)
        e = np.full(task.dim + 2, np.nan)
        r = np.full(task.dim + 2, np.nan)
        task.write_rows(jvrc1, J, e, r, 1, fraction)
        expected_e = (
            task.compute_error(jvrc1)
            if fraction is None
            else task.compute_error_to_fraction(jvrc1, fraction)
        )
        np.testing.assert_allclose(J[1:-1], task.compute_jacobian(jvrc1), atol=1e-15)
        np.testing.assert_allclose(e[1:-1], expected_e, atol=1e-12)
        np.testing.assert_allclose(r[1:-1], task.path_increment(), atol=1e-15)
        # nothing outside the task's rows is touched
        assert np.isnan(J[[0, -1]]).all() and np.isnan(e[[0, -1]]).all()


@pytest.mark.parametrize("geometric", [False, True])
def test_sole_corner_rows_are_the_corner_height_jacobian(jvrc1: KinematicModel, geometric) -> None:
    q = jvrc1.neutral_configuration()
    q[3:7] = [0.05, -0.03, 0.02, 1.0]
    q[3:7] /= np.linalg.norm(q[3:7])
    jvrc1.update_placements(q)
    corners = np.array([[0.1, 0.05, -0.1], [0.1, -0.05, -0.1], [-0.1, 0.05, -0.1]])
    ankle = jvrc1.frame_pose(jvrc1.frame_id("l_ankle"))
    # the plane just below the lowest corner, so every corner is inside the influence distance
    plane = float((ankle.translation + corners @ ankle.rotation.T)[:, 2].min()) - 0.005
    damper = FramePointHeightDamper(
        "sole", jvrc1, "l_ankle", points=corners, plane_height=plane, geometric=geometric
    )
    jvrc1.update(q)
    rows = damper.compute(jvrc1)
    h0 = damper.heights(jvrc1)
    assert rows.A.shape == (3, jvrc1.nv)
    rng = np.random.default_rng(3)
    step = 1e-7
    for _ in range(4):
        dq = rng.normal(size=jvrc1.nv)
        jvrc1.update_placements(jvrc1.integrate(q, step * dq))
        rate = (damper.heights(jvrc1) - h0) / step
        # the rows are -J_z: A Δq ≤ ... bounds the corners' descent
        np.testing.assert_allclose(-rows.A @ dq, rate, atol=1e-5 * np.linalg.norm(dq))
    if geometric:
        np.testing.assert_allclose(rows.c, h0 - damper.security_distance, atol=1e-15)


@pytest.mark.parametrize("geometric", [False, True])
def test_a_weighted_sole_damper_scales_its_rows_by_the_root_of_its_weight(
    jvrc1: KinematicModel, geometric: bool
) -> None:
    """As a soft constraint a damper's slack then costs ``weight`` times more; the constraint
    itself (``A Δq ≤ b T + c``) is the same set."""
    q = jvrc1.neutral_configuration()
    jvrc1.update(q)
    corners = np.array([[0.1, 0.05, -0.1], [-0.1, -0.05, -0.1]])
    ankle = jvrc1.frame_pose(jvrc1.frame_id("l_ankle"))
    plane = float((ankle.translation + corners @ ankle.rotation.T)[:, 2].min()) - 0.005
    rows = {}
    for weight in (1.0, 9.0):
        damper = FramePointHeightDamper(
            "sole",
            jvrc1,
            "l_ankle",
            points=corners,
            plane_height=plane,
            security_distance=0.01,
            influence_distance=0.03,
            geometric=geometric,
            weight=weight,
        )
        rows[weight] = damper.compute(jvrc1)
    assert rows[1.0].A.shape == (2, jvrc1.nv)
    np.testing.assert_allclose(rows[9.0].A, 3.0 * rows[1.0].A, rtol=1e-14)
    np.testing.assert_allclose(rows[9.0].b, 3.0 * rows[1.0].b, rtol=1e-14)
    if geometric:
        np.testing.assert_allclose(rows[9.0].c, 3.0 * rows[1.0].c, rtol=1e-14)
    else:
        assert (rows[1.0].b < 0.0).all()  # below d_s: the corners must rise


def test_velocity_row_screening_finds_the_full_problems_optimum(jvrc1: KinematicModel) -> None:
    """The QP with only the velocity rows that bind equals the QP with all of them."""
    q = jvrc1.neutral_configuration()
    jvrc1.update(q)
    fid = jvrc1.frame_id("r_wrist")
    hand = FrameTask("hand", jvrc1, "r_wrist")
    foot = FrameTask("foot", jvrc1, "l_ankle")
    # a large, fast hand move: several arm joints hit their velocity limits, T grows
    hand.set_target(_pose(jvrc1, fid, 0.0, 0.0), _pose(jvrc1, fid, 0.15, 0.6))
    foot_pose = jvrc1.frame_pose(jvrc1.frame_id("l_ankle")).homogeneous.copy()
    foot.set_target(foot_pose)
    settings = SolverSettings(min_step_duration=1e-3, corrective_solve=False)
    screened = PrioritizedIK(jvrc1, [foot], [hand], settings=settings)
    full = PrioritizedIK(jvrc1, [foot], [hand], settings=settings)
    screened.state.velocity_watch[:] = False  # start with no velocity rows at all
    a = screened.step(q)
    full.state.velocity_watch[:] = True
    b = full.step(q)
    assert a.step_duration_qp > 1e-3  # a velocity limit binds
    assert a.qp_count > b.qp_count  # rows were added and the QP solved again
    np.testing.assert_allclose(a.increment, b.increment, atol=1e-7)
    assert a.step_duration_qp == pytest.approx(b.step_duration_qp, rel=1e-6)
    speed = np.abs(a.increment[jvrc1.joint_v_index]) / a.step_duration_qp
    assert (speed <= jvrc1.limits.velocity * (1.0 + 1e-6)).all()


def test_shortcut_midpoint_meets_level1_half_way(jvrc1: KinematicModel) -> None:
    """The Hermite midpoint (no kinematics pass) puts the standing feet where a Newton solve would."""
    q = jvrc1.neutral_configuration()
    bend = {"HIP_P": -0.4, "KNEE": 0.8, "ANKLE_P": -0.4}
    for i, name in enumerate(jvrc1.joint_names):
        for joint, angle in bend.items():
            if name.endswith(joint) and name[0] in "LR":
                q[jvrc1.joint_q_index[i]] = angle
    jvrc1.update(q)
    feet = [FrameTask(f, jvrc1, f) for f in ("l_ankle", "r_ankle")]
    for foot in feet:
        foot.set_target(jvrc1.frame_pose(foot.frame_id).homogeneous.copy())
    pelvis = FrameTask("pelvis", jvrc1, "PELVIS_S")
    fid = pelvis.frame_id
    # the body sways 2 cm forward, 2 cm down and turns 0.1 rad over the standing feet (one
    # frame of a brisk turn at 30 fps)
    goal = _pose(jvrc1, fid, 0.0, 0.1)
    goal[:3, 3] += [0.02, 0.0, -0.02]
    pelvis.set_target(jvrc1.frame_pose(fid).homogeneous.copy(), goal)
    settings = SolverSettings(
        min_step_duration=1 / 30,
        corrective_iterations=6,
        corrective_tolerance=1e-9,
        corrective_extends_time=True,
        midpoint_correction=True,
        feedback="epsilon",
    )
    ik = PrioritizedIK(jvrc1, feet, [pelvis], settings=settings)
    res = ik.step(q)
    assert res.midpoint is not None

    def level1_error(tangent: np.ndarray) -> float:
        jvrc1.update(jvrc1.integrate(q, tangent))
        return max(float(np.abs(f.compute_error_to_fraction(jvrc1, 0.5)).max()) for f in feet)

    chord = level1_error(0.5 * res.increment)
    newton = ik.correct(q, 0.5 * res.increment, None, fraction=0.5)
    assert newton is not None
    assert chord > 1e-4  # the straight midpoint misses the standing feet by a visible amount
    shortcut = level1_error(res.midpoint)
    # both are one linearised correction: ~1 % of the chord error is left by either
    assert shortcut < 2e-2 * chord
    assert shortcut < 1.2 * level1_error(0.5 * res.increment + newton)


def test_nominal_pace_closed_form_is_the_qp_optimum(jvrc1: KinematicModel) -> None:
    """A step far from every limit is solved without the QP, and the QP agrees with it."""
    q = jvrc1.neutral_configuration()
    lim = jvrc1.limits
    q[jvrc1.joint_q_index] = 0.5 * (lim.lower + lim.upper)  # every joint mid-range
    jvrc1.update(q)
    foot = FrameTask("foot", jvrc1, "l_ankle")
    foot.set_target(jvrc1.frame_pose(foot.frame_id).homogeneous.copy())
    hand = FrameTask("hand", jvrc1, "r_wrist")
    fid = hand.frame_id
    hand.set_target(_pose(jvrc1, fid, 0.0, 0.0), _pose(jvrc1, fid, 0.005, 0.01))
    posture = PostureTask("posture", jvrc1, jvrc1.joint_positions(q), weight=1e-3)
    settings = SolverSettings(min_step_duration=1 / 30, corrective_solve=False, feedback="epsilon")
    closed = PrioritizedIK(jvrc1, [foot], [hand, posture], settings=settings)
    a = closed.step(q)  # the closed form: T is ε exactly
    assert a.qp_count == 1 and a.step_duration_qp == 1 / 30
    qp = PrioritizedIK(jvrc1, [foot], [hand, posture], settings=settings)
    qp.state.try_nominal = False  # the carried state sends the step to the QP
    b = qp.step(q)
    np.testing.assert_allclose(a.increment, b.increment, atol=1e-8)
    assert b.step_duration_qp == pytest.approx(1 / 30, rel=1e-9)
    assert qp.state.try_nominal  # at the nominal pace: the closed form is tried next time


def test_bounded_closed_form_correction_holds_joints_at_their_bounds(
    jvrc1: KinematicModel,
) -> None:
    q = jvrc1.neutral_configuration()
    jvrc1.update(q)
    foot = FrameTask("foot", jvrc1, "l_ankle")
    ik = PrioritizedIK(jvrc1, [foot], settings=SolverSettings())
    J = foot.compute_jacobian(jvrc1)
    error = np.array([0.002, -0.001, 0.003, 0.01, -0.004, 0.002])
    free = ik._min_norm_within_bounds(
        J, error, np.full(ik._v_index.size, -1.0), np.full(ik._v_index.size, 1.0)
    )
    assert free is not None
    moving = np.argsort(-np.abs(free[ik._v_index]))[:2]  # the two joints that move most
    lower = np.full(ik._v_index.size, -1.0)
    upper = np.full(ik._v_index.size, 1.0)
    for j in moving:  # bounds that cut each of them to a third of its free move
        value = free[ik._v_index[j]] / 3.0
        lower[j], upper[j] = min(value, 0.0), max(value, 0.0)
    delta = ik._min_norm_within_bounds(J, error, lower, upper)
    assert delta is not None
    np.testing.assert_allclose(J @ delta, error, atol=1e-12)
    dj = delta[ik._v_index]
    assert (dj >= lower - 1e-9).all() and (dj <= upper + 1e-9).all()
    np.testing.assert_allclose(dj[moving], free[ik._v_index][moving] / 3.0, rtol=1e-9)


def test_level1_beyond_the_trust_region_is_met_not_dropped(make_arm) -> None:
    """A level-1 move larger than max_joint_step widens the trust region instead of falling back."""
    from retarget.ik.tasks import PositionTask

    model = make_arm([1.0], velocity=10.0)
    task = PositionTask("tip", model, "tip", mask=(False, True, False))
    task.set_target(np.zeros(3), np.array([0.0, np.sin(0.4), 0.0]))  # a 0.4 rad rotation
    settings = SolverSettings(min_step_duration=0.01, max_joint_step=0.25)
    res = PrioritizedIK(model, [task], settings=settings).step(np.array([0.0]))
    assert not res.fallback
    assert res.increment[0] > 0.38  # past the 0.25 rad trust region, on the target's way


def test_corrections_that_cannot_converge_are_reported(make_arm) -> None:
    """A target the linearised step reaches but the arm cannot (just beyond its length) is flagged."""
    from retarget.ik.tasks import PositionTask

    model = make_arm([0.5, 0.5], velocity=10.0)
    q = np.array([0.3, 0.6])
    task = PositionTask("tip", model, "tip", mask=(True, True, False))
    model.update(q)
    here = model.frame_pose(task.frame_id).translation.copy()
    beyond = here / np.linalg.norm(here) * 1.02  # 2 cm past full extension
    task.set_target(here, beyond)
    flags = {}
    for miss in (None, 1e-4):
        settings = SolverSettings(
            min_step_duration=0.01,
            corrective_iterations=6,
            corrective_extends_time=True,
            corrective_converged_step=2e-3,
            level1_miss=miss,
        )
        res = PrioritizedIK(model, [task], settings=settings).step(q)
        model.update(model.integrate(q, res.increment))
        left = float(np.linalg.norm(task.compute_error_to_next(model)))
        assert left > 1e-3  # the arm cannot reach it
        flags[miss] = res.fallback
    assert flags == {None: False, 1e-4: True}
