"""Limits on real models: never exceeded with modulation, T grows where they bind, dampers hold."""

from __future__ import annotations

import numpy as np
import pytest
from ik_cases import crouched

from retarget.ik.constraints import SegmentSphereDamper
from retarget.ik.model import JointLimits, KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import FrameTask, PositionTask, PostureTask
from retarget.ik.timing import to_trajectory
from retarget.ik.tracking import PathSolution, track_path

FRAME_PERIOD = 1 / 30


def _hand_circle(model: KinematicModel, velocity_scale: float, control_period: float | None):
    """JVRC-1: feet fixed (level 1), pelvis fixed + right hand on a 0.94 m/s circle (level 2)."""
    lim = model.limits
    model.with_limits(JointLimits(lim.lower, lim.upper, lim.velocity * velocity_scale))
    q0 = crouched(model)
    model.update(q0)
    feet = [FrameTask(n, model, n) for n in ("l_ankle", "r_ankle")]
    pelvis = FrameTask("pelvis", model, "PELVIS_S")
    hand = PositionTask("right_hand", model, "r_wrist")
    posture = PostureTask("posture", model, model.joint_positions(q0), weight=1e-5)
    poses = {t.name: model.frame_pose(t.frame_id).homogeneous.copy() for t in feet + [pelvis]}
    start = model.frame_pose(hand.frame_id).translation.copy()
    angles = np.linspace(0.0, 4 * np.pi, 61)  # 2 loops, r = 0.15 m in 2 s: 0.94 m/s
    path = start + 0.15 * np.stack([0 * angles, np.cos(angles) - 1, np.sin(angles)], axis=1)

    def set_targets(k: int) -> None:
        for t in feet + [pelvis]:
            t.set_target(poses[t.name], poses[t.name])
        hand.set_target(path[k], path[k + 1])

    settings = SolverSettings(
        min_step_duration=FRAME_PERIOD, control_period=control_period, carry_rounding=True
    )
    if control_period is None:
        settings = SolverSettings(min_step_duration=FRAME_PERIOD)
    ik = PrioritizedIK(model, feet, [pelvis, hand, posture], settings=settings)
    solution = track_path(ik, q0, len(path) - 1, set_targets)
    return ik, solution


@pytest.fixture
def derated(jvrc1: KinematicModel):
    original = jvrc1.limits
    yield jvrc1
    jvrc1.with_limits(original)


def _velocity_ratio(model: KinematicModel, solution: PathSolution, Ts: float) -> float:
    traj = to_trajectory(
        model,
        solution,
        control_period=Ts,
        source_frame_period=FRAME_PERIOD,
        task_levels={},
        resample=True,
    )
    speed = np.abs(np.diff(traj.joint_positions, axis=0)) / np.diff(traj.times)[:, None]
    lim_ok = (traj.joint_positions >= traj.joint_lower_limits - 1e-6).all() and (
        traj.joint_positions <= traj.joint_upper_limits + 1e-6
    ).all()
    assert lim_ok
    return float((speed / traj.joint_velocity_limits).max())


def test_derated_limits_slow_the_motion_instead_of_leaving_the_path(derated) -> None:
    model = derated
    # continuous T, then the exact motion sampled on the 5 ms grid (the retargeting set-up)
    _, fast = _hand_circle(model, 1.0, None)
    _, slow = _hand_circle(model, 0.05, None)
    # rated limits: the clip's own pace; derated to 5 %: T rises where the limits bind
    assert np.median(fast.step_durations_qp) == pytest.approx(FRAME_PERIOD, rel=1e-6)
    assert slow.step_durations_qp.max() > 3 * FRAME_PERIOD
    assert slow.final_time > 1.5 * fast.final_time
    # ... and the hand stays on its path (the soft task does not give way)
    # (one linearised step per 3 cm of a 15 cm circle leaves ~2 mm of second-order remainder)
    assert np.median(slow.task_errors["right_hand.position"]) < 3e-3
    for name in ("l_ankle.position", "r_ankle.position"):
        assert slow.task_errors[name].max() < 1e-4
    assert _velocity_ratio(model, slow, 0.005) <= 1.0 + 1e-3
    assert not slow.fallback.any()


def test_modulation_factor_of_eq11(derated) -> None:
    from dataclasses import replace

    from retarget.ik.baselines import discretize

    ik, _ = _hand_circle(derated, 1.0, 0.005)
    settings = replace(ik.settings, carry_rounding=False)
    # T just below a tick boundary rounds down to n = 2: modulation scales Δq by n T_s / T
    ticks, duration, factor = discretize(0.0124, settings, ik.state)
    assert (ticks, duration, factor) == (2, pytest.approx(0.01), pytest.approx(0.01 / 0.0124))
    # without modulation Δq is kept, so the speed Δq / (n T_s) exceeds Δq / T
    assert discretize(0.0124, replace(settings, modulation=False), ik.state)[2] == 1.0


def test_segment_damper_keeps_the_security_distance(make_arm) -> None:
    model = make_arm([0.5, 0.5], velocity=2.0)
    q = np.array([0.0, 0.0])
    model.update(q)
    tip_task = PositionTask("tip", model, "tip", mask=(True, True, False))
    # drive the tip straight through a disc at (0.8, 0.3) of radius 0.1
    start = model.frame_pose(tip_task.frame_id).translation.copy()
    path = start + np.linspace(0, 1, 80)[:, None] * np.array([0.0, 0.6, 0.0])
    damper = SegmentSphereDamper(
        "obstacle", model, "link2", "tip", np.array([0.8, 0.3, 0.0]), 0.1, 0.1, 0.02, 0.5
    )
    ik = PrioritizedIK(
        model,
        [],
        [tip_task],
        inequalities=[damper],
        settings=SolverSettings(min_step_duration=0.01),
    )
    clearances = []

    def set_targets(k: int) -> None:
        tip_task.set_target(path[k], path[k + 1])

    solution = track_path(ik, q, len(path) - 1, set_targets)
    for qk in solution.configurations:
        model.update(qk)
        clearances.append(damper.distance(model))
    assert min(clearances) >= 0.02 - 1e-6
    assert min(clearances) < 0.05  # it did come close
    assert solution.step_durations_qp.max() > 0.01  # and slowed down near the obstacle
