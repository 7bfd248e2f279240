"""Sole corners in the world (``metrics.world_points``): einsum's values bit for bit, so the skating
and ground figures of every report stay what they were."""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik.integration import so3_exp
from retarget.quality.metrics import world_points


@pytest.mark.parametrize("rows", [0, 1, 7, 5000])
def test_world_points_are_einsums_values_bit_for_bit(rows: int) -> None:
    rng = np.random.default_rng(rows)
    rotations = so3_exp(rng.standard_normal((rows, 3)) * 2.0)
    positions = rng.standard_normal((rows, 3))
    corners = rng.standard_normal((4, 3)) * 0.1
    expected = np.einsum("kij,cj->kci", rotations, corners) + positions[:, None, :]
    assert world_points(rotations, positions, corners).tobytes() == expected.tobytes()


def test_world_points_turn_and_move_the_local_points() -> None:
    turn = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])  # +90 deg about Z
    out = world_points(turn, np.array([[1.0, 2.0, 3.0]]), np.array([[0.1, 0.0, 0.0]]))
    np.testing.assert_allclose(out, [[[1.0, 2.1, 3.0]]], atol=1e-15)
