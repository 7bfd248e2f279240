"""The recording's quaternions agree with scipy's rotations (up to the sign of a quaternion)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from retarget.writers.quaternions import matrix_quaternions, rotate, rpy_quaternion


def _same_rotation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest component difference of two quaternion sets, q and -q being the same rotation."""
    return float(np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1)).max())


def test_matrix_quaternions_of_random_and_half_turn_rotations() -> None:
    rotations = Rotation.random(5000, random_state=3)
    half_turns = Rotation.from_rotvec(np.pi * np.eye(3))  # w = 0: the branches off w
    both = Rotation.concatenate([rotations, half_turns, Rotation.identity()])
    ours = matrix_quaternions(both.as_matrix())
    assert _same_rotation(ours, both.as_quat()) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, atol=1e-14)


def test_urdf_roll_pitch_yaw_and_rotating_vectors() -> None:
    rng = np.random.default_rng(5)
    for rpy in rng.uniform(-np.pi, np.pi, (50, 3)):
        reference = Rotation.from_euler("xyz", rpy)
        ours = rpy_quaternion(tuple(rpy))
        assert _same_rotation(ours, reference.as_quat()) < 1e-14
        vectors = rng.normal(size=(7, 3))
        np.testing.assert_allclose(rotate(ours, vectors), reference.apply(vectors), atol=1e-14)
