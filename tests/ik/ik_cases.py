"""Shared set-ups of the IK tests on JVRC-1 (imported by the test modules, not collected)."""

from __future__ import annotations

import numpy as np

from retarget.ik.model import KinematicModel
from retarget.ik.solver import SolverSettings

FRAME_PERIOD = 1 / 30
#: The retargeting's solver settings that matter here (``retarget.pipeline.solver_settings``):
#: Newton corrections that extend the step, and a corrected midpoint for the output rows.
SETTINGS = SolverSettings(
    min_step_duration=FRAME_PERIOD,
    corrective_iterations=6,
    corrective_tolerance=1e-6,
    corrective_extends_time=True,
    corrective_converged_step=2e-3,
    midpoint_correction=True,
    level1_miss=1e-4,
    feedback="epsilon",
    max_joint_step=0.25,
    regularization=1e-2,
    position_limit_gain=0.95,
)


def crouched(model: KinematicModel) -> np.ndarray:
    """JVRC-1 standing with knees bent 0.6 rad, hips and ankles pitched -0.3 rad, pelvis 1 m up."""
    q = model.neutral_configuration()
    for name, value in (("R_KNEE", 0.6), ("L_KNEE", 0.6), ("R_HIP_P", -0.3), ("L_HIP_P", -0.3)):
        q[model.joint_q_index[model.joint_index(name)]] = value
    for name in ("R_ANKLE_P", "L_ANKLE_P"):
        q[model.joint_q_index[model.joint_index(name)]] = -0.3
    q[2] = 1.0
    return q
