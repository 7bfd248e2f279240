"""Landings decided once are reused (``stance.reachable_locks``'s ``decided``): the re-step rounds
of ``targets._restepped_locks`` decide again only the landings a change of the contacts reaches,
with the very same locks as deciding every landing."""

from __future__ import annotations

import numpy as np

from retarget.mapping.stance import FootLocks, reachable_locks

RANGE = (np.radians(-90.0), np.radians(60.0))  # JVRC-1's, left yaw minus right yaw


class _CountingCheck:
    """A stance check that reaches stances no wider than 0.25 m, counting its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, left: np.ndarray, right: np.ndarray) -> bool:
        self.calls += 1
        return bool(np.linalg.norm(left[:2, 3] - right[:2, 3]) <= 0.25)


def _locks(runs: list[tuple[int, int]], side: float) -> FootLocks:
    """Locks of one foot: stepping forwards 0.2 m and turning 100° a contact, the left foot
    0.15 m wider than the hips."""
    count = len(runs)
    yaws_deg = [100.0 * k for k in range(count)]
    positions = np.zeros((count, 3))
    positions[:, 0] = 0.2 * np.arange(count)
    positions[:, 1] = side * (0.1 + (0.15 if side > 0 else 0.0))
    frame_yaws = np.zeros(100)
    for (start, stop), yaw in zip(runs, yaws_deg, strict=True):
        frame_yaws[start:stop] = np.radians(yaw)
    return FootLocks(
        np.array(runs, dtype=np.int64),
        positions,
        np.radians(np.asarray(yaws_deg, dtype=float)),
        np.eye(3),
        np.array([0.0, side * 0.1, 0.1]),
        frame_yaws,
    )


def _walk(right_runs: list[tuple[int, int]]) -> tuple[FootLocks, FootLocks]:
    left_runs = [(0, 12), (20, 32), (40, 52), (60, 72), (80, 100)]
    return _locks(left_runs, 1.0), _locks(right_runs, -1.0)


def _same(a: tuple[FootLocks, FootLocks], b: tuple[FootLocks, FootLocks]) -> bool:
    return all(
        np.array_equal(x.positions, y.positions) and np.array_equal(x.yaws, y.yaws)
        for x, y in zip(a, b, strict=True)
    )


def test_decided_landings_give_the_same_locks_and_are_not_decided_again() -> None:
    left, right = _walk([(10, 22), (30, 42), (50, 62), (70, 82), (90, 100)])
    plain_check = _CountingCheck()
    plain = reachable_locks(left, right, RANGE, plain_check)
    decided: dict[bytes, tuple[np.ndarray, float]] = {}
    check = _CountingCheck()
    first = reachable_locks(left, right, RANGE, check, decided)
    assert _same(first, plain)
    assert check.calls == plain_check.calls > 9  # blends were searched (stances too wide)
    assert len(decided) == 9  # every landing but the first foot down

    again = _CountingCheck()
    assert _same(reachable_locks(left, right, RANGE, again, decided), plain)
    assert again.calls == 0


def test_a_changed_contact_decides_again_only_the_landings_it_reaches() -> None:
    decided: dict[bytes, tuple[np.ndarray, float]] = {}
    reachable_locks(
        *_walk([(10, 22), (30, 42), (50, 62), (70, 82), (90, 100)]), RANGE, None, decided
    )
    # the right foot's fourth contact re-stepped: cut into (70, 74) and (77, 82)
    changed = _walk([(10, 22), (30, 42), (50, 62), (70, 74), (77, 82), (90, 100)])
    plain = reachable_locks(*changed, RANGE, None)
    before = len(decided)
    reused = reachable_locks(*changed, RANGE, None, decided)
    assert _same(reused, plain)
    # the 6 landings before the cut are reused: at most the 3 from it on are decided again
    assert 0 < len(decided) - before <= 3
