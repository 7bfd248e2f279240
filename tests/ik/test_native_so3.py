"""The compiled SO(3) exponential is numpy's formula bit for bit (``integration.so3_exp``): the
targets of every step are formed with it, and a changed bit moves every trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.integration import so3_exp, so3_exp_numpy, so3_exp_times


def _rotation_vectors() -> np.ndarray:
    """(N, 3): random directions at scales from below the series threshold (1e-8) to 10 rad,
    and the special ones: zero (both signs), one axis, exactly the threshold."""
    rng = np.random.default_rng(11)
    scales = 10.0 ** rng.uniform(-12.0, 1.0, size=(20000, 1))
    random = rng.standard_normal((20000, 3)) * scales
    special = np.array(
        [
            [0.0, 0.0, 0.0],
            [-0.0, -0.0, -0.0],
            [0.0, -0.0, 0.0],
            [1e-8, 0.0, 0.0],
            [0.0, 0.0, -3.0],
            [np.pi, 0.0, 0.0],
            [0.0, 2e-9, -0.0],
            [1.0, 1.0, 1.0],
        ]
    )
    return np.vstack([random, special])


def test_compiled_exponential_is_the_numpy_formula_bit_for_bit() -> None:
    omega = _rotation_vectors()
    compiled, reference = so3_exp(omega), so3_exp_numpy(omega)
    assert compiled.shape == reference.shape == (omega.shape[0], 3, 3)
    assert compiled.tobytes() == reference.tobytes()  # signed zeros included


@pytest.mark.parametrize("shape", [(3,), (4, 5, 3), (0, 3)])
def test_compiled_exponential_keeps_the_batch_shape(shape: tuple[int, ...]) -> None:
    omega = np.random.default_rng(12).standard_normal(shape)
    assert so3_exp(omega).shape == shape[:-1] + (3, 3)
    assert so3_exp(omega).tobytes() == so3_exp_numpy(omega).tobytes()


def test_exponential_times_rotations_is_the_numpy_product_bit_for_bit() -> None:
    omega = _rotation_vectors()
    rotations = so3_exp_numpy(np.random.default_rng(13).standard_normal(omega.shape))
    # a strided view, as a table's rows taken by step (the product reads a contiguous copy)
    strided = np.repeat(rotations, 2, axis=0)[::2]
    product = so3_exp_times(omega, strided)
    assert product.tobytes() == (so3_exp_numpy(omega) @ rotations).tobytes()


def test_exponential_is_a_rotation_about_its_vector() -> None:
    omega = np.array([[0.0, 0.0, 0.5], [0.3, -0.2, 0.1]])
    R = so3_exp(omega)
    np.testing.assert_allclose(
        R[0], [[np.cos(0.5), -np.sin(0.5), 0], [np.sin(0.5), np.cos(0.5), 0], [0, 0, 1]], atol=1e-15
    )
    np.testing.assert_allclose(R[1] @ omega[1], omega[1], atol=1e-15)
    np.testing.assert_allclose(
        R @ np.transpose(R, (0, 2, 1)), np.broadcast_to(np.eye(3), R.shape), atol=1e-15
    )
