"""mink (MuJoCo) used the way the most used retargeting tool uses it.

That tool loads the robot into MuJoCo, gives mink one ``FrameTask`` per mapped body, a
``ConfigurationLimit`` and (optionally) a ``VelocityLimit``, and for every source frame solves QPs
until the summed task error falls by less than 1e-3 or ``MAX_ITERATIONS`` is reached, integrating
each result with ``dt``. Here ``dt`` is the frame period, the limits are the robot's operating
limits (the same ones every method is checked against), and the feet are weighted tasks (100 times
the pelvis cost). As with pink, the velocity limit bounds each iteration, not a frame's total.

The MuJoCo model is compiled from a geometry-free copy of the URDF (``peers_lib.urdf``) with a free
joint added at the root link and static bodies kept (robot frames such as G1's rubber hands are
fixed links).
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from typing import Final

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from peers_lib.problem import WARM_UP_ITERATIONS, WARM_UP_STEP, PeerProblem, PeerRun
from peers_lib.urdf import kinematic_urdf_text
from retarget.robot import Robot

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Most QP solves per source frame (the tool's ``max_iter``).
MAX_ITERATIONS: Final = 10
#: Stop iterating a frame when the task error falls by less than this [m, rad] (the tool's rule).
ERROR_DECREASE: Final = 1e-3
#: Tikhonov damping (the tool's 0.5 against position costs of 100, scaled to our unit costs).
DAMPING: Final = 5e-5
#: Backend QP solver (the tool's choice, and the fastest measured here).
QP_SOLVER: Final = "daqp"
#: Name of the free joint added at the root link.
ROOT_JOINT: Final = "floating_base"


class MujocoRobot:
    """A robot as a MuJoCo model, with the index maps to our pinocchio layout.

    Attributes:
        model: the compiled MuJoCo model (free joint first).
        joint_qpos: (J,) qpos address of each of ``robot.model.joint_names``.
        joint_q: (J,) pinocchio q index of each of them.
        nq: pinocchio configuration size.
        velocity_limits: joint name -> operating velocity limit [rad/s].
    """

    def __init__(self, robot: Robot) -> None:
        root = ET.fromstring(kinematic_urdf_text(robot))
        extension = ET.SubElement(root, "mujoco")
        ET.SubElement(
            extension,
            "compiler",
            {"fusestatic": "false", "discardvisual": "true", "balanceinertia": "true"},
        )
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        spec.worldbody.first_body().add_freejoint(name=ROOT_JOINT)
        model = spec.compile()
        limits = robot.model.limits
        names = robot.model.joint_names
        joint_ids = np.array([model.joint(name).id for name in names], dtype=np.int64)
        model.jnt_range[joint_ids, 0] = limits.lower
        model.jnt_range[joint_ids, 1] = limits.upper
        model.jnt_limited[joint_ids] = 1
        self.model = model
        self.joint_qpos: IntArray = np.asarray(model.jnt_qposadr[joint_ids], dtype=np.int64)
        self.joint_q: IntArray = np.asarray(robot.model.joint_q_index, dtype=np.int64)
        self.nq = robot.model.nq
        self.velocity_limits = dict(zip(names, limits.velocity.tolist(), strict=True))

    def to_qpos(self, q: FloatArray) -> FloatArray:
        """Pinocchio configuration (quaternion x y z w) -> MuJoCo qpos (quaternion w x y z)."""
        qpos = np.zeros(self.model.nq)
        qpos[:3] = q[:3]
        qpos[3] = q[6]
        qpos[4:7] = q[3:6]
        qpos[self.joint_qpos] = q[self.joint_q]
        return qpos

    def to_configurations(self, qpos: FloatArray) -> FloatArray:
        """(K, nq_mujoco) qpos rows -> (K, nq) pinocchio configurations."""
        out = np.empty((qpos.shape[0], self.nq))
        out[:, :3] = qpos[:, :3]
        out[:, 3:6] = qpos[:, 4:7]
        out[:, 6] = qpos[:, 3]
        out[:, self.joint_q] = qpos[:, self.joint_qpos]
        return out


def _frame_tasks(problem: PeerProblem) -> dict[str, mink.FrameTask]:
    return {
        body: mink.FrameTask(
            problem.robot.frames[body],
            "body",
            position_cost=problem.costs.of_body(body)[0],
            orientation_cost=problem.costs.of_body(body)[1],
        )
        for body in problem.task_bodies
    }


def solve_with_mink(
    problem: PeerProblem,
    *,
    max_iterations: int = MAX_ITERATIONS,
    mujoco_robot: MujocoRobot | None = None,
) -> PeerRun:
    """Track the clip's targets with mink.

    Args:
        problem: robot, targets, start configuration and costs.
        max_iterations: most QP solves per source frame.
        mujoco_robot: the robot's MuJoCo model (built from ``problem.robot`` when not given).

    Returns:
        One configuration per source frame.
    """
    robot = mujoco_robot or MujocoRobot(problem.robot)
    configuration = mink.Configuration(robot.model, robot.to_qpos(problem.start_configuration))
    tasks = _frame_tasks(problem)
    posture = mink.PostureTask(robot.model, cost=problem.costs.posture)
    posture.set_target(robot.to_qpos(np.asarray(problem.robot.reference_configuration)))
    all_tasks = [*tasks.values(), posture]
    limits = [
        mink.ConfigurationLimit(robot.model),
        mink.VelocityLimit(robot.model, robot.velocity_limits),
    ]
    frame_tasks = list(tasks.values())

    def task_error() -> float:
        return float(
            np.linalg.norm(np.concatenate([t.compute_error(configuration) for t in frame_tasks]))
        )

    dt = problem.frame_period
    qpos = np.empty((problem.frame_count, robot.model.nq))
    failed = 0
    start = time.perf_counter()
    for frame in range(problem.frame_count):
        for body, task in tasks.items():
            task.set_target(mink.SE3.from_matrix(problem.target_transform(body, frame)))
        warm_up = WARM_UP_ITERATIONS if frame == 0 else 0
        error = task_error()
        for iteration in range(warm_up + max_iterations):
            step = WARM_UP_STEP if iteration < warm_up else dt
            try:
                velocity = mink.solve_ik(
                    configuration, all_tasks, step, QP_SOLVER, damping=DAMPING, limits=limits
                )
            except mink.NoSolutionFound:
                failed += 1
                break
            configuration.integrate_inplace(velocity, step)
            new_error = task_error()
            if iteration >= warm_up and error - new_error <= ERROR_DECREASE:
                break
            error = new_error
        qpos[frame] = configuration.q
    return PeerRun("mink", robot.to_configurations(qpos), time.perf_counter() - start, failed)
