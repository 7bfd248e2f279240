"""Forward kinematics of a few frames over many trajectory rows at once.

The compiled kinematics (``native/kinematics.hpp``, placements only, the joints the frames hang
from) walks the rows in one call: LAFAN1 -> JVRC-1, 43 929 rows, the two feet in ~10 ms. A model
with a joint it lacks takes the numpy walk: each frame's chain from the root with batched rotations
(~10x faster than one pinocchio call per row; the joints frames share placed once), joints other
than 1-DoF revolute or prismatic ones through pinocchio row by row.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.ik.model import KinematicModel
from retarget.ik.native_model import native_kinematics

FloatArray = npt.NDArray[np.float64]

_AXES = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, 1.0]),
}
_IDENTITY = np.eye(3)
#: For a rotation about principal axis i, the two columns (j, k) it mixes (cyclic order).
_MIXED_COLUMNS = {0: (1, 2), 1: (2, 0), 2: (0, 1)}


class FramePoses(NamedTuple):
    """World poses of one frame over K rows.

    Attributes:
        rotations: (K, 3, 3) world-from-frame rotations.
        positions: (K, 3) frame origins in the world [m].
    """

    rotations: FloatArray
    positions: FloatArray


def quaternions_to_matrices(quaternions: FloatArray) -> FloatArray:
    """(K, 4) quaternions (x, y, z, w), normalised here, to (K, 3, 3) rotation matrices."""
    q = np.asarray(quaternions, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def _axis_rotations(axis: FloatArray, angles: FloatArray) -> FloatArray:
    """(K, 3, 3) rotations by ``angles`` [rad] about the unit ``axis`` (Rodrigues)."""
    ax, ay, az = axis
    skew = np.array([[0.0, -az, ay], [az, 0.0, -ax], [-ay, ax, 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * skew + (1.0 - c) * (skew @ skew)


def _times(rotation: FloatArray, constant: FloatArray) -> FloatArray:
    """``rotation @ constant`` row by row, for a constant (3,) or (3, 3): one BLAS call."""
    k = rotation.shape[0]
    c = np.ascontiguousarray(constant, dtype=float)
    product = np.ascontiguousarray(rotation).reshape(3 * k, 3) @ c
    return product.reshape((k, 3) if c.ndim == 1 else (k, 3, 3))


def _placed(
    position: FloatArray, rotation: FloatArray, placement: pin.SE3
) -> tuple[FloatArray, FloatArray]:
    """``(p + R t, R R_c)`` row by row for a constant placement ``(R_c, t)``; a zero ``t`` or an
    identity ``R_c`` (most URDF joints) leaves its term as it is: the same values, no product."""
    translation = np.asarray(placement.translation, dtype=float)
    if translation.any():
        position = position + _times(rotation, translation)
    turn = np.asarray(placement.rotation, dtype=float)
    if not np.array_equal(turn, _IDENTITY):
        rotation = _times(rotation, turn)
    return position, rotation


def _rotate_columns(rotation: FloatArray, axis: FloatArray, angles: FloatArray) -> FloatArray:
    """``rotation @ R(axis, angle)`` row by row, (K, 3, 3); cheap for a principal axis (the two
    columns it mixes written in place, the third copied)."""
    principal = np.flatnonzero(np.abs(axis) > 1.0 - 1e-12)
    if principal.size != 1:
        return np.asarray(rotation @ _axis_rotations(axis, angles))
    i = int(principal[0])
    j, k = _MIXED_COLUMNS[i]
    s = np.sin(angles * np.sign(axis[i]))[:, None]
    c = np.cos(angles)[:, None]
    out = np.empty_like(rotation)
    column_j, column_k = rotation[:, :, j], rotation[:, :, k]
    out[:, :, i] = rotation[:, :, i]
    np.multiply(column_j, c, out=out[:, :, j])
    out[:, :, j] += column_k * s
    np.multiply(column_k, c, out=out[:, :, k])
    out[:, :, k] -= column_j * s
    return out


def _joint_motion(joint: pin.JointModel) -> tuple[str, FloatArray] | None:
    """("revolute" | "prismatic", unit axis) of a 1-DoF joint, or ``None`` if not one."""
    name = joint.shortname()
    for prefix, kind in (("JointModelR", "revolute"), ("JointModelP", "prismatic")):
        if name.startswith(prefix) and name[len(prefix) :] in _AXES:
            return kind, _AXES[name[len(prefix) :]]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float)
        return ("revolute" if "Revolute" in name else "prismatic"), axis / np.linalg.norm(axis)
    return None


def frame_trajectories(
    model: KinematicModel,
    base_positions: FloatArray,
    base_quaternions: FloatArray,
    joint_positions: FloatArray,
    frames: Iterable[str],
) -> dict[str, FramePoses]:
    """World poses of the named frames for every row of a trajectory.

    Args:
        model: the robot model (free-flyer root, or fixed base: then the base arrays are ignored).
        base_positions: (K, 3) root positions [m].
        base_quaternions: (K, 4) root orientations (x, y, z, w).
        joint_positions: (K, J) actuated joint positions in ``model.joint_names`` order.
        frames: frame names.

    Raises:
        UnknownNameError: a frame is not in the model.
    """
    names = list(dict.fromkeys(frames))
    ids = [model.frame_id(name) for name in names]
    try:
        kinematics = native_kinematics(model, ids)
    except NotImplementedError:  # a joint the compiled kinematics lacks: the numpy walk
        return _walked_frames(model, names, (base_positions, base_quaternions, joint_positions))
    theta = np.asarray(joint_positions, dtype=float)
    q = np.zeros((theta.shape[0], model.nq))
    q[:, model.joint_q_index] = theta
    if model.floating_base:
        quaternions = np.asarray(base_quaternions, dtype=float)
        q[:, :3] = base_positions
        q[:, 3:7] = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    rotations, positions = kinematics.frame_poses_rows(q)
    return {
        name: FramePoses(rotations=rotations[i], positions=positions[i])
        for i, name in enumerate(names)
    }


def _walked_frames(
    model: KinematicModel, frames: list[str], rows: tuple[FloatArray, FloatArray, FloatArray]
) -> dict[str, FramePoses]:
    """:func:`frame_trajectories` in numpy (``rows``: its base positions, base quaternions and
    joint positions), each frame's chain walked from the root over all rows at once (joints
    other than 1-DoF revolute or prismatic ones: pinocchio row by row)."""
    base_positions, base_quaternions, joint_positions = rows
    theta = np.asarray(joint_positions, dtype=float)
    k = theta.shape[0]
    q_columns = np.zeros((k, model.nq))
    q_columns[:, model.joint_q_index] = theta
    if model.floating_base:
        base_r = quaternions_to_matrices(base_quaternions)
        base_p = np.asarray(base_positions, dtype=float)
    else:
        base_r = np.broadcast_to(np.eye(3), (k, 3, 3))
        base_p = np.zeros((k, 3))
    result = {}
    handed = [base_r, base_p]
    first = 2 if model.floating_base else 1
    chains = {}  # frame name -> its joints, from the frame's parent up to the root's child
    for name in frames:
        chain = []
        j = int(model.model.frames[model.frame_id(name)].parentJoint)
        while j >= first:
            chain.append(j)
            j = int(model.model.parents[j])
        chains[name] = chain
    # the joints on more than one chain are placed once and kept (only those: keeping every
    # joint's (K, 3, 3) arrays costs more in fresh memory than it saves)
    shared = {j for j, n in Counter(j for c in chains.values() for j in c).items() if n > 1}
    #: shared joint -> (rotation, position) of its frame over the rows
    placed: dict[int, tuple[FloatArray, FloatArray]] = {}
    for name, chain in chains.items():
        fid = model.frame_id(name)
        frame = model.model.frames[fid]
        motions = [_joint_motion(model.model.joints[j]) for j in chain]
        known = [m for m in motions if m is not None]
        if len(known) != len(motions):
            result[name] = _pinocchio_rows(model, base_positions, base_quaternions, q_columns, fid)
            continue
        # from the deepest joint of the chain another frame's chain already placed
        done = next((i for i, j in enumerate(chain) if j in placed), len(chain))
        rotation, position = placed[chain[done]] if done < len(chain) else (base_r, base_p)
        for j, (kind, axis) in zip(reversed(chain[:done]), reversed(known[:done]), strict=True):
            placement = model.model.jointPlacements[j]
            position, rotation = _placed(position, rotation, placement)
            angles = q_columns[:, model.model.joints[j].idx_q]
            if kind == "revolute":
                rotation = _rotate_columns(rotation, axis, angles)
            else:
                position = position + _times(rotation, axis) * angles[:, None]
            if j in shared:
                placed[j] = (rotation, position)
        position, rotation = _placed(position, rotation, frame.placement)
        # each frame its own arrays, none of the caller's (an identity placement passes them on)
        rotation, position = (_own(a, handed) for a in (rotation, position))
        result[name] = FramePoses(rotations=rotation, positions=position)
    return result


def _own(array: FloatArray, handed: list[FloatArray]) -> FloatArray:
    """``array``, or a copy of it where it is in ``handed`` (arrays handed out or borrowed);
    recorded in ``handed``."""
    if any(array is other for other in handed):
        array = np.array(array)
    handed.append(array)
    return array


def _pinocchio_rows(
    model: KinematicModel,
    base_positions: FloatArray,
    base_quaternions: FloatArray,
    q_columns: FloatArray,
    frame_id: int,
) -> FramePoses:
    """Row-by-row pinocchio fallback of :func:`frame_trajectories` for one frame."""
    q_all = np.array(q_columns)
    if model.floating_base:
        q_all[:, :3] = base_positions
        q_all[:, 3:7] = np.asarray(base_quaternions) / np.linalg.norm(
            base_quaternions, axis=1, keepdims=True
        )
    k = q_all.shape[0]
    rotations, positions = np.empty((k, 3, 3)), np.empty((k, 3))
    for row in range(k):
        pin.framesForwardKinematics(model.model, model.data, q_all[row])
        pose = model.data.oMf[frame_id]
        rotations[row], positions[row] = pose.rotation, pose.translation
    return FramePoses(rotations=rotations, positions=positions)
