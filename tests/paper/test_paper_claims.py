"""The paper's four claims (Section VI, Scenarios 1-4), each measured on the output trajectory."""

from __future__ import annotations

import numpy as np

from retarget.paper import CaseResult, PaperSetup, solve_case

#: SPEC §5: joint speeds between consecutive rows within limits, 0.1 % tolerance.
SPEED_TOLERANCE = 1e-3


def test_scenario1_decoupled_tracks_the_path_within_limits(
    scenario1_cases: dict[str, CaseResult],
) -> None:
    decoupled = scenario1_cases["decoupled"]
    # measured: 9e-12 m on every row
    assert decoupled.max_tracking_error < 1e-8
    # measured: 0.9825 (the solver keeps 2 % of each limit for its corrective solve)
    assert decoupled.max_velocity_ratio <= 1.0 + 1e-9
    assert not decoupled.solution.fallback.any()
    # the time is free: the velocity limits set it, not ε alone (measured 4.60 s = 1.32 N ε)
    steps = decoupled.solution.step_count
    assert decoupled.final_time > 1.2 * steps * 0.005


def test_scenario1_conventional_same_final_time_orders_of_magnitude_worse(
    scenario1_cases: dict[str, CaseResult],
) -> None:
    decoupled = scenario1_cases["decoupled"]
    conventional = scenario1_cases["conventional"]
    assert abs(conventional.final_time - decoupled.final_time) < 1e-9
    # the conventional method stays within limits too (measured 1.0003: daqp's 1e-6 rad primal
    # tolerance on its box bounds |Δθ| <= 3.3e-3 rad)
    assert conventional.max_velocity_ratio <= 1.0 + SPEED_TOLERANCE
    # measured: 8.8 mm vs 9e-12 m
    assert conventional.max_tracking_error > 1e-3
    assert conventional.max_tracking_error > 1e4 * decoupled.max_tracking_error


def test_scenario2_slower_limits_take_longer_both_within_limits(
    scenario2_cases: dict[str, CaseResult],
) -> None:
    set1, set2 = scenario2_cases["set1"], scenario2_cases["set2"]
    np.testing.assert_allclose(set1.velocity_limits, [0.7, 0.5, 0.5, 0.7])
    np.testing.assert_allclose(set2.velocity_limits, [0.5, 0.3, 0.5, 0.3])
    # measured: 3.70 s vs 7.15 s
    assert set2.final_time > 1.5 * set1.final_time
    for case in (set1, set2):
        assert case.max_velocity_ratio <= 1.0 + 1e-9  # measured 0.982, 0.985
        assert case.max_tracking_error < 1e-8  # same geometric path, to solver precision
        assert not case.solution.fallback.any()


def test_scenario2_limits_bind_where_the_time_grows(scenario2_cases: dict[str, CaseResult]) -> None:
    """Where a step takes longer than ε, some joint runs at (nearly) its limit."""
    for case in scenario2_cases.values():
        slow = case.solution.step_durations > 0.00501
        assert slow.mean() > 0.5
        ratios = case.velocity_ratios.max(axis=1)
        assert ratios[slow].min() > 0.97


def test_scenario3_without_modulation_limits_are_exceeded(
    scenario3_cases: dict[str, CaseResult],
) -> None:
    unmodulated = scenario3_cases["unmodulated"]
    # measured: 1.50 (a step of T = 7.5 ms rounded down to n T_s = 5 ms)
    assert unmodulated.max_velocity_ratio > 1.2
    assert set(np.unique(unmodulated.solution.ticks)) >= {1, 2}


def test_scenario3_with_modulation_within_limits_and_no_jumps(
    scenario3_cases: dict[str, CaseResult],
) -> None:
    unmodulated = scenario3_cases["unmodulated"]
    modulated = scenario3_cases["modulated"]
    # measured: 1.0001 (daqp's 1e-6 primal tolerance on Δq ~ 2e-3 rad)
    assert modulated.max_velocity_ratio <= 1.0 + SPEED_TOLERANCE
    # largest velocity change between consecutive 5 ms intervals, / limit: 0.119 vs 0.749
    assert modulated.max_velocity_jump < 0.2
    assert unmodulated.max_velocity_jump > 4.0 * modulated.max_velocity_jump
    # on the grid k T_s
    times = modulated.trajectory.times
    np.testing.assert_allclose(np.diff(times), 0.005, atol=1e-12)


def test_scenario3_modulation_keeps_velocity_equal_to_the_qp_one(
    scenario3_cases: dict[str, CaseResult],
) -> None:
    """eq. (11): the applied velocity n T_s/T Δq / (n T_s) is the QP's Δq / T, within limits."""
    solution = scenario3_cases["modulated"].solution
    velocity = solution.increments / solution.step_durations[:, None]
    ratio = np.abs(velocity).max(axis=1) / 0.5
    assert ratio.max() <= 1.0 + SPEED_TOLERANCE
    assert not np.allclose(solution.step_durations, solution.step_durations_qp)


def test_scenario4_clearance_never_below_security_distance(
    setup: PaperSetup, scenario4_case: CaseResult
) -> None:
    case = scenario4_case
    assert case.clearances.shape == case.trajectory.times.shape
    # measured: 52.6 mm >= d_s = 30 mm on every row
    assert case.min_clearance >= setup.security_distance
    # the obstacle is really met: the arm comes inside the influence distance
    assert case.min_clearance < setup.influence_distance
    assert not case.solution.fallback.any()
    assert case.max_velocity_ratio <= 1.0 + SPEED_TOLERANCE


def test_scenario4_sampling_time_rises_near_the_obstacle(
    setup: PaperSetup, scenario4_case: CaseResult
) -> None:
    case = scenario4_case
    durations = case.solution.step_durations
    ticks = case.solution.ticks
    step_rows = np.concatenate([[0], np.cumsum(ticks)[:-1]])
    near = case.clearances[step_rows] < setup.influence_distance
    # measured: median 5 ms, max 40 ms; first step inside d_i: sample 633 of 699
    assert durations.max() >= 4.0 * np.median(durations)
    assert 550 < int(np.argmax(near)) < 680
    assert np.median(durations[near]) >= 4.0 * np.median(durations[~near])
    # every long step (> 3 T_s) is one where the obstacle is inside the influence distance
    long_step = 3.0 * setup.control_period + 1e-12
    assert near[durations > long_step].all()


def test_scenario4_without_obstacle_is_faster(
    setup: PaperSetup, scenario4_case: CaseResult
) -> None:
    """The same discrete-time run without the dampers never slows below 2 T_s near the end."""
    free = solve_case(
        "free",
        setup,
        setup.solver_settings(control_period=setup.control_period, corrective_solve=False),
    )
    tail = slice(640, None)
    assert free.solution.step_durations[tail].max() <= 2 * setup.control_period + 1e-12
    assert scenario4_case.solution.step_durations[tail].max() > 4 * setup.control_period
    assert scenario4_case.final_time > free.final_time + 0.5
