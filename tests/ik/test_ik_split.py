"""A step the output rows cannot follow is solved again as sub-steps (``track_path(split_bend=)``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from ik_cases import FRAME_PERIOD, SETTINGS, crouched

from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PostureTask
from retarget.ik.timing import resample_to_grid
from retarget.ik.tracking import PathSolution, track_path


def _touch_down(model: KinematicModel, split_bend: float | None) -> tuple[PathSolution, float]:
    """JVRC-1 standing on its right foot; the left foot's target (hard, 6-D) is its pose turned
    0.2 rad about +Z, as a swing arriving off its lock: one step. Returns the solution and how far
    the standing foot leaves its pose on the output rows [m]."""
    q0 = crouched(model)
    model.update(q0)
    feet = [FrameTask(n, model, n, gain=10.0) for n in ("l_ankle", "r_ankle")]
    pelvis = FrameTask("pelvis", model, "PELVIS_S", gain=30.0)
    posture = PostureTask("posture", model, model.joint_positions(q0), weight=1e-3)
    poses = {t.name: model.frame_pose(t.frame_id).homogeneous.copy() for t in feet + [pelvis]}
    landing = poses["l_ankle"].copy()
    landing[:3, :3] = pin.rpy.rpyToMatrix(0.0, 0.0, 0.2) @ landing[:3, :3]

    def set_targets(k: int) -> None:
        for t in feet[1:] + [pelvis]:
            t.set_target(poses[t.name], poses[t.name])
        feet[0].set_target(landing, landing)

    ik = PrioritizedIK(model, feet, [pelvis, posture], settings=SETTINGS)
    solution = track_path(
        ik,
        q0,
        1,
        set_targets,
        min_step_durations=np.array([FRAME_PERIOD]),
        split_bend=split_bend,
    )
    assert solution.midpoints is not None
    _, base_p, base_q, joints, _ = resample_to_grid(
        model, solution.configurations, solution.step_durations, 0.005, solution.midpoints
    )
    drift = 0.0
    for p, quat, theta in zip(base_p, base_q, joints, strict=True):
        model.update_placements(np.concatenate([p, quat, theta]))
        pose = model.frame_pose(feet[1].frame_id)
        drift = max(drift, float(np.linalg.norm(pose.translation - poses["r_ankle"][:3, 3])))
    return solution, drift


@pytest.mark.parametrize("split", [False, True])
def test_a_touch_down_caught_up_in_one_step_is_split_so_the_standing_foot_stays(
    jvrc1: KinematicModel, split: bool
) -> None:
    """Caught up in one step the turn bends the step (its corrected midpoint 0.05 rad off the
    straight one) and the output rows leave the standing foot 17 mm off its pose; as sub-steps,
    the landing foot turning from where it is, under 0.1 mm."""
    solution, drift = _touch_down(jvrc1, 0.02 if split else None)
    assert not solution.fallback.any()
    if not split:
        assert solution.steps is None
        assert drift > 5e-3
        return
    assert solution.steps is not None and solution.steps.size > 1
    np.testing.assert_array_equal(solution.steps, 0)
    assert solution.min_step_durations is not None
    np.testing.assert_allclose(solution.min_step_durations, FRAME_PERIOD / solution.steps.size)
    assert solution.step_durations.shape == solution.steps.shape
    assert solution.configurations.shape[0] == solution.steps.size + 1
    for errors in solution.task_errors.values():
        assert errors.shape == solution.steps.shape
    assert solution.task_errors["l_ankle.orientation"][-1] < 1e-6  # landed on the turned pose
    assert drift < 1e-4
