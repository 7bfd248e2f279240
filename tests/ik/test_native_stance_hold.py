"""The compiled ``hold_pelvis`` sequence (``StanceSolver.hold_sequence``, stance.cpp) against the
per-frame compiled solves it batches, and the stance check's answer against the solves themselves.

``hold_sequence`` solves frame after frame in C++ (each from the previous frame's configuration);
it must give bitwise what one ``solve`` call per frame gives (``set_pelvis_target``, ``solve``,
the frame placements reached), on each shipped robot's stance check, on a short swing with the
pelvis raised beyond the legs' reach (so the solves stop on their iteration count, not converged).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from retarget.ik.native_step import native_available
from retarget.robot import body_dimensions, load_robot
from retarget.robot.stance import HOLD_CONVERGED, StanceCheck

pytestmark = pytest.mark.skipif(
    not native_available(), reason="the compiled extension (retarget.ik._native) is not built"
)

FRAMES = 12


def _sequence(check: StanceCheck) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 2, 4, 4) feet, (N, 4, 4) pelvis targets, (N, 18) weights: the reference stance with
    the left foot swinging up and out and the pelvis target rising 0.4 m."""
    data = check.model.model.createData()
    pin.framesForwardKinematics(check.model.model, data, check.reference)
    left, right = (data.oMf[f].homogeneous.copy() for f in check.foot_ids)
    assert check.hold_id is not None
    pelvis = data.oMf[check.hold_id].homogeneous.copy()
    rise = np.linspace(0.0, 1.0, FRAMES)
    feet = np.stack([left, right])[None].repeat(FRAMES, axis=0)
    feet[:, 0, 2, 3] += 0.1 * rise
    feet[:, 0, 1, 3] += 0.2 * rise
    targets = pelvis[None].repeat(FRAMES, axis=0)
    targets[:, 2, 3] += 0.4 * rise
    weights = np.ones((FRAMES, 18))
    weights[:, [0, 1, 3, 4, 5]] = 0.02
    weights[:, 12:] = 0.1
    return feet, targets, weights


@pytest.mark.parametrize("name", ["jvrc1", "g1", "h1"])
def test_the_sequence_is_the_per_frame_solves(name: str) -> None:
    check = body_dimensions(load_robot(name)).stance_check
    assert isinstance(check, StanceCheck)
    native = check._native_hold_solver()
    assert native is not None
    feet, targets, weights = _sequence(check)
    start = check._start([feet[0, 0], feet[0, 1]])
    q_end, pelvis_out, feet_out = native.hold_sequence(
        start, feet, targets, weights, 1e-9, HOLD_CONVERGED
    )
    pm, data = check.model.model, check.model.model.createData()
    q = start
    for i in range(FRAMES):
        native.set_pelvis_target(targets[i])
        q, _ = native.solve(q, feet[i, 0], feet[i, 1], weights[i], 1e-9, HOLD_CONVERGED)
        pin.framesForwardKinematics(pm, data, q)
        np.testing.assert_array_equal(pelvis_out[i], data.oMf[check.hold_id].homogeneous)
        for side, fid in enumerate(check.foot_ids):
            np.testing.assert_array_equal(feet_out[i, side], data.oMf[fid].translation)
    np.testing.assert_array_equal(q_end, q)
    # the pelvis target rose beyond the legs: the last pelvis is below it, the feet near theirs
    assert pelvis_out[-1, 2, 3] < targets[-1, 2, 3] - 0.05
    np.testing.assert_allclose(feet_out[:, 1], feet[:, 1, :3, 3], atol=5e-3)
    # and hold_pelvis answers with it
    reached, reached_feet = check.hold_pelvis(feet, targets, weights)
    np.testing.assert_array_equal(reached, pelvis_out)
    np.testing.assert_array_equal(reached_feet, feet_out)


def test_a_sequence_of_mismatched_arrays_is_refused() -> None:
    check = body_dimensions(load_robot("jvrc1")).stance_check
    assert isinstance(check, StanceCheck)
    native = check._native_hold_solver()
    feet, targets, weights = _sequence(check)
    start = check._start([feet[0, 0], feet[0, 1]])
    with pytest.raises(ValueError, match="weights"):
        native.hold_sequence(start, feet, targets, weights[:-1], 1e-9, HOLD_CONVERGED)
    with pytest.raises(ValueError, match="pelvis"):
        native.hold_sequence(start, feet, targets[:, :3], weights, 1e-9, HOLD_CONVERGED)
