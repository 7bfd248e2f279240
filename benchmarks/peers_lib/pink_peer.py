"""pink (pin-pink): per-frame differential IK with FrameTasks, configuration and velocity limits.

Every source frame the frame tasks get that frame's targets, then ``ITERATIONS`` QPs are solved with
``dt`` = the frame period, each result integrated on the configuration (pink's usual loop, run a few
times per frame so that the tasks converge). pink's ``VelocityLimit`` bounds each *iteration's*
displacement by ``v_max · dt``; nothing bounds their sum over a frame. pink has no priority levels:
the feet are weighted tasks, 100 times the pelvis cost (``TaskCosts``).
"""

from __future__ import annotations

import time
from typing import Final

import numpy as np
import pinocchio as pin
from pink import Configuration, solve_ik
from pink.exceptions import NoSolutionFound
from pink.limits import ConfigurationLimit, VelocityLimit
from pink.tasks import FrameTask, PostureTask

from peers_lib.problem import (
    WARM_UP_ITERATIONS,
    WARM_UP_STEP,
    PeerProblem,
    PeerRun,
    limited_pinocchio_model,
)

#: QP solves per source frame.
ITERATIONS: Final = 3
#: Tikhonov damping on Δq [cost²]: mink's in the most used retargeter (0.5 against position costs of
#: 100), scaled to our unit costs.
DAMPING: Final = 5e-5
#: Backend QP solver (the fastest measured here, SPEC §1).
QP_SOLVER: Final = "daqp"


def _frame_tasks(problem: PeerProblem) -> dict[str, FrameTask]:
    return {
        body: FrameTask(
            problem.robot.frames[body],
            position_cost=problem.costs.of_body(body)[0],
            orientation_cost=problem.costs.of_body(body)[1],
        )
        for body in problem.task_bodies
    }


def solve_with_pink(problem: PeerProblem, *, iterations: int = ITERATIONS) -> PeerRun:
    """Track the clip's targets with pink.

    Args:
        problem: robot, targets, start configuration and costs.
        iterations: QP solves per source frame.

    Returns:
        One configuration per source frame.
    """
    model = limited_pinocchio_model(problem.robot)
    configuration = Configuration(model, model.createData(), problem.start_configuration)
    tasks = _frame_tasks(problem)
    posture = PostureTask(cost=problem.costs.posture)
    posture.set_target(np.asarray(problem.robot.reference_configuration, dtype=float))
    all_tasks = [*tasks.values(), posture]
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    dt = problem.frame_period
    out = np.empty((problem.frame_count, model.nq))
    failed = 0
    start = time.perf_counter()
    for frame in range(problem.frame_count):
        for body, task in tasks.items():
            task.set_target(pin.SE3(problem.target_transform(body, frame)))
        repeats = iterations + (WARM_UP_ITERATIONS if frame == 0 else 0)
        for iteration in range(repeats):
            step = WARM_UP_STEP if iteration < repeats - iterations else dt
            try:
                velocity = solve_ik(
                    configuration,
                    all_tasks,
                    step,
                    solver=QP_SOLVER,
                    damping=DAMPING,
                    limits=limits,
                    safety_break=False,
                )
            except NoSolutionFound:
                failed += 1
                break
            configuration.update(pin.integrate(model, configuration.q, velocity * step))
        out[frame] = configuration.q
    return PeerRun("pink", out, time.perf_counter() - start, failed)
