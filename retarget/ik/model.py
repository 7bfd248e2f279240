"""Kinematic model of a robot: a pinocchio model built from a URDF, fixed base or free-flyer root.

Conventions:
    * Configuration ``q`` is pinocchio's (free-flyer: ``[x, y, z, qx, qy, qz, qw, θ...]``), tangent
      ``Δq ∈ R^nv`` (free-flyer: ``[ν (local), ω (local), Δθ...]``, the paper's eq. 13).
    * Frame Jacobians are ``LOCAL_WORLD_ALIGNED``: rows are the world-aligned linear and angular velocity
      of the frame origin, matching the world-aligned task errors of SPEC §1.
    * "Actuated joints" are the 1-DoF joints after the root that are not locked, listed in the order their
      ``<joint>`` elements appear in the URDF (the CSV column order), which may differ from pinocchio's
      depth-first order; ``joint_q_index`` / ``joint_v_index`` map between the two.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.errors import ConfigurationError, RobotModelError, UnknownNameError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# pinocchio functions of the hot path, looked up once
_integrate = pin.integrate
_difference = pin.difference
_compute_joint_jacobians = pin.computeJointJacobians
_update_frame_placements = pin.updateFramePlacements
_frame_jacobian = pin.getFrameJacobian
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Velocity limit given to a joint whose URDF has none (or zero) [rad/s or m/s].
DEFAULT_VELOCITY_LIMIT = 3.0
#: Position limit magnitude given to a joint whose URDF limits are missing or infinite [rad].
DEFAULT_POSITION_LIMIT = 2.0 * np.pi


@dataclass(frozen=True)
class JointLimits:
    """Limits of the actuated joints, in ``KinematicModel.joint_names`` order.

    Attributes:
        lower: (J,) lower position limits [rad or m].
        upper: (J,) upper position limits [rad or m].
        velocity: (J,) symmetric velocity limits [rad/s or m/s], > 0.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray


class KinematicModel:
    """A pinocchio model with the bookkeeping the IK needs.

    Build it with :meth:`from_urdf`. Call :meth:`update` once per configuration; then
    :meth:`frame_pose` and :meth:`frame_jacobian` are cheap look-ups.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        floating_base: bool,
        joint_names: tuple[str, ...],
        name: str = "",
        urdf_path: Path | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.floating_base = floating_base
        self.name = name or model.name
        self.urdf_path = urdf_path
        self.joint_names = joint_names
        q_index, v_index = [], []
        for jname in joint_names:
            joint = model.joints[model.getJointId(jname)]
            if joint.nq != 1 or joint.nv != 1:
                raise RobotModelError(
                    urdf_path or model.name,
                    f"joint '{jname}' has {joint.nq} configuration variables; only 1-DoF joints "
                    "(revolute, prismatic) are supported — lock it in the robot settings",
                )
            q_index.append(joint.idx_q)
            v_index.append(joint.idx_v)
        self.joint_q_index: IntArray = np.asarray(q_index, dtype=np.int64)
        self.joint_v_index: IntArray = np.asarray(v_index, dtype=np.int64)
        self.root_nv = 6 if floating_base else 0
        self.limits = self._read_limits()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | Path,
        *,
        floating_base: bool = True,
        locked_joints: Mapping[str, float] | None = None,
        text: str | None = None,
    ) -> KinematicModel:
        """Load a URDF (no meshes needed).

        Args:
            urdf_path: the URDF file.
            floating_base: add a free-flyer root joint (humanoids) or keep the base fixed.
            locked_joints: joint name -> locked position [rad or m]; removed from the model.
            text: the URDF's text when it differs from the file's (a repaired copy:
                ``retarget.robot.urdf_text``); ``urdf_path`` still names the file.

        Raises:
            RobotModelError: the file is missing or does not parse.
            UnknownNameError: a locked joint is not in the model.
        """
        path = Path(urdf_path)
        if not path.is_file():
            raise RobotModelError(path, "URDF file not found (give the path to a .urdf file)")
        try:
            if text is None:
                text = path.read_text(encoding="utf-8", errors="replace")
            urdf_order = _urdf_joint_order(text)
        except ET.ParseError as e:
            line = e.position[0] if getattr(e, "position", None) else None
            raise RobotModelError(path, f"URDF does not parse as XML: {e}", line=line) from e
        with _native_stderr() as native:
            try:
                if floating_base:
                    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
                else:
                    model = pin.buildModelFromXML(text)
            except (RuntimeError, ValueError) as e:
                first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                raise RobotModelError(path, f"URDF is not a valid robot model: {first}") from e
        # urdfdom reports some malformed elements only on stderr and goes on without them
        complaints = [
            line.split("Error:", 1)[1].strip()
            for line in native.text.splitlines()
            if line.lstrip().startswith("Error:")
        ]
        if complaints:
            raise RobotModelError(
                path, f"URDF is not a valid robot model: {'; '.join(complaints[:2])}"
            )
        locked = dict(locked_joints or {})
        if locked:
            names = [model.names[i] for i in range(1, model.njoints)]
            ids = []
            q_ref = pin.neutral(model)
            for jname, value in locked.items():
                if not model.existJointName(jname):
                    raise UnknownNameError("joint", jname, names, where=str(path))
                jid = model.getJointId(jname)
                q_ref[model.joints[jid].idx_q] = value
                ids.append(jid)
            model = pin.buildReducedModel(model, ids, q_ref)
        first_actuated = 2 if floating_base else 1
        in_model = {model.names[i] for i in range(first_actuated, model.njoints)}
        ordered = tuple(n for n in urdf_order if n in in_model)
        ordered += tuple(
            model.names[i]
            for i in range(first_actuated, model.njoints)
            if model.names[i] not in ordered
        )
        return cls(
            model,
            floating_base=floating_base,
            joint_names=ordered,
            name=model.name,
            urdf_path=path,
        )

    def _read_limits(self) -> JointLimits:
        lower = np.array(self.model.lowerPositionLimit[self.joint_q_index], dtype=float)
        upper = np.array(self.model.upperPositionLimit[self.joint_q_index], dtype=float)
        missing = ~np.isfinite(lower) | ~np.isfinite(upper) | (lower >= upper)
        lower[missing] = -DEFAULT_POSITION_LIMIT
        upper[missing] = DEFAULT_POSITION_LIMIT
        velocity = np.array(self.model.velocityLimit[self.joint_v_index], dtype=float)
        velocity[~np.isfinite(velocity) | (velocity <= 0.0)] = DEFAULT_VELOCITY_LIMIT
        return JointLimits(lower=lower, upper=upper, velocity=velocity)

    def with_limits(self, limits: JointLimits) -> KinematicModel:
        """Replace the joint limits (e.g. derated operating velocity limits); returns ``self``.

        Raises:
            ConfigurationError: shapes differ, a lower bound exceeds its upper bound or a velocity
                limit is not positive.
        """
        j = len(self.joint_names)
        for label, arr in (
            ("lower", limits.lower),
            ("upper", limits.upper),
            ("velocity", limits.velocity),
        ):
            if np.shape(arr) != (j,):
                raise ConfigurationError(
                    f"{label} limits have shape {np.shape(arr)}, expected ({j},)"
                )
        bad = np.flatnonzero(limits.lower > limits.upper)
        if bad.size:
            n = self.joint_names[int(bad[0])]
            raise ConfigurationError(f"inconsistent limits for joint '{n}': lower > upper")
        badv = np.flatnonzero(~(limits.velocity > 0.0))
        if badv.size:
            n = self.joint_names[int(badv[0])]
            raise ConfigurationError(f"velocity limit of joint '{n}' must be > 0")
        self.limits = limits
        return self

    # ------------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        """Configuration size."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Tangent size."""
        return int(self.model.nv)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame of the model."""
        return tuple(f.name for f in self.model.frames)

    def frame_id(self, name: str) -> int:
        """Index of a frame by name (the body frame where a link and a joint share the name).

        Raises:
            UnknownNameError: the model has no such frame (lists the body/joint frames it has).
        """
        if not self.model.existFrame(name):
            raise UnknownNameError("frame", name, set(self.frame_names), where=self.name)
        try:
            return int(self.model.getFrameId(name))
        except ValueError:  # a link and a joint of the same name: the link's body frame
            return int(self.model.getFrameId(name, pin.FrameType.BODY))

    def add_point_frame(
        self, name: str, parent: str, offset: FloatArray, rotation: FloatArray | None = None
    ) -> str:
        """Add a frame ``name`` at ``offset`` [m] in frame ``parent`` (same orientation, or
        turned by the (3, 3) ``rotation``: the new frame's axes in ``parent``).

        Returns:
            ``name``.

        Raises:
            UnknownNameError: no frame ``parent``.
            ConfigurationError: a frame ``name`` exists already.
        """
        if self.model.existFrame(name):
            raise ConfigurationError(f"{self.name}: the model has a frame '{name}' already")
        fid = self.frame_id(parent)
        base = self.model.frames[fid]
        turn = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        placement = base.placement * pin.SE3(turn, np.asarray(offset, dtype=float))
        self.model.addFrame(
            pin.Frame(name, base.parentJoint, fid, placement, pin.FrameType.OP_FRAME)
        )
        self.data = self.model.createData()
        return name

    def joint_index(self, name: str) -> int:
        """Position of an actuated joint in ``joint_names``.

        Raises:
            UnknownNameError: not an actuated joint of the model.
        """
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise UnknownNameError("joint", name, self.joint_names, where=self.name) from None

    # ------------------------------------------------------------------ configurations
    def neutral_configuration(self) -> FloatArray:
        """Pinocchio's neutral ``q`` with every joint moved inside its limits (root at the origin)."""
        q = np.array(pin.neutral(self.model), dtype=float)
        theta = q[self.joint_q_index]
        q[self.joint_q_index] = np.clip(theta, self.limits.lower, self.limits.upper)
        return q

    def joint_positions(self, q: FloatArray) -> FloatArray:
        """Actuated joint angles of ``q`` in ``joint_names`` order [rad]."""
        return np.asarray(q)[self.joint_q_index]

    def integrate(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """``q ⊕ Δq`` by pinocchio (SE(3) exponential for the free-flyer)."""
        return np.asarray(_integrate(self.model, q, dq))

    def difference(self, q0: FloatArray, q1: FloatArray) -> FloatArray:
        """``q1 ⊖ q0`` in the tangent space."""
        return np.asarray(_difference(self.model, q0, q1))

    # ------------------------------------------------------------------ kinematics
    def update(self, q: FloatArray) -> None:
        """Forward kinematics, joint Jacobians and frame placements at ``q``."""
        model, data = self.model, self.data
        _compute_joint_jacobians(model, data, q)
        _update_frame_placements(model, data)

    def update_placements(self, q: FloatArray) -> None:
        """Forward kinematics and frame placements only (no Jacobians)."""
        pin.framesForwardKinematics(self.model, self.data, q)

    def frame_pose(self, frame_id: int) -> pin.SE3:
        """World pose of a frame (after :meth:`update`)."""
        return self.data.oMf[frame_id]

    def frame_jacobian(self, frame_id: int) -> FloatArray:
        """(6, nv) ``LOCAL_WORLD_ALIGNED`` Jacobian of a frame (after :meth:`update`)."""
        J = _frame_jacobian(self.model, self.data, frame_id, _LWA)
        return J if J.ndim == 2 else J.reshape(6, self.model.nv)


class _Captured:
    """Text a native library wrote to the process's stderr (see :func:`_native_stderr`)."""

    text = ""


@contextlib.contextmanager
def _native_stderr() -> Iterator[_Captured]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's parse errors) inside the block.

    The user then gets one ``retarget`` error line instead of the parser's multi-line report with
    its source-file locations. Where descriptor 2 cannot be duplicated, nothing is captured.
    """
    captured = _Captured()
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield captured
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode("utf-8", errors="replace")


def _urdf_joint_order(text: str) -> list[str]:
    """Names of the non-fixed ``<joint>`` elements in file order."""
    root = ET.fromstring(text)
    return [
        j.get("name", "")
        for j in root.iter("joint")
        if j.get("type") not in (None, "fixed", "floating", "planar")
    ]
