"""Forward kinematics of a BVH skeleton, vectorised over frames.

Conventions (those of every BVH exporter we know):

- a joint's local rotation is the product of its rotation channels *in file order*: channels
  ``Zrotation Xrotation Yrotation`` give ``R = Rz(a) @ Rx(b) @ Ry(c)``; angles in degrees;
- a joint's local translation is its ``OFFSET``, except that each position channel present
  (``Xposition`` ...) *replaces* the matching offset component for that frame. This is what the
  shipped files need: LAFAN1's root offset equals its first frame's position, and Bandai Namco's
  non-root joints carry position channels that equal their offsets;
- world pose: ``R_w[j] = R_w[p] @ R_local[j]`` and ``p_w[j] = p_w[p] + R_w[p] @ t_local[j]``.

The loop runs over joints (tens), each step is a numpy operation over all frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from retarget.mocap.bvh import BVHClip

FloatArray = npt.NDArray[np.float64]

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


@dataclass(frozen=True)
class JointPoses:
    """World poses of every joint for every frame, in file units and file axes.

    Attributes:
        positions: (N, J, 3) joint positions [file units].
        rotations: (N, J, 3, 3) world-from-joint rotation matrices.
    """

    positions: FloatArray
    rotations: FloatArray


def axis_rotations(axis: str, angles_rad: FloatArray) -> FloatArray:
    """Rotation matrices about a principal axis.

    Args:
        axis: "X", "Y" or "Z".
        angles_rad: (N,) angles [rad].

    Returns:
        (N, 3, 3) rotation matrices.
    """
    c = np.cos(angles_rad)
    s = np.sin(angles_rad)
    out = np.zeros(angles_rad.shape + (3, 3))
    i = _AXIS_INDEX[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., j, k] = -s
    out[..., k, j] = s
    return out


def local_transforms(clip: BVHClip) -> tuple[FloatArray, FloatArray]:
    """Local rotation and translation of every joint for every frame.

    Args:
        clip: the parsed BVH.

    Returns:
        (N, J, 3, 3) local rotations and (N, J, 3) local translations [file units].
    """
    frames = clip.frame_count
    count = len(clip.joints)
    rotations = np.empty((frames, count, 3, 3))
    translations = np.empty((frames, count, 3))
    values = clip.channel_values
    for index, joint in enumerate(clip.joints):
        rotation = np.broadcast_to(np.eye(3), (frames, 3, 3))
        translation = np.broadcast_to(joint.offset, (frames, 3)).copy()
        for k, channel in enumerate(joint.channels):
            column = values[:, joint.first_channel + k]
            axis = channel[0]
            if channel.endswith("position"):
                translation[:, _AXIS_INDEX[axis]] = column
            else:
                rotation = rotation @ axis_rotations(axis, np.radians(column))
        rotations[:, index] = rotation
        translations[:, index] = translation
    return rotations, translations


def forward_kinematics(clip: BVHClip) -> JointPoses:
    """World pose of every joint (End Sites included) for every frame.

    Args:
        clip: the parsed BVH.

    Returns:
        World positions and rotations in file units and file axes.
    """
    local_rotations, local_translations = local_transforms(clip)
    world_rotations = np.empty_like(local_rotations)
    world_positions = np.empty_like(local_translations)
    for index, joint in enumerate(clip.joints):
        if joint.parent < 0:
            world_rotations[:, index] = local_rotations[:, index]
            world_positions[:, index] = local_translations[:, index]
            continue
        parent_rotation = world_rotations[:, joint.parent]
        world_rotations[:, index] = parent_rotation @ local_rotations[:, index]
        world_positions[:, index] = world_positions[:, joint.parent] + np.einsum(
            "nij,nj->ni", parent_rotation, local_translations[:, index]
        )
    return JointPoses(positions=world_positions, rotations=world_rotations)
