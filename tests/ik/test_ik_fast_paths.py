"""The solver's fast paths give what the plain definitions give, on the real JVRC-1 model."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import FrameTask, PositionTask, PostureTask


def _pose(model: KinematicModel, frame_id: int, offset: float, angle: float) -> np.ndarray:
    pose = model.frame_pose(frame_id).homogeneous.copy()
    pose[:3, 3] += offset
    c, s = np.cos(angle), np.sin(angle)
    pose[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
    return pose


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
        # the feet's error to their half-way targets at q ⊕ tangent (the compiled rows)
        return float(np.abs(ik.compiled.rows(jvrc1.integrate(q, tangent), 1, 0.5).error).max())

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


def test_level1_beyond_the_trust_region_is_met_not_dropped(make_arm) -> None:
    """A level-1 move larger than max_joint_step widens the trust region instead of falling back."""

    model = make_arm([1.0], velocity=10.0)
    task = PositionTask("tip", model, "tip", mask=(False, True, False))
    task.set_target(np.zeros(3), np.array([0.0, np.sin(0.4), 0.0]))  # a 0.4 rad rotation
    settings = SolverSettings(min_step_duration=0.01, max_joint_step=0.25)
    res = PrioritizedIK(model, [task], settings=settings).step(np.array([0.0]))
    assert not res.fallback
    assert res.increment[0] > 0.38  # past the 0.25 rad trust region, on the target's way


def test_corrections_that_cannot_converge_are_reported(make_arm) -> None:
    """A target the linearised step reaches but the arm cannot (just beyond its length) is flagged."""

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
        ik = PrioritizedIK(model, [task], settings=settings)
        res = ik.step(q)
        left = float(
            np.linalg.norm(ik.errors_to_next(model.integrate(q, res.increment))["tip.position"])
        )
        assert left > 1e-3  # the arm cannot reach it
        flags[miss] = res.fallback
    assert flags == {None: False, 1e-4: True}
