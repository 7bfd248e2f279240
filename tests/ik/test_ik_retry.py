"""A step that falls back in its own solver may be solved again in another (``retry_modes``)."""

from __future__ import annotations

import numpy as np
from ik_cases import SETTINGS, crouched

from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PostureTask
from retarget.ik.tracking import track_path


def test_a_step_out_of_reach_is_kept_from_the_retry_solver(jvrc1: KinematicModel) -> None:
    q0 = crouched(jvrc1)
    jvrc1.update(q0)
    left, right = (FrameTask(n, jvrc1, n, gain=10.0) for n in ("l_ankle", "r_ankle"))
    posture = PostureTask("posture", jvrc1, jvrc1.joint_positions(q0), weight=1e-3)
    poses = {t.name: jvrc1.frame_pose(t.frame_id).homogeneous.copy() for t in (left, right)}
    far = poses["l_ankle"].copy()
    far[:3, 3] += [0.0, 2.0, 0.0]  # 2 m beside the right foot: out of the legs' reach

    def set_targets(k: int) -> None:
        left.set_target(far, far)
        right.set_target(poses["r_ankle"], poses["r_ankle"])

    strict = PrioritizedIK(jvrc1, [left, right], [posture], settings=SETTINGS)
    loose = PrioritizedIK(jvrc1, [right], [left, posture], settings=SETTINGS)
    modes = np.zeros(1, dtype=np.int64)
    alone = track_path([strict, loose], q0, 1, set_targets, step_modes=modes)
    assert alone.fallback.all()
    retried = track_path(
        [strict, loose], q0, 1, set_targets, step_modes=modes, retry_modes=np.ones(1, np.int64)
    )
    assert not retried.fallback.any()
    assert retried.task_errors["r_ankle.position"][-1] < 1e-6
    # no retry where none is given (-1)
    kept = track_path(
        [strict, loose], q0, 1, set_targets, step_modes=modes, retry_modes=np.full(1, -1)
    )
    assert kept.fallback.all()
