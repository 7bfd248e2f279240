"""numpy rotation helpers against scipy's Rotation (the independent reference)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from retarget.mapping.rotations import (
    along_geodesic,
    exp_rotations,
    log_rotations,
    quaternions_from_rotations,
    rotation_angles,
    rotation_between,
    smooth_rotations,
)

RANDOM = Rotation.random(500, random_state=7)


def test_log_exp_and_quaternions_match_scipy() -> None:
    matrices = RANDOM.as_matrix()
    np.testing.assert_allclose(log_rotations(matrices), RANDOM.as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(exp_rotations(RANDOM.as_rotvec()), matrices, atol=1e-12)
    reference = RANDOM.as_quat()
    reference[reference[:, 3] < 0] *= -1.0
    np.testing.assert_allclose(quaternions_from_rotations(matrices), reference, atol=1e-12)


def test_log_near_zero_and_half_turn() -> None:
    vectors = np.array([[0.0, 0.0, 0.0], [1e-10, 0.0, 0.0], [0.0, np.pi - 1e-9, 0.0]])
    np.testing.assert_allclose(log_rotations(exp_rotations(vectors)), vectors, atol=1e-9)
    half_turn = Rotation.from_rotvec([0.0, 0.0, np.pi]).as_matrix()
    assert rotation_angles(half_turn) == np.pi


def test_geodesic_ends_and_middle() -> None:
    start, stop = RANDOM[:50].as_matrix(), RANDOM[50:100].as_matrix()
    np.testing.assert_allclose(along_geodesic(start, stop, np.zeros(50)), start, atol=1e-12)
    np.testing.assert_allclose(along_geodesic(start, stop, np.ones(50)), stop, atol=1e-12)
    middle = along_geodesic(start, stop, np.full(50, 0.5))
    to_middle = rotation_angles(np.swapaxes(start, 1, 2) @ middle)
    to_stop = rotation_angles(np.swapaxes(middle, 1, 2) @ stop)
    np.testing.assert_allclose(to_middle, to_stop, atol=1e-12)


def test_rotation_between_directions() -> None:
    rng = np.random.default_rng(3)
    for a, b in rng.standard_normal((20, 2, 3)):
        turn = rotation_between(a, b)
        np.testing.assert_allclose(
            turn @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-12
        )
    opposite = rotation_between(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -2.0]))
    np.testing.assert_allclose(opposite @ [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], atol=1e-12)


def test_smoothing_removes_noise_and_keeps_a_steady_turn() -> None:
    frames = 200
    steady = Rotation.from_rotvec(
        np.outer(np.linspace(0.0, 2.0, frames), [0.3, 0.5, 0.8])
    ).as_matrix()
    rng = np.random.default_rng(5)
    noisy = exp_rotations(0.05 * rng.standard_normal((frames, 3))) @ steady
    smoothed = smooth_rotations(noisy, 9)
    error_before = rotation_angles(np.swapaxes(steady, 1, 2) @ noisy)
    error_after = rotation_angles(np.swapaxes(steady, 1, 2) @ smoothed)
    assert error_after.mean() < 0.45 * error_before.mean()
    # a constant-rate turn is a fixed point (but at the edges, where the window is one-sided)
    inner = smooth_rotations(steady, 9)[10:-10]
    np.testing.assert_allclose(inner, steady[10:-10], atol=1e-9)


def test_mapping_imports_without_scipy() -> None:
    """``scipy.spatial`` alone cost the mapping about a second of start-up."""
    code = "import sys, retarget.mapping.targets; print('scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
