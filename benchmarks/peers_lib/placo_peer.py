"""placo's KinematicsSolver: hard feet, soft hands and pelvis, joint and velocity limits.

placo's own vocabulary: the feet frame tasks are ``hard`` (equality constraints of its QP), the
pelvis, hands, torso and head tasks are ``soft`` with weights (the squares of ``TaskCosts``), a
soft joints task holds the standing posture, a small regularization task damps Δq, and the
solver's joint limits and velocity limits (``dt`` = the frame period) are on. Every source frame:
new targets, then ``ITERATIONS`` solves, each applied to the robot's state (``solve(True)``), as a
placo control loop does once per tick. As for the others, the velocity limit bounds each solve, not
a frame's total. A solve that fails (placo raises on an infeasible QP: hard feet that the limits do
not allow) keeps the previous state for the rest of that frame and is counted.

placo reads the URDF itself: it gets the geometry-free copy with the locked joints fixed
(``peers_lib.urdf``), so that its joints are ours.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
import placo

from peers_lib.problem import WARM_UP_ITERATIONS, WARM_UP_STEP, PeerProblem, PeerRun
from peers_lib.urdf import write_kinematic_urdf
from retarget.body import FEET, HANDS, HEAD, PELVIS, TORSO

IntArray = npt.NDArray[np.int64]

#: Solves per source frame.
ITERATIONS: Final = 3
#: Weight of placo's regularization task on Δq [-], as in placo's examples. Without it (only the
#: weak posture term) the hard feet were missed by up to 4 cm on G1 once the hands were added.
REGULARIZATION: Final = 1e-4


def _placo_robot(problem: PeerProblem, directory: Path) -> tuple[placo.RobotWrapper, IntArray]:
    """placo's robot with our operating limits, and the q index of each of our joints in it."""
    robot = problem.robot
    wrapper = placo.RobotWrapper(
        str(write_kinematic_urdf(robot, directory)), placo.Flags.ignore_collisions
    )
    limits = robot.model.limits
    names = robot.model.joint_names
    for i, name in enumerate(names):
        wrapper.set_joint_limits(name, float(limits.lower[i]), float(limits.upper[i]))
        wrapper.set_velocity_limit(name, float(limits.velocity[i]))
    model = wrapper.model
    index = np.array([model.joints[model.getJointId(n)].idx_q for n in names], dtype=np.int64)
    return wrapper, index


def solve_with_placo(problem: PeerProblem, *, iterations: int = ITERATIONS) -> PeerRun:
    """Track the clip's targets with placo's kinematics solver.

    Args:
        problem: robot, targets, start configuration and costs.
        iterations: solves per source frame.

    Returns:
        One configuration per source frame; frames where placo's QP failed keep the previous state
        and are counted.
    """
    with tempfile.TemporaryDirectory(prefix="peers-placo-") as tmp:
        wrapper, joint_q = _placo_robot(problem, Path(tmp))
    q0 = problem.start_configuration
    state = np.array(wrapper.state.q)
    state[:7] = q0[:7]
    ours = problem.robot.model.joint_q_index
    state[joint_q] = q0[ours]
    wrapper.state.q = state
    wrapper.update_kinematics()

    solver = placo.KinematicsSolver(wrapper)
    solver.mask_fbase(False)
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    solver.dt = problem.frame_period
    c = problem.costs
    frames = problem.robot.frames
    frame_tasks = {}
    orientation_tasks = {}
    for body in problem.task_bodies:
        target = problem.target_transform(body, 0)
        if body in FEET:
            task = solver.add_frame_task(frames[body], target)
            task.configure(body, "hard", 1.0, 1.0)
            frame_tasks[body] = task
        elif body in (PELVIS, *HANDS):
            task = solver.add_frame_task(frames[body], target)
            position, orientation = (
                (c.pelvis_position, c.pelvis_orientation)
                if body == PELVIS
                else (c.hand_position, c.hand_orientation)
            )
            task.configure(body, "soft", position**2, orientation**2)
            frame_tasks[body] = task
        elif body in (TORSO, HEAD):
            otask = solver.add_orientation_task(frames[body], target[:3, :3])
            otask.configure(body, "soft", c.upper_body_orientation**2)
            orientation_tasks[body] = otask
    posture = solver.add_joints_task()
    reference = np.asarray(problem.robot.reference_configuration, dtype=float)[ours]
    posture.set_joints(dict(zip(problem.robot.model.joint_names, reference.tolist(), strict=True)))
    posture.configure("posture", "soft", c.posture**2)
    solver.add_regularization_task(REGULARIZATION)

    out = np.empty((problem.frame_count, q0.size))
    failed = 0
    start = time.perf_counter()
    for frame in range(problem.frame_count):
        for body, ftask in frame_tasks.items():
            ftask.T_world_frame = problem.target_transform(body, frame)
        for body, otask in orientation_tasks.items():
            otask.R_world_frame = problem.targets.rotations[body][frame]
        repeats = iterations + (WARM_UP_ITERATIONS if frame == 0 else 0)
        for iteration in range(repeats):
            solver.dt = WARM_UP_STEP if iteration < repeats - iterations else problem.frame_period
            try:
                solver.solve(True)
            except RuntimeError:
                failed += 1
                break
            wrapper.update_kinematics()
        q = np.asarray(wrapper.state.q)
        out[frame, :7] = q[:7]
        out[frame, ours] = q[joint_q]
    return PeerRun("placo", out, time.perf_counter() - start, failed)
