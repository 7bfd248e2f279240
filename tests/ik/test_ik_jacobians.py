"""Task Jacobians against finite differences of the task errors, on the real JVRC-1 model."""

from __future__ import annotations

import numpy as np

from retarget.ik.model import KinematicModel
from retarget.ik.tasks import FrameTask, PostureTask


def _random_configuration(model: KinematicModel, rng: np.random.Generator) -> np.ndarray:
    q = model.neutral_configuration()
    lim = model.limits
    q[model.joint_q_index] = rng.uniform(
        0.8 * lim.lower + 0.2 * lim.upper, 0.2 * lim.lower + 0.8 * lim.upper
    )
    q[:3] = rng.normal(size=3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    return q


def test_frame_task_jacobian_matches_finite_differences(jvrc1: KinematicModel) -> None:
    rng = np.random.default_rng(0)
    for frame in ("l_ankle", "r_wrist", "PELVIS_S"):
        task = FrameTask(frame, jvrc1, frame)
        q = _random_configuration(jvrc1, rng)
        jvrc1.update(q)
        # a target near the current pose, so the rotation log is well inside its domain
        target = jvrc1.frame_pose(task.frame_id).homogeneous.copy()
        target[:3, 3] += 0.01
        task.set_target(target)
        e0 = task.compute_error(jvrc1)
        J = task.compute_jacobian(jvrc1)
        h = 1e-6
        for _ in range(5):
            dq = rng.normal(size=jvrc1.nv)
            jvrc1.update(jvrc1.integrate(q, h * dq))
            e1 = task.compute_error(jvrc1)
            # e = x_d ⊖ x(q): de/dt = -J q̇ (to first order, small error)
            np.testing.assert_allclose((e0 - e1) / h, J @ dq, atol=2e-4 * np.linalg.norm(dq))
            jvrc1.update(q)


def test_posture_task_jacobian_is_the_joint_selection(jvrc1: KinematicModel) -> None:
    rng = np.random.default_rng(1)
    q = _random_configuration(jvrc1, rng)
    task = PostureTask("posture", jvrc1, np.zeros(len(jvrc1.joint_names)))
    task.observe(q)
    e0 = task.compute_error(jvrc1)
    dq = rng.normal(size=jvrc1.nv)
    task.observe(jvrc1.integrate(q, 1e-6 * dq))
    e1 = task.compute_error(jvrc1)
    np.testing.assert_allclose((e0 - e1) / 1e-6, task.compute_jacobian(jvrc1) @ dq, atol=1e-6)
