"""What every method of the peer benchmark is given, and what a peer gives back.

Every method gets the same robot, the same per-frame targets (``retarget.mapping.compute_targets``)
and the same start: the robot's standing reference moved under frame 0's pelvis target (position and
yaw). A peer returns one configuration per source frame, in our pinocchio layout, and the wall time
it took.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import FEET, HANDS, HEAD, PELVIS, TORSO, BodyTargets
from retarget.robot import Robot

FloatArray = npt.NDArray[np.float64]

#: Iterations each peer spends on frame 0 before the clip starts (timed, not part of the output):
#: the counterpart of our pipeline's settling onto frame 0.
WARM_UP_ITERATIONS: Final = 30
#: Time budget of one warm-up iteration [s]: velocity limits allow ``v_max`` times this (our
#: pipeline's settling uses the same 1 s), so that a peer can reach frame 0 from the reference pose.
WARM_UP_STEP: Final = 1.0


@dataclass(frozen=True)
class TaskCosts:
    """Cost of each task in the peers' weighted least squares (pink and mink ``cost`` units).

    pink and mink minimise ``Σ ||cost · (J Δq + gain · e)||²``: a cost is a *linear* factor on the
    error [1/m for positions, 1/rad for orientations]; placo's soft weights are the squares.
    The values mirror our settings: pelvis and hands 1, a hand rotation of 1 rad weighs like 0.1 m,
    torso and head ``sqrt(0.3)``, a posture term that only fills the null space; the feet, which our
    solver treats as hard, weigh 100 times more than the pelvis where a peer has no hard tasks.

    Attributes:
        foot_position, foot_orientation: feet [1/m], [1/rad].
        pelvis_position, pelvis_orientation: pelvis [1/m], [1/rad].
        hand_position, hand_orientation: hands [1/m], [1/rad].
        upper_body_orientation: torso and head orientation [1/rad].
        posture: pull of every actuated joint towards the standing reference [1/rad].
    """

    foot_position: float = 100.0
    foot_orientation: float = 100.0
    pelvis_position: float = 1.0
    pelvis_orientation: float = 1.0
    hand_position: float = 1.0
    hand_orientation: float = 0.1
    upper_body_orientation: float = math.sqrt(0.3)
    posture: float = math.sqrt(1e-5)

    def of_body(self, body: str) -> tuple[float, float]:
        """(position cost, orientation cost) of a task body."""
        if body in FEET:
            return self.foot_position, self.foot_orientation
        if body in HANDS:
            return self.hand_position, self.hand_orientation
        if body == PELVIS:
            return self.pelvis_position, self.pelvis_orientation
        if body in (TORSO, HEAD):
            return 0.0, self.upper_body_orientation
        raise KeyError(body)


@dataclass(frozen=True)
class PeerProblem:
    """One robot and one clip's targets, as handed to every method.

    Attributes:
        robot: the robot (its ``model.limits`` are the limits every method must respect).
        targets: per-frame world poses of the robot frames.
        start_configuration: (nq,) configuration every method starts from (pinocchio layout:
            base position, base quaternion x y z w, then the actuated joints at
            ``robot.model.joint_q_index``).
        costs: task costs of the peers.
    """

    robot: Robot
    targets: BodyTargets
    start_configuration: FloatArray
    costs: TaskCosts = TaskCosts()

    @property
    def frame_count(self) -> int:
        """Number of source frames N."""
        return self.targets.frame_count

    @property
    def frame_period(self) -> float:
        """Time between source frames [s]."""
        return self.targets.frame_period

    @property
    def task_bodies(self) -> tuple[str, ...]:
        """Task bodies of the robot: feet, pelvis, hands, then torso and head where mapped."""
        frames = self.robot.frames
        weights = self.robot.settings.weights
        bodies: list[str] = [
            b for b in (*FEET, PELVIS, *HANDS) if b in frames and b in self.targets.positions
        ]
        bodies += [
            b
            for b in (TORSO, HEAD)
            if b in frames and b in self.targets.rotations and weights.get(b, 0.0) > 0.0
        ]
        return tuple(bodies)

    def target_transform(self, body: str, frame: int) -> FloatArray:
        """4x4 world pose of ``body``'s target at source frame ``frame`` [m]."""
        transform = np.eye(4)
        transform[:3, :3] = self.targets.rotations[body][frame]
        transform[:3, 3] = self.targets.positions[body][frame]
        return transform


@dataclass(frozen=True)
class PeerRun:
    """What a peer produced on one clip.

    Attributes:
        method: peer name.
        configurations: (N, nq) one configuration per source frame, pinocchio layout (see
            ``PeerProblem.start_configuration``).
        solve_seconds: wall time of the warm-up and the per-frame loop [s] (model building not
            included).
        failed_frames: frames where the peer's QP found no solution (the previous configuration was
            kept).
    """

    method: str
    configurations: FloatArray
    solve_seconds: float
    failed_frames: int = 0


def start_configuration(robot: Robot, targets: BodyTargets) -> FloatArray:
    """The standing reference moved under frame 0's pelvis target (horizontal position and yaw).

    Args:
        robot: a floating-base robot.
        targets: the clip's targets (must have a pelvis).

    Returns:
        (nq,) configuration, pinocchio layout.
    """
    model = robot.model.model
    data = model.createData()
    q = np.array(robot.reference_configuration, dtype=float)
    pin.framesForwardKinematics(model, data, q)
    pelvis = data.oMf[model.getFrameId(robot.frames[PELVIS])]
    relative = targets.rotations[PELVIS][0] @ pelvis.rotation.T
    yaw = math.atan2(relative[1, 0], relative[0, 0])
    R_yaw = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
    base = pin.XYZQUATToSE3(q[:7])
    target_pelvis = np.array(
        [targets.positions[PELVIS][0][0], targets.positions[PELVIS][0][1], pelvis.translation[2]]
    )
    moved = pin.SE3(
        R_yaw @ base.rotation, target_pelvis + R_yaw @ (base.translation - pelvis.translation)
    )
    q[:7] = pin.SE3ToXYZQUAT(moved)
    return q


def limited_pinocchio_model(robot: Robot) -> pin.Model:
    """A copy of the robot's pinocchio model carrying its operating limits.

    ``robot.model.limits`` (URDF limits with defaults filled in, operating velocity limits, velocity
    scale) are what the quality metrics check; pinocchio's own arrays still hold the URDF values.
    """
    model = pin.Model(robot.model.model)
    limits = robot.model.limits
    lower = np.array(model.lowerPositionLimit)
    upper = np.array(model.upperPositionLimit)
    velocity = np.array(model.velocityLimit)
    lower[robot.model.joint_q_index] = limits.lower
    upper[robot.model.joint_q_index] = limits.upper
    velocity[robot.model.joint_v_index] = limits.velocity
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper
    model.velocityLimit = velocity
    return model
