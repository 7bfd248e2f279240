"""World poses of many links over many rows, the tree walked once (numpy, no per-row loop).

``retarget.robot.kinematics.frame_trajectories`` walks each frame's chain from the root: right for
a handful of frames, but self-collision needs every link (35 on JVRC-1 and G1), whose chains share
most of their joints. Here every joint's world pose is computed once, parents first, and each link
frame is its joint's pose times the frame's placement. Joints other than 1-DoF revolute or
prismatic ones fall back to ``frame_trajectories``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from retarget.ik.model import KinematicModel
from retarget.robot.kinematics import (
    FramePoses,
    _joint_motion,
    _rotate_columns,
    _times,
    frame_trajectories,
    quaternions_to_matrices,
)

FloatArray = npt.NDArray[np.float64]


def body_frame_trajectories(
    model: KinematicModel,
    base_positions: FloatArray,
    base_quaternions: FloatArray,
    joint_positions: FloatArray,
    bodies: Sequence[str],
) -> dict[str, FramePoses]:
    """World poses of the named link (body) frames for every row.

    Args:
        model: the robot model.
        base_positions: (K, 3) root positions [m] (ignored for a fixed base).
        base_quaternions: (K, 4) root orientations (x, y, z, w).
        joint_positions: (K, J) joint positions in ``model.joint_names`` order [rad or m].
        bodies: link names (body frames of the model).
    """
    pm = model.model
    theta = np.asarray(joint_positions, dtype=float)
    k = theta.shape[0]
    q = np.zeros((k, model.nq))
    q[:, model.joint_q_index] = theta
    frames = {name: pm.frames[pm.getFrameId(name, pin.FrameType.BODY)] for name in bodies}
    needed: set[int] = set()
    for frame in frames.values():
        j = int(frame.parentJoint)
        while j > 0 and j not in needed:
            needed.add(j)
            j = int(pm.parents[j])
    motions = {j: _joint_motion(pm.joints[j]) for j in needed}
    first = 2 if model.floating_base else 1
    if any(motions[j] is None for j in needed if j >= first):
        return frame_trajectories(model, base_positions, base_quaternions, theta, bodies)
    poses: dict[int, tuple[FloatArray, FloatArray]] = {
        0: (np.broadcast_to(np.eye(3), (k, 3, 3)), np.zeros((k, 3)))
    }
    if model.floating_base:
        poses[1] = (
            quaternions_to_matrices(base_quaternions),
            np.asarray(base_positions, dtype=float),
        )
    for j in sorted(needed):
        if j < first:
            continue
        rotation, position = poses[int(pm.parents[j])]
        placement = pm.jointPlacements[j]
        position = position + _times(rotation, placement.translation)
        if not _is_identity(placement.rotation):
            rotation = _times(rotation, placement.rotation)
        kind, axis = motions[j]  # type: ignore[misc]
        angles = q[:, pm.joints[j].idx_q]
        if kind == "revolute":
            rotation = _rotate_columns(rotation, axis, angles)
        else:
            position = position + _times(rotation, axis) * angles[:, None]
        poses[j] = (rotation, position)
    result = {}
    for name, frame in frames.items():
        rotation, position = poses[int(frame.parentJoint)]
        result[name] = FramePoses(
            rotations=(
                rotation
                if _is_identity(frame.placement.rotation)
                else _times(rotation, frame.placement.rotation)
            ),
            positions=position + _times(rotation, frame.placement.translation),
        )
    return result


def _is_identity(rotation: FloatArray) -> bool:
    """Whether a placement's rotation is exactly the identity (most URDF joints): no product."""
    return bool(np.array_equal(np.asarray(rotation), np.eye(3)))
