"""The compiled step's QP (the vendored DAQP, patched for speed) against the ``daqp`` package.

The vendored copy skips exact zeros: the columns of ``C`` a block of rows does not touch, and the
trailing variables whose Hessian rows have no off-diagonal entry (the soft rows' slacks and the
decoupled time of the step's QP). These QPs have that shape (a dense block, a time with velocity
rows ``|Δq_j| <= v_j T``, soft rows with their slacks, equality rows), with limits that bind.
"""

from __future__ import annotations

import numpy as np
import pytest

from retarget.ik import (
    _native,  # type: ignore[attr-defined]
    qp,
)

INF = np.inf


def _step_qp(
    rng: np.random.Generator, nv: int, soft: int, coupled_time: bool
) -> tuple[np.ndarray, ...]:
    """A QP of the step's form: x = [Δq (nv), T, slacks (soft)]."""
    n = nv + 1 + soft
    J = rng.normal(size=(2 * nv, nv)) * (rng.random((2 * nv, nv)) < 0.4)  # sparse task rows
    H = np.zeros((n, n))
    H[:nv, :nv] = J.T @ J + 1e-2 * np.eye(nv)
    H[nv, nv] = 1.0
    H[nv + 1 :, nv + 1 :] = 1e3 * np.eye(soft)
    if coupled_time:  # eq. 7's K e T: the time no longer decoupled
        H[:nv, nv] = H[nv, :nv] = 0.1 * rng.normal(size=nv)
    f = np.zeros(n)
    f[:nv] = -J.T @ rng.normal(size=2 * nv) * 50.0  # beyond the velocity limits at T = ε
    rows, lower, upper = [], [], []
    velocity = 0.5 + rng.random(nv)
    feasible = np.concatenate([0.1 * velocity * rng.uniform(-1.0, 1.0, nv), [0.2], np.zeros(soft)])
    for _ in range(2):  # equality rows (a foot's), with the time column, met by `feasible`
        row = np.zeros(n)
        row[: nv // 2] = rng.normal(size=nv // 2)
        row[nv] = -rng.normal()
        rows.append(row)
        lower.append(float(row @ feasible))
        upper.append(lower[-1])
    for j in range(nv):  # Δq_j - v_j T <= 0 and Δq_j + v_j T >= 0
        row = np.zeros(n)
        row[j], row[nv] = 1.0, -velocity[j]
        rows.append(row)
        lower.append(-INF)
        upper.append(0.0)
        row = np.zeros(n)
        row[j], row[nv] = 1.0, velocity[j]
        rows.append(row)
        lower.append(0.0)
        upper.append(INF)
    for r in range(soft):  # a Δq - b T - s <= c
        row = np.zeros(n)
        row[nv // 2 : nv] = rng.normal(size=nv - nv // 2)
        row[nv] = -0.5
        row[nv + 1 + r] = -1.0
        rows.append(row)
        lower.append(-INF)
        upper.append(-0.05)
    x_lower = np.concatenate([-0.3 * np.ones(nv), [0.01], np.zeros(soft)])
    x_upper = np.concatenate([0.3 * np.ones(nv), [2.0], np.full(soft, INF)])
    return H, f, np.array(rows), np.array(lower), np.array(upper), x_lower, x_upper


@pytest.mark.parametrize("coupled_time", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_compiled_qp_matches_daqp(seed: int, coupled_time: bool) -> None:
    rng = np.random.default_rng(seed)
    H, f, C, lower, upper, x_lower, x_upper = _step_qp(
        rng, nv=9 + seed, soft=3, coupled_time=coupled_time
    )
    reference = qp.solve(qp.QPProblem(H, f, C, lower, upper, x_lower, x_upper), "daqp")
    assert reference.found
    x = _native.daqp_solve(H, f, C, lower, upper, x_lower, x_upper)
    assert x is not None
    np.testing.assert_allclose(x, reference.x, rtol=0.0, atol=1e-9)
    # the limits bind: some velocity row or joint bound is active
    nv = H.shape[0] - 4
    velocity = -C[2 : 2 + 2 * nv : 2, nv]  # the rows Δq_j - v_j T <= 0
    assert np.all(velocity > 0.0)
    at_velocity = np.isclose((np.abs(x[:nv]) / velocity).max(), x[nv], atol=1e-9)
    at_bound = np.isclose(np.abs(x[:nv]).max(), 0.3, atol=1e-9)
    assert at_velocity or at_bound


def test_compiled_qp_rejects_mismatched_shapes() -> None:
    H = np.eye(2)
    with pytest.raises(ValueError, match="daqp_solve"):
        _native.daqp_solve(H, np.zeros(3), np.zeros((0, 2)), [], [], np.zeros(2), np.ones(2))
