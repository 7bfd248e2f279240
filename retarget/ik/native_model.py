"""Build the compiled kinematics (``retarget.ik._native.Kinematics``) of a :class:`KinematicModel`.

The compiled class re-implements pinocchio's forward kinematics, ``LOCAL_WORLD_ALIGNED`` frame
Jacobians, ``integrate`` and ``difference`` for the joint types of the shipped humanoids (free-flyer
root, revolute and prismatic joints about a coordinate axis or an arbitrary unit axis); it agrees
with pinocchio to a few ulps (``retarget/ik/native/kinematics.hpp``).

It copies the model when built: frames added to the model later (``add_point_frame``) are not in it.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from retarget.ik.model import KinematicModel

#: ``rt::JointType`` codes of kinematics.hpp
FREE_FLYER, REVOLUTE, REVOLUTE_UNALIGNED, PRISMATIC, PRISMATIC_UNALIGNED = range(5)

#: pinocchio joint model short name -> (type code, axis or None when read from the joint)
_JOINT_TYPES: dict[str, tuple[int, tuple[float, float, float] | None]] = {
    "JointModelFreeFlyer": (FREE_FLYER, (0.0, 0.0, 0.0)),
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)),
    "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (REVOLUTE_UNALIGNED, None),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)),
    "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": (PRISMATIC_UNALIGNED, None),
}


def native_kinematics(model: KinematicModel, frame_ids: Sequence[int]) -> Any:
    """The compiled kinematics of ``model`` with ``frame_ids`` registered.

    Args:
        model: the kinematic model (its pinocchio model is copied).
        frame_ids: pinocchio frame ids; the compiled object refers to them by their position in
            this sequence (``frame_pose(k)`` is the pose of frame ``frame_ids[k]``).

    Returns:
        A ``retarget.ik._native.Kinematics``.

    Raises:
        ImportError: the compiled extension is not built.
        NotImplementedError: the model has a joint of another type (spherical, planar, unbounded
            revolute, mimic, ...); the message names the joint.
        IndexError: a frame id is not a frame of the model.
    """
    native = importlib.import_module("retarget.ik._native")
    pm = model.model
    n = pm.njoints - 1
    parents = np.zeros(n, dtype=np.int32)
    types = np.zeros(n, dtype=np.int32)
    axes = np.zeros((n, 3))
    joint_rotations = np.zeros((n, 3, 3))
    joint_translations = np.zeros((n, 3))
    idx_q = np.zeros(n, dtype=np.int32)
    idx_v = np.zeros(n, dtype=np.int32)
    for k in range(n):
        i = k + 1
        joint = pm.joints[i]
        kind = joint.shortname()
        if kind not in _JOINT_TYPES:
            raise NotImplementedError(
                f"{model.name}: joint '{pm.names[i]}' is a {kind}; the compiled kinematics "
                f"supports only {', '.join(sorted(_JOINT_TYPES))}"
            )
        code, axis = _JOINT_TYPES[kind]
        types[k] = code
        axes[k] = axis if axis is not None else np.asarray(joint.extract().axis, dtype=float)
        parents[k] = pm.parents[i]
        placement = pm.jointPlacements[i]
        joint_rotations[k] = placement.rotation
        joint_translations[k] = placement.translation
        idx_q[k] = joint.idx_q
        idx_v[k] = joint.idx_v
    nf = len(frame_ids)
    frame_parents = np.zeros(nf, dtype=np.int32)
    frame_rotations = np.zeros((nf, 3, 3))
    frame_translations = np.zeros((nf, 3))
    for k, fid in enumerate(frame_ids):
        if not 0 <= int(fid) < pm.nframes:
            raise IndexError(f"{model.name}: no frame with id {fid} (the model has {pm.nframes})")
        frame = pm.frames[int(fid)]
        frame_parents[k] = frame.parentJoint
        frame_rotations[k] = frame.placement.rotation
        frame_translations[k] = frame.placement.translation
    return native.Kinematics(
        parents,
        types,
        axes,
        joint_rotations,
        joint_translations,
        idx_q,
        idx_v,
        int(pm.nq),
        int(pm.nv),
        frame_parents,
        frame_rotations,
        frame_translations,
    )
