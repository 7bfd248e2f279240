"""The compiled stance solve (retarget/ik/native/stance.cpp) against the Python loop it mirrors.

Each robot's stance check (as ``body_dimensions`` builds it: H1 with the pelvis level) solves the
same foot poses both ways: around the reference stance, reachable ones and ones out of reach (feet
far apart, turned, raised, tilted).

The two differ by roundings only (numpy's BLAS sums its products in another order, with FMA), but
the solve magnifies roundings: the QP's Hessian ``JᵀJ + 1e-6 I`` has eigenvalues 1e-6 along the
redundant directions (root and legs: 18 variables, 12 rows on JVRC-1), so an ulp of ``Jᵀe`` moves
a step there by ~1e-10 |e|, and nothing pulls it back. A stance reached in a few iterations agrees
to ~2e-10; one out of reach, whose error stays large for all 40 iterations, to ~1e-8 (G1). The
Python loop alone does as much with its start moved by one ulp (measured: G1 2e-9, JVRC-1 6e-10).
"""

from __future__ import annotations

import pickle
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest

import retarget.ik.native_model as native_model
from retarget.ik import native_step
from retarget.ik.native_step import native_available
from retarget.robot import body_dimensions, load_robot
from retarget.robot.stance import CHECK_TOLERANCE, StanceCheck

needs_native = pytest.mark.skipif(
    not native_available(), reason="the compiled extension (retarget.ik._native) is not built"
)

#: largest configuration difference allowed [m, rad and quaternion units]: stances reached
#: (error under CHECK_TOLERANCE), and stances out of reach (module docstring)
Q_TOLERANCE, Q_TOLERANCE_UNREACHED = 1e-9, 1e-7
#: largest error difference allowed: absolute [m and rad], relative [-] (reached, out of reach)
ERROR_ABSOLUTE, ERROR_RELATIVE, ERROR_RELATIVE_UNREACHED = 1e-12, 1e-9, 1e-7

_CHECKS: dict[str, StanceCheck] = {}


def _check(name: str) -> StanceCheck:
    if name not in _CHECKS:
        check = body_dimensions(load_robot(name)).stance_check
        assert isinstance(check, StanceCheck)
        _CHECKS[name] = check
    return _CHECKS[name]


def _moved(
    rest: np.ndarray,
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
    yaw: float = 0.0,
    roll: float = 0.0,
) -> np.ndarray:
    """``rest`` moved by ``shift`` [m] and turned by ``roll`` then ``yaw`` [rad] (world axes)."""
    out = rest.copy()
    out[:3, 3] += shift
    out[:3, :3] = pin.rpy.rpyToMatrix(roll, 0.0, yaw) @ rest[:3, :3]
    return out


def _pairs(check: StanceCheck) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """30 (label, left, right) foot pose pairs around the reference stance.

    The left foot of each built pair is nudged (11 mm forward, 6 mm out, 1°): a pair mirror
    symmetric about the robot's sagittal plane starts the solve on a ridge, and which side it
    leaves it by is decided by the last bit of a rounding (the Python loop with its start moved
    by an ulp does not find the same stance either).
    """
    rest_left, right = check._rest

    def left(shift: tuple[float, float, float] = (0.0, 0.0, 0.0), **turn: float) -> np.ndarray:
        nudged = (shift[0] + 0.011, shift[1] + 0.006, shift[2])
        return _moved(
            rest_left, nudged, yaw=turn.get("yaw", 0.0) + 0.017, roll=turn.get("roll", 0.0)
        )

    yield "reference", rest_left, right
    yield "both forward", left((0.1, 0, 0)), _moved(right, (0.1, 0, 0))
    yield "step", left((0.15, 0, 0)), _moved(right, (-0.15, 0, 0))
    yield "long step", left((0.4, 0, 0)), _moved(right, (-0.4, 0, 0))
    yield "narrow", left((0, -0.03, 0)), _moved(right, (0, 0.03, 0))
    yield "wide", left((0, 0.1, 0)), _moved(right, (0, -0.1, 0))
    yield "far apart", left((0, 0.4, 0)), _moved(right, (0, -0.4, 0))
    yield "very far apart", left((0.3, 0.8, 0)), _moved(right, (-0.3, -0.8, 0))
    yield "crossed", left((0, -0.35, 0)), _moved(right, (0, 0.35, 0))
    yield "toe out", left(yaw=0.3), _moved(right, yaw=-0.3)
    yield "toe in", left(yaw=-0.3), _moved(right, yaw=0.3)
    yield "turned apart", left(yaw=1.2), _moved(right, yaw=-1.2)
    yield "both turned", left(yaw=0.9), _moved(right, yaw=0.9)
    yield "half turn", left(yaw=np.pi), right
    yield "left raised", left((0, 0, 0.1)), right
    yield "right raised", left(), _moved(right, (0, 0, 0.3))
    yield "raised high", left((0, 0, 0.7)), right
    yield "both lowered", left((0, 0, -0.1)), _moved(right, (0, 0, -0.1))
    yield "tilted", left(roll=0.25), right
    yield "tilted far", left(roll=0.8), _moved(right, roll=-0.8)
    yield "kick landing", left((0.05, 0.3, 0), yaw=-0.35), _moved(right, yaw=-0.35)
    rng = np.random.default_rng(7)
    for k in range(9):
        size = 0.05 * (k + 1)
        poses = [
            _moved(
                rest,
                tuple(rng.normal(0.0, size, 3) * [1.0, 1.0, 0.3]),
                yaw=float(rng.normal(0.0, 3 * size)),
                roll=float(rng.normal(0.0, 0.2 * size)),
            )
            for rest in (rest_left, right)
        ]
        yield f"random {k}", poses[0], poses[1]


def _both(
    monkeypatch: pytest.MonkeyPatch, run: object, *args: object, **kwargs: object
) -> tuple[object, object]:
    """``run(*args, **kwargs)`` with the Python loop, then with the compiled solve."""
    monkeypatch.setenv(native_step.ENV_SWITCH, "0")
    python = run(*args, **kwargs)  # type: ignore[operator]
    monkeypatch.delenv(native_step.ENV_SWITCH)
    compiled = run(*args, **kwargs)  # type: ignore[operator]
    return python, compiled


def _same_error(a: float, b: float, relative: float) -> bool:
    return abs(a - b) <= max(ERROR_ABSOLUTE, relative * abs(a))


@needs_native
@pytest.mark.parametrize("name", ["jvrc1", "g1", "h1"])
def test_the_compiled_solve_is_the_python_one(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    check = _check(name)
    assert check.rows == (14 if name == "h1" else 12)  # H1: no ankle roll, the pelvis level
    solved = reachable = 0
    for label, left, right in _pairs(check):
        for kwargs in ({}, {"enough": 5e-5}, {"converged": 1e-5}):
            (qp, ep), (qn, en) = _both(monkeypatch, check.solve, left, right, **kwargs)  # type: ignore[misc]
            reached = ep < CHECK_TOLERANCE
            q_tolerance = Q_TOLERANCE if reached else Q_TOLERANCE_UNREACHED
            relative = ERROR_RELATIVE if reached else ERROR_RELATIVE_UNREACHED
            assert np.abs(qp - qn).max() <= q_tolerance, (label, kwargs)
            assert _same_error(ep, en, relative), (label, kwargs, ep, en)
            solved += 1
        verdicts = _both(monkeypatch, check, left, right)
        assert verdicts[0] == verdicts[1], label
        reachable += bool(verdicts[0])
    assert check._native is not None  # the compiled solve ran
    assert solved == 90
    assert reachable >= 5 and solved // 3 - reachable >= 3  # both kinds of stance were asked


@needs_native
@pytest.mark.parametrize("name", ["jvrc1", "g1", "h1"])
def test_compiled_projections_are_the_python_ones(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    check = _check(name)
    left, right = check._rest
    found = 0
    landings = [
        ((0.0, 0.0, 0.0), 0.0),
        ((0.2, 0.05, 0.0), 0.2),
        ((0.05, 0.3, 0.0), -0.35),  # the kick landing beside the standing foot
        ((0.0, 0.6, 0.0), 0.0),
        ((-0.1, -0.3, 0.0), 0.5),  # crossing under the standing foot
        ((0.0, 0.0, 0.0), 1.4),
    ]
    for side in (0, 1):
        standing = right if side == 0 else left
        rest = left if side == 0 else right
        sign = 1.0 if side == 0 else -1.0
        for (dx, dy, dz), yaw in landings:
            landing = _moved(rest, (dx, sign * dy, dz), yaw=sign * yaw)
            python, compiled = _both(monkeypatch, check.project, standing, landing, side)
            assert (python is None) == (compiled is None), (side, dx, dy, yaw)
            if python is not None:
                assert np.abs(np.asarray(python) - np.asarray(compiled)).max() <= Q_TOLERANCE
                found += 1
    assert found >= 6


@needs_native
def test_the_model_data_is_left_at_the_configuration_returned(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    check = _check("h1")
    left, right = check._rest
    q, _ = check.solve(_moved(left, (0.1, 0.1, 0.0), yaw=0.4), right)
    assert check._native is not None
    expected = check.model.model.createData()
    pin.framesForwardKinematics(check.model.model, expected, q)
    for fid in [*check.foot_ids, check.pelvis_id]:
        np.testing.assert_array_equal(
            check._data.oMf[fid].homogeneous, expected.oMf[fid].homogeneous
        )


def test_retarget_native_0_runs_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(native_step.ENV_SWITCH, "0")
    check = body_dimensions(load_robot("jvrc1")).stance_check
    assert isinstance(check, StanceCheck)
    assert check(*check._rest)
    assert check._native is None


@needs_native
def test_a_model_the_compiled_kinematics_do_not_cover_runs_the_python_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def unsupported(*_: object) -> None:
        raise NotImplementedError("a spherical joint")

    monkeypatch.setattr(native_model, "native_kinematics", unsupported)
    check = body_dimensions(load_robot("jvrc1")).stance_check
    assert isinstance(check, StanceCheck)
    assert check(*check._rest)
    assert check._native is None and check._native_unsupported


@needs_native
def test_a_check_pickles_after_a_compiled_solve() -> None:
    check = _check("jvrc1")
    left, right = check._rest
    turned = _moved(left, yaw=0.3)
    q, error = check.solve(turned, right)
    assert check._native is not None
    copy = pickle.loads(pickle.dumps(check))
    assert copy._native is None  # rebuilt on its first solve
    q2, error2 = copy.solve(turned, right)
    np.testing.assert_array_equal(q, q2)
    assert error == error2
