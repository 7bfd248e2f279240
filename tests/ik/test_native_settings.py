"""Settings beyond the retargeting ones in the compiled step: eq. 7's ``K e T`` feedback and the
floating base's velocity bound (``root_velocity_limit``), the same over given tables and over the
targets track_path records from the tasks; the root bound binds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from ik_cases import SETTINGS, crouched

from retarget.ik.model import KinematicModel
from retarget.ik.native_step import native_stepper
from retarget.ik.settings import SolverSettings
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PostureTask
from retarget.ik.tracking import PathSolution, track_path

STEPS = 20


def _path(
    model: KinematicModel, settings: SolverSettings, compiled: bool
) -> tuple[PathSolution, int]:
    """JVRC-1 lifting its left foot 10 cm up and forward, turning it 0.3 rad, over 20 steps."""
    q0 = crouched(model)
    model.update(q0)
    left, right = (FrameTask(n, model, n) for n in ("l_ankle", "r_ankle"))
    pelvis = FrameTask("pelvis", model, "PELVIS_S", mask=(True,) * 3 + (False,) * 3, weight=0.1)
    posture = PostureTask("posture", model, model.joint_positions(q0))
    tables = []
    for task, lift in ((left, 1.0), (right, 0.0), (pelvis, 0.5)):
        pose = model.frame_pose(task.frame_id)
        s = np.linspace(0.0, 1.0, STEPS + 1)
        p = np.asarray(pose.translation) + lift * np.outer(s, [0.1, 0.0, 0.1])
        R = np.array([pin.exp3(np.array([0.0, 0.0, 0.3 * lift * v])) @ pose.rotation for v in s])
        inc = np.hstack([np.diff(p, axis=0), [pin.log3(R[k + 1] @ R[k].T) for k in range(STEPS)]])
        tables.append((p, R, inc, [task]))

    def set_targets(k: int) -> None:
        for p, R, inc, tasks in tables:
            for task in tasks:
                task.set_target_increment(p[k], R[k], p[k + 1], R[k + 1], inc[k])

    solver = PrioritizedIK(model, [left, right], [pelvis, posture], settings=settings)
    stepper = native_stepper([solver], tables, []) if compiled else None  # type: ignore[arg-type]
    assert (stepper is not None) == compiled
    solution = track_path(solver, q0, STEPS, set_targets, native=stepper)
    return solution, 0 if stepper is None else stepper.native_steps


@pytest.mark.parametrize(
    "change",
    [
        {},
        {"feedback": "T"},
        {"root_velocity_limit": 0.05},
        {"feedback": "T", "root_velocity_limit": 0.05},
    ],
    ids=["retargeting", "feedback-T", "root-velocity", "both"],
)
def test_the_compiled_step_solves_these_settings_as_the_python_step(
    jvrc1: KinematicModel, change: dict[str, object]
) -> None:
    settings = replace(SETTINGS, **change)  # type: ignore[arg-type]
    python, _ = _path(jvrc1, settings, compiled=False)
    compiled, count = _path(jvrc1, settings, compiled=True)
    assert count == STEPS
    assert np.abs(python.configurations - compiled.configurations).max() < 1e-8
    np.testing.assert_allclose(compiled.step_durations, python.step_durations, rtol=1e-8)
    np.testing.assert_array_equal(compiled.qp_counts, python.qp_counts)
    np.testing.assert_array_equal(compiled.fallback, python.fallback)
    if "root_velocity_limit" in change:
        # the bound binds (the corrective solves, which have no root bound, add up to ~6 %)
        base_speed = np.abs(compiled.increments[:, :6]) / compiled.step_durations_qp[:, None]
        assert 0.049 < base_speed.max() <= 0.05 * 1.1
        assert compiled.step_durations.sum() > STEPS * SETTINGS.min_step_duration * 1.02


def test_a_posture_reference_changing_along_the_path_is_a_clear_error(
    jvrc1: KinematicModel,
) -> None:
    """track_path records the targets of every step for the compiled loop, which takes a fixed
    posture reference: one that moves is refused by name, not followed wrongly."""
    from retarget.errors import ConfigurationError

    q0 = crouched(jvrc1)
    jvrc1.update(q0)
    foot = FrameTask("l_ankle", jvrc1, "l_ankle")
    pose = jvrc1.frame_pose(foot.frame_id).homogeneous.copy()
    posture = PostureTask("posture", jvrc1, jvrc1.joint_positions(q0))

    def set_targets(k: int) -> None:
        foot.set_target(pose, pose)
        posture.set_target(jvrc1.joint_positions(q0) + 0.01 * k)

    solver = PrioritizedIK(jvrc1, [foot], [posture], settings=SETTINGS)
    with pytest.raises(ConfigurationError, match="posture 'posture': its reference changes"):
        track_path(solver, q0, 3, set_targets)
