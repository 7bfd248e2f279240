"""Vectorised forward kinematics against an independent per-frame composition (scipy Rotation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from retarget.mocap.bvh import BVHClip, read_bvh
from retarget.mocap.skeleton import forward_kinematics

DATA = Path(__file__).resolve().parents[2] / "data"
CLIPS = {
    "lafan1": DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh",
    "bandai": DATA / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh",
    "cmu": DATA / "cmu" / "fairmotion" / "01_01.bvh",
    "geno": DATA / "geno" / "Geno_bind.bvh",
}


def _reference_pose(clip: BVHClip, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """One frame's world poses, composed joint by joint with scipy intrinsic Euler angles."""
    positions, rotations = [], []
    row = clip.channel_values[frame]
    for joint in clip.joints:
        translation = joint.offset.astype(float).copy()
        order, angles = "", []
        for k, channel in enumerate(joint.channels):
            value = row[joint.first_channel + k]
            if channel.endswith("position"):
                translation["XYZ".index(channel[0])] = value
            else:
                order += channel[0]
                angles.append(value)
        local = Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
        if joint.parent < 0:
            rotations.append(local)
            positions.append(translation)
        else:
            parent = rotations[joint.parent]
            rotations.append(parent * local)
            positions.append(positions[joint.parent] + parent.apply(translation))
    return np.array(positions), np.stack([r.as_matrix() for r in rotations])


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_fk_matches_per_frame_composition(name: str) -> None:
    clip = read_bvh(CLIPS[name])
    poses = forward_kinematics(clip)
    frames = np.unique(np.linspace(0, clip.frame_count - 1, 7).astype(int))
    worst_position = worst_rotation = 0.0
    for frame in frames:
        positions, rotations = _reference_pose(clip, int(frame))
        worst_position = max(
            worst_position, float(np.abs(poses.positions[frame] - positions).max())
        )
        worst_rotation = max(
            worst_rotation, float(np.abs(poses.rotations[frame] - rotations).max())
        )
    assert worst_position < 1e-9 * max(1.0, float(np.abs(poses.positions).max()))
    assert worst_rotation < 1e-12


def test_bone_lengths_are_rigid_over_frames() -> None:
    clip = read_bvh(CLIPS["lafan1"])
    poses = forward_kinematics(clip)
    parents = [j.parent for j in clip.joints]
    for index, parent in enumerate(parents):
        if parent < 0:
            continue
        length = np.linalg.norm(poses.positions[:, index] - poses.positions[:, parent], axis=1)
        np.testing.assert_allclose(length, np.linalg.norm(clip.joints[index].offset), atol=1e-9)
