"""Can the robot stand with its feet at two given poses? (the two legs' inverse kinematics)

Both feet on the ground are level-1 (hard) targets of the retargeting IK; a stance the legs cannot
reach makes level 1 infeasible. :class:`StanceCheck` answers the question for one pair of foot poses
by solving the legs' inverse kinematics with the free-flyer root free and every leg joint kept
``margin`` inside its range (a stance reachable only with joints at their stops is not taken as
reachable: the step-wise IK has no room to move there): bounded Gauss-Newton steps (one small QP
each), from the reference pose placed between the two feet.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.body import FEET
from retarget.ik import qp
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]

#: Leg joints are kept this far inside their ranges [rad].
STANCE_MARGIN = 0.05
#: Gauss-Newton iterations.
STANCE_ITERATIONS = 40
#: A stance is reachable when the remaining foot error is below this (position [m] and
#: orientation [rad] together, Euclidean).
STANCE_TOLERANCE = 1e-3
#: Largest joint change of one iteration [rad].
_MAX_STEP = 0.5


class StanceCheck:
    """Whether a floating-base robot's legs reach two foot poses (module docstring).

    Args:
        model: the robot model (floating base).
        reference: its reference configuration (the start of every solve).
        frames: semantic body -> frame; needs ``left_foot`` and ``right_foot``.
        margin: leg joints stay this far inside their ranges [rad].
    """

    def __init__(
        self,
        model: KinematicModel,
        reference: FloatArray,
        frames: Mapping[str, str],
        *,
        margin: float = STANCE_MARGIN,
    ) -> None:
        self.model = model
        self._data = model.model.createData()  # its own: the IK's model data is left alone
        self.reference = np.array(reference, dtype=float)
        self.foot_ids = [model.frame_id(frames[foot]) for foot in FEET]
        names = model.joint_names
        columns = list(range(model.root_nv))
        q_index, lower, upper = [], [], []
        for fid in self.foot_ids:
            joint = int(model.model.frames[fid].parentJoint)
            while joint > 0:
                name = model.model.names[joint]
                if name in names:
                    i = names.index(name)
                    columns.append(int(model.joint_v_index[i]))
                    q_index.append(int(model.joint_q_index[i]))
                    low, high = float(model.limits.lower[i]), float(model.limits.upper[i])
                    shrink = min(margin, 0.25 * (high - low))
                    lower.append(low + shrink)
                    upper.append(high - shrink)
                joint = int(model.model.parents[joint])
        self._columns = np.array(columns, dtype=np.int64)
        self._q_index = np.array(q_index, dtype=np.int64)
        self._lower = np.array(lower)
        self._upper = np.array(upper)
        self._root = model.root_nv
        pin.framesForwardKinematics(model.model, self._data, self.reference)
        self._rest = [self._data.oMf[fid].homogeneous.copy() for fid in self.foot_ids]

    def _start(self, targets: list[FloatArray]) -> FloatArray:
        """The reference configuration moved so that its feet sit on the targets on average."""
        q = self.reference.copy()
        if not self.model.floating_base:
            return q
        turns = [
            np.arctan2(*((t[:3, :3] @ r[:3, :3].T)[[1, 0], 0]))
            for t, r in zip(targets, self._rest, strict=True)
        ]
        yaw = float(np.angle(np.sum(np.exp(1j * np.asarray(turns)))))
        turn = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        middle = 0.5 * (targets[0][:3, 3] + targets[1][:3, 3])
        rest_middle = 0.5 * (self._rest[0][:3, 3] + self._rest[1][:3, 3])
        move = pin.SE3(turn, middle - turn @ rest_middle)
        q[:7] = pin.SE3ToXYZQUAT(move * pin.XYZQUATToSE3(q[:7]))
        return q

    def _error(self, q: FloatArray, targets: list[FloatArray]) -> FloatArray:
        errors = []
        for fid, target in zip(self.foot_ids, targets, strict=True):
            pose = self._data.oMf[fid]
            errors.append(target[:3, 3] - pose.translation)
            errors.append(pin.log3(target[:3, :3] @ pose.rotation.T))
        return np.concatenate(errors)

    def residual(self, left: FloatArray, right: FloatArray, *, enough: float = 1e-6) -> float:
        """Smallest foot error found [m and rad, Euclidean] with the legs inside their ranges.

        Args:
            left: (4, 4) left foot frame pose in the world.
            right: (4, 4) right foot frame pose in the world.
            enough: stop as soon as the error is below this.
        """
        pm, data = self.model.model, self._data
        targets = [np.asarray(left, dtype=float), np.asarray(right, dtype=float)]
        q = self._start(targets)
        n = self._columns.size
        root = self._root
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for _ in range(STANCE_ITERATIONS):
            pin.computeJointJacobians(pm, data, q)
            pin.updateFramePlacements(pm, data)
            error = self._error(q, targets)
            if float(np.linalg.norm(error)) < enough:
                return float(np.linalg.norm(error))
            J = np.vstack(
                [
                    pin.getFrameJacobian(pm, data, fid, frame)[:, self._columns]
                    for fid in self.foot_ids
                ]
            )
            theta = q[self._q_index]
            x_lower = np.full(n, -1e30)
            x_upper = np.full(n, 1e30)
            x_lower[root:] = np.maximum(np.minimum(self._lower - theta, 0.0), -_MAX_STEP)
            x_upper[root:] = np.minimum(np.maximum(self._upper - theta, 0.0), _MAX_STEP)
            problem = qp.QPProblem(
                J.T @ J + 1e-6 * np.eye(n),
                -J.T @ error,
                np.zeros((0, n)),
                np.zeros(0),
                np.zeros(0),
                x_lower,
                x_upper,
            )
            solution = qp.solve(problem)
            if not solution.found or solution.x is None:
                break
            step = np.zeros(pm.nv)
            step[self._columns] = solution.x
            q = pin.integrate(pm, q, step)
        pin.framesForwardKinematics(pm, data, q)
        return float(np.linalg.norm(self._error(q, targets)))

    def __call__(self, left: FloatArray, right: FloatArray) -> bool:
        """Whether the legs reach both poses (``residual`` under ``STANCE_TOLERANCE``)."""
        # a yes needs no more precision than the tolerance (Gauss-Newton's last digits are slow)
        return self.residual(left, right, enough=0.5 * STANCE_TOLERANCE) < STANCE_TOLERANCE
