"""IK tasks: what a level of the hierarchy asks of the robot.

A task has a target at the current path sample ``k`` and at the next one ``k + 1``; it contributes one
linear row block to a level of the QP (SPEC §1):

    J Δq = Δr + K e T

with ``J`` the task Jacobian (``LOCAL_WORLD_ALIGNED``), ``Δr = x_d(k+1) ⊖ x_d(k)`` the path increment,
``e = x_d(k) ⊖ x(q)`` the error at the current configuration, ``K`` a gain [1/s] and ``T`` the step
duration [s]. Positions are in metres, rotations as world-aligned rotation vectors in radians.

The rows (``J``, ``e``, ``Δr``) are written once, in the compiled step (``ModeSolver::stack`` in
``retarget/ik/native/rows.cpp``, checked against finite differences in
``tests/ik/test_native_rows.py``); these classes hold the targets the step reads
(:meth:`FrameTask.targets`); the errors are measured there too (``PrioritizedIK.errors_to_next``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.errors import ConfigurationError
from retarget.ik.model import KinematicModel

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Default task gain K [1/s].
DEFAULT_GAIN = 10.0


class Task(ABC):
    """Base of every task.

    Attributes:
        name: task name, used in reports (``<name>`` or, for pose tasks, ``<name>.position`` and
            ``<name>.orientation``).
        gain: ``K`` [1/s] of the error feedback.
        weight: relative weight of the task's rows in its level's slack cost (level 2) [-].
    """

    def __init__(self, name: str, *, gain: float = DEFAULT_GAIN, weight: float = 1.0) -> None:
        if gain < 0.0:
            raise ConfigurationError(f"task '{name}': gain must be >= 0, got {gain}")
        if weight <= 0.0:
            raise ConfigurationError(f"task '{name}': weight must be > 0, got {weight}")
        self.name = name
        self.gain = float(gain)
        self.weight = float(weight)

    @property
    @abstractmethod
    def dim(self) -> int:
        """Number of rows the task contributes."""

    @abstractmethod
    def path_increment(self) -> FloatArray:
        """``Δr = x_d(k+1) ⊖ x_d(k)``, (dim,)."""

    @abstractmethod
    def hold(self) -> None:
        """Make the sample-``k`` target the ``k + 1`` target too (``Δr = 0``)."""

    @property
    def error_names(self) -> tuple[str, ...]:
        """Names of the entries of :meth:`error_norms`."""
        return (self.name,)


def _as_pose(target: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(position (3,), rotation (3, 3)) from a 4x4 pose, a (3,) position or a (3, 3) rotation."""
    arr = np.asarray(target, dtype=float)
    if arr.shape == (4, 4):
        return arr[:3, 3].copy(), arr[:3, :3].copy()
    if arr.shape == (3,):
        return arr.copy(), np.eye(3)
    if arr.shape == (3, 3):
        return np.zeros(3), arr.copy()
    raise ConfigurationError(
        f"task target must be a 4x4 pose, a 3-vector or a 3x3 rotation: {arr.shape}"
    )


class FrameTask(Task):
    """Pose of a robot frame in the world, with a per-axis mask.

    The 6 rows are ``[x, y, z, rx, ry, rz]`` in world-aligned axes; ``mask`` keeps a subset, so a 1-D,
    3-D position or 3-D orientation task is a masked ``FrameTask``.

    Args:
        name: task name.
        model: the robot model (to resolve the frame).
        frame: frame name.
        mask: six booleans selecting rows ``[x, y, z, rx, ry, rz]``.
        gain: ``K`` [1/s].
        weight: slack weight multiplier [-]; ``orientation_weight`` scales the rotation rows further
            (a rotation of 1 rad weighs like ``orientation_weight`` metres).
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame: str,
        *,
        mask: Sequence[bool] = (True,) * 6,
        gain: float = DEFAULT_GAIN,
        weight: float = 1.0,
        orientation_weight: float = 1.0,
    ) -> None:
        super().__init__(name, gain=gain, weight=weight)
        self.frame = frame
        self.frame_id = model.frame_id(frame)
        m = np.asarray(mask, dtype=bool)
        if m.shape != (6,) or not m.any():
            raise ConfigurationError(f"task '{name}': mask must be 6 booleans, at least one True")
        self.mask: BoolArray = m
        self.rows = np.flatnonzero(m)
        #: True if any translation row is kept.
        self.has_position = bool(m[:3].any())
        #: True if any rotation row is kept.
        self.has_orientation = bool(m[3:].any())
        self._all_rows = bool(m.all())
        self.row_weights = np.where(self.rows < 3, 1.0, orientation_weight)
        self._blocks = bool((not m[:3].any() or m[:3].all()) and (not m[3:].any() or m[3:].all()))
        self._dim = int(self.rows.size)
        self._p_now = np.zeros(3)
        self._R_now = np.eye(3)
        self._p_next = np.zeros(3)
        self._R_next = np.eye(3)
        self._increment = np.zeros(6)

    @property
    def dim(self) -> int:
        return int(self.rows.size)

    @property
    def whole_blocks(self) -> bool:
        """The mask keeps the whole position and/or the whole orientation (what the compiled
        step's target tables support)."""
        return self._blocks

    def set_target(self, current: FloatArray, following: FloatArray | None = None) -> None:
        """Targets at sample ``k`` (``current``) and ``k + 1`` (``following``; None: stay).

        Each is a 4x4 world pose, a (3,) position (orientation rows then target identity) or a (3, 3)
        rotation.
        """
        self._p_now, self._R_now = _as_pose(current)
        if following is None:
            self._p_next, self._R_next = self._p_now, self._R_now
            self._increment = np.zeros(6)
            return
        self._p_next, self._R_next = _as_pose(following)
        self._increment = np.concatenate(
            [self._p_next - self._p_now, pin.log3(self._R_next @ self._R_now.T)]
        )

    def set_target_increment(
        self,
        position: FloatArray,
        rotation: FloatArray,
        next_position: FloatArray,
        next_rotation: FloatArray,
        increment: FloatArray,
    ) -> None:
        """Fast path: targets at ``k`` and ``k + 1`` with their precomputed 6-D increment ``[Δp, Δθ]``."""
        self._p_now = position
        self._R_now = rotation
        self._p_next = next_position
        self._R_next = next_rotation
        self._increment = increment

    def target(self) -> tuple[FloatArray, FloatArray]:
        """The sample-``k`` target: (position (3,) [m], rotation (3, 3))."""
        return self._p_now, self._R_now

    def targets(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Both targets and the 6-D path increment: position [m] and rotation at ``k``, at
        ``k + 1``, ``[Δp, Δθ]`` [m, rad] (what the compiled step reads)."""
        return self._p_now, self._R_now, self._p_next, self._R_next, self._increment

    def hold(self) -> None:
        """Make the sample-``k`` target the ``k + 1`` target too (``Δr = 0``)."""
        self._p_next, self._R_next = self._p_now, self._R_now
        self._increment = np.zeros(6)

    def path_increment(self) -> FloatArray:
        return self._increment if self._all_rows else self._increment[self.rows]

    @property
    def error_names(self) -> tuple[str, ...]:
        names = []
        if self.has_position:
            names.append(f"{self.name}.position")
        if self.has_orientation:
            names.append(f"{self.name}.orientation")
        return tuple(names)


class PositionTask(FrameTask):
    """Position of a frame origin (3-D, or fewer axes with ``mask`` over ``[x, y, z]``)."""

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame: str,
        *,
        mask: Sequence[bool] = (True, True, True),
        gain: float = DEFAULT_GAIN,
        weight: float = 1.0,
    ) -> None:
        m = tuple(bool(v) for v in mask)
        if len(m) != 3:
            raise ConfigurationError(f"task '{name}': position mask must have 3 entries")
        super().__init__(name, model, frame, mask=m + (False,) * 3, gain=gain, weight=weight)


class OrientationTask(FrameTask):
    """Orientation of a frame (3-D, or fewer axes with ``mask`` over ``[rx, ry, rz]``)."""

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        frame: str,
        *,
        mask: Sequence[bool] = (True, True, True),
        gain: float = DEFAULT_GAIN,
        weight: float = 1.0,
    ) -> None:
        m = tuple(bool(v) for v in mask)
        if len(m) != 3:
            raise ConfigurationError(f"task '{name}': orientation mask must have 3 entries")
        super().__init__(name, model, frame, mask=(False,) * 3 + m, gain=gain, weight=weight)


class SegmentDirectionTask(FrameTask):
    """Direction of a robot segment: the unit vector from one frame's origin to another's.

    Its target is a unit direction in the world (scale-free: any robot follows a performer's limb
    direction); it takes the frame tasks' targets (:meth:`FrameTask.set_target`), the direction
    as the position. Rows (compiled step, kind 2): ``J = (I - d dᵀ)(J_b - J_a) / L``, the
    tangential error ``e`` of angle ``θ`` between ``d(q)`` and the target [rad].

    Args:
        name: task name.
        model: the robot model.
        start: frame at the segment's start (e.g. the shoulder joint's frame).
        end: frame at the segment's end (e.g. the elbow joint's frame).
        gain: ``K`` [1/s].
        weight: slack weight multiplier [-] (1 rad of direction weighs like 1 m of a hand times it).
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        start: str,
        end: str,
        *,
        gain: float = DEFAULT_GAIN,
        weight: float = 1.0,
    ) -> None:
        super().__init__(
            name, model, start, mask=(True,) * 3 + (False,) * 3, gain=gain, weight=weight
        )
        self.end_frame = end
        self.end_id = model.frame_id(end)

    @property
    def error_names(self) -> tuple[str, ...]:
        """``<name>.direction``: the angle between the segment and its target direction [rad]."""
        return (f"{self.name}.direction",)


class PostureTask(Task):
    """Joint posture: actuated joints towards reference angles (a regulariser, usually level 2).

    ``J`` selects the actuated joints; ``Δr = θ_ref(k+1) - θ_ref(k)`` (zero for a fixed posture).

    Args:
        name: task name.
        model: the robot model.
        target: (J,) reference angles in ``model.joint_names`` order [rad].
        gain: ``K`` [1/s].
        weight: slack weight multiplier [-] (small: it only fills the null space).
    """

    def __init__(
        self,
        name: str,
        model: KinematicModel,
        target: FloatArray,
        *,
        gain: float = 1.0,
        weight: float = 1e-3,
    ) -> None:
        super().__init__(name, gain=gain, weight=weight)
        target = np.asarray(target, dtype=float)
        if target.shape != (len(model.joint_names),):
            raise ConfigurationError(
                f"posture '{name}' has {target.shape} values for {len(model.joint_names)} joints"
            )
        self.target = target
        self._increment = np.zeros_like(target)
        self.q_index = model.joint_q_index

    @property
    def dim(self) -> int:
        return int(self.target.size)

    def set_target(self, current: FloatArray, following: FloatArray | None = None) -> None:
        """Reference angles at ``k`` and ``k + 1`` (None: fixed)."""
        self.target = np.asarray(current, dtype=float)
        self._increment = (
            np.zeros_like(self.target) if following is None else np.asarray(following) - self.target
        )

    def hold(self) -> None:
        """Keep the reference fixed (``Δr = 0``)."""
        self._increment = np.zeros_like(self.target)

    def path_increment(self) -> FloatArray:
        return self._increment
