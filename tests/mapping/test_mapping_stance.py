"""Feet standing together stand where the robot can: the landing foot's lock gives way, per contact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.contacts import intervals
from retarget.mapping.feet import yaw_rotations
from retarget.mapping.stance import (
    PIVOT_YAW_TOLERANCE,
    FootLocks,
    StanceProjection,
    reachable_locks,
    wrap_angle,
)
from retarget.mapping.targets import compute_targets
from retarget.mocap.motion import load_motion
from retarget.robot import body_dimensions, load_robot
from retarget.robot.stance import CHECK_TOLERANCE, STANCE_TOLERANCE, StanceCheck

ROOT = Path(__file__).resolve().parents[2]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RANGE = (np.radians(-90.0), np.radians(60.0))  # JVRC-1's, left yaw minus right yaw


def _locks(runs: list[tuple[int, int]], yaws_deg: list[float], side: float) -> FootLocks:
    count = len(runs)
    positions = np.zeros((count, 3))
    positions[:, 1] = side * 0.1
    return FootLocks(
        np.array(runs, dtype=np.int64),
        positions,
        np.radians(np.asarray(yaws_deg, dtype=float)),
        np.eye(3),
        np.array([0.0, side * 0.1, 0.1]),
    )


def _turning_on_the_spot() -> tuple[FootLocks, FootLocks]:
    """A performer turning left on the spot: the left foot pivots out 120° per step, the right
    foot follows it parallel, four times (480°), every step taken while the other foot stands."""
    left_runs = [(0, 12), (20, 32), (40, 52), (60, 72), (80, 100)]
    right_runs = [(10, 22), (30, 42), (50, 62), (70, 82), (90, 100)]
    left_yaws = [0.0, 120.0, 240.0, 360.0, 480.0]
    right_yaws = [0.0, 120.0, 240.0, 360.0, 480.0]
    return _locks(left_runs, left_yaws, 1.0), _locks(right_runs, right_yaws, -1.0)


def _overlap_relative_yaws(left: FootLocks, right: FootLocks) -> list[float]:
    out = []
    for i, (a, b) in enumerate(left.runs):
        for j, (c, d) in enumerate(right.runs):
            if max(a, c) < min(b, d):
                out.append(float(wrap_angle(left.yaws[i] - right.yaws[j])))
    return out


def test_relative_yaw_of_the_performer_is_out_of_range() -> None:
    left, right = _turning_on_the_spot()
    relative = np.degrees(_overlap_relative_yaws(left, right))
    assert relative.max() == pytest.approx(120.0)


def test_turning_on_the_spot_keeps_every_stance_within_the_hip_yaw_range() -> None:
    left, right = _turning_on_the_spot()
    new_left, new_right = reachable_locks(left, right, RANGE, None)
    for relative in _overlap_relative_yaws(new_left, new_right):
        assert RANGE[0] - 1e-9 <= relative <= RANGE[1] + 1e-9
    # the first foot down is never moved; each left step turns as far as the range allows (60°),
    # each right step brings the right foot round to the performer's (toe-in, -60°): the robot
    # keeps turning the same way and the last foot down is where the performer's is
    assert new_left.yaws[0] == left.yaws[0]
    np.testing.assert_allclose(np.degrees(np.unwrap(new_left.yaws)), [0, 60, 180, 300, 420])
    np.testing.assert_allclose(np.degrees(np.unwrap(new_right.yaws)), [0, 120, 240, 360, 480])
    # positions untouched without a stance check
    np.testing.assert_array_equal(new_left.positions, left.positions)


def test_each_landing_is_decided_against_the_standing_foots_final_lock() -> None:
    left, right = _turning_on_the_spot()
    new_left, new_right = reachable_locks(left, right, RANGE, None)
    # right contact 0 lands (frame 10) on left contact 0; left contact 1 (frame 20) on right 0, ...
    chain = [
        (new_right.yaws[0], new_left.yaws[0]),
        (new_left.yaws[1], new_right.yaws[0]),
        (new_right.yaws[1], new_left.yaws[1]),
    ]
    for landing, standing in chain:
        turn = abs(float(wrap_angle(landing - standing)))
        assert turn <= max(abs(RANGE[0]), RANGE[1]) + 1e-9


def test_a_stance_the_legs_cannot_reach_is_blended_towards_the_reference_stance() -> None:
    left = _locks([(0, 20)], [0.0], 1.0)
    right = _locks([(10, 30)], [0.0], -1.0)
    right.positions[0] = [0.5, -0.6, 0.1]  # a long, wide step

    def within(left_pose: np.ndarray, right_pose: np.ndarray) -> bool:
        return bool(np.linalg.norm(left_pose[:2, 3] - right_pose[:2, 3]) <= 0.4)

    new_left, new_right = reachable_locks(left, right, RANGE, within)
    np.testing.assert_array_equal(new_left.positions, left.positions)  # the standing foot stays
    gap = np.linalg.norm(new_right.positions[0, :2] - new_left.positions[0, :2])
    assert 0.38 <= gap <= 0.4  # as little blending as the check allows (bisection resolution)
    # along the way to the reference stance: the right foot beside the left one, 0.2 m to its right
    direction = new_right.positions[0, :2] - right.positions[0, :2]
    towards = np.array([0.0, -0.1]) - right.positions[0, :2]
    cosine = direction @ towards / np.linalg.norm(direction) / np.linalg.norm(towards)
    assert cosine == pytest.approx(1.0)


def test_a_foot_landing_as_the_other_lifts_is_checked_against_it() -> None:
    # the right contact begins on the frame the left one ends ([0, 10) then [10, 20)): the IK step
    # from frame 9 to frame 10 holds both feet (level 1), so the right landing must be reachable
    # from the left lock (LAFAN1 on H1: unchecked hand-overs fell back at frames 2178 and 2331)
    left = _locks([(0, 10)], [0.0], 1.0)
    right = _locks([(10, 20)], [120.0], -1.0)
    new_left, new_right = reachable_locks(left, right, RANGE, None)
    assert new_left.yaws[0] == 0.0
    # left minus right was -120°, below the range's -90°: the right foot turns back to 90°
    assert np.degrees(new_right.yaws[0]) == pytest.approx(90.0)
    # a contact that begins a frame after the other ended is a step from flight: not checked
    right_later = _locks([(11, 20)], [120.0], -1.0)
    _, unchanged = reachable_locks(left, right_later, RANGE, None)
    assert np.degrees(unchanged.yaws[0]) == pytest.approx(120.0)


@pytest.fixture(scope="module")
def jvrc1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("jvrc1"))


def test_hip_yaw_ranges_are_measured_from_the_urdf(jvrc1: RobotBodyDimensions) -> None:
    assert jvrc1.foot_yaw_range is not None
    np.testing.assert_allclose(np.degrees(jvrc1.foot_yaw_range), [-90.0, 60.0], atol=0.01)
    np.testing.assert_allclose(
        np.degrees(jvrc1.leg_yaw_ranges[body.LEFT_FOOT]), [-45.0, 30.0], atol=0.01
    )
    np.testing.assert_allclose(
        np.degrees(jvrc1.leg_yaw_ranges[body.RIGHT_FOOT]), [-30.0, 45.0], atol=0.01
    )
    h1 = body_dimensions(load_robot("h1"))
    assert h1.foot_yaw_range is not None
    np.testing.assert_allclose(np.degrees(h1.foot_yaw_range), [-49.27, 49.27], atol=0.01)


def test_the_stance_check_reaches_the_reference_stance_and_not_a_split(
    jvrc1: RobotBodyDimensions,
) -> None:
    check = jvrc1.stance_check
    assert check is not None
    left = np.array(jvrc1.rest_transforms[body.LEFT_FOOT], dtype=float)
    right = np.array(jvrc1.rest_transforms[body.RIGHT_FOOT], dtype=float)
    assert check(left, right)
    split = right.copy()
    split[1, 3] -= 1.5  # legs ~0.7 m long: 1.5 m more between the feet is out of reach
    assert not check(left, split)


def test_lafan1_stances_are_within_jvrc1s_hip_yaw_range(jvrc1: RobotBodyDimensions) -> None:
    # LAFAN1's first 900 frames turn on the spot: locks 110-130° apart (out of range) before
    targets = compute_targets(load_motion(LAFAN, end=900), jvrc1)
    assert jvrc1.foot_yaw_range is not None
    low, high = jvrc1.foot_yaw_range
    rest = {f: np.asarray(jvrc1.rest_transforms[f])[:3, :3] for f in body.FEET}

    def yaw(foot: str, frame: int) -> float:
        heading = (targets.rotations[foot][frame] @ rest[foot].T)[:, 0]
        return float(np.arctan2(heading[1], heading[0]))

    both = targets.contacts[body.LEFT_FOOT] & targets.contacts[body.RIGHT_FOOT]
    assert len(intervals(both)) > 10
    for start, stop in intervals(both):
        for frame in (start, stop - 1):
            relative = float(wrap_angle(yaw(body.LEFT_FOOT, frame) - yaw(body.RIGHT_FOOT, frame)))
            assert low <= relative <= high, frame


@pytest.fixture(scope="module")
def h1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("h1"))


def test_a_landing_off_h1s_stances_is_projected_onto_one_it_reaches(
    h1: RobotBodyDimensions,
) -> None:
    """Bandai walk 2's toe-out stride (left foot 0.5 m ahead, 0.6 m to the side, turned 25°):
    H1's legs (no ankle roll) reach it only with the pelvis rolled ~20°; projected, the left
    foot lands where they reach it with the pelvis level, the right foot untouched."""
    check = h1.stance_check
    assert isinstance(check, StanceProjection)
    right = np.array(h1.rest_transforms[body.RIGHT_FOOT], dtype=float)
    left = np.array(h1.rest_transforms[body.LEFT_FOOT], dtype=float)
    rest_rotation = left[:3, :3].copy()
    left[:3, :3] = yaw_rotations(np.radians([25.0]))[0] @ rest_rotation
    left[:2, 3] = right[:2, 3] + [0.5, 0.6]
    assert not check(left, right)

    projected = check.project(right, left, 0)
    assert projected is not None
    assert check(projected, right)
    # flat, on the floor, turned only about +Z; moved, but by less than to the reference stance
    np.testing.assert_allclose(projected[2, 3], left[2, 3])
    turn = projected[:3, :3] @ rest_rotation.T
    np.testing.assert_allclose(turn[2], [0.0, 0.0, 1.0], atol=1e-12)
    moved = float(np.linalg.norm(projected[:2, 3] - left[:2, 3]))
    to_reference = float(
        np.linalg.norm(np.asarray(h1.rest_transforms[body.LEFT_FOOT])[:2, 3] - left[:2, 3])
    )
    assert 0.01 < moved < 0.5 * to_reference


def test_a_stance_h1s_legs_reach_only_approximately_does_not_pass(
    h1: RobotBodyDimensions,
) -> None:
    """Feet parallel, 0.40 m apart (H1 stands 0.406 m apart) and 21 mm staggered: the legs' solve
    ends 0.6 mm off (a deep squat with the joints at their margins), which level 1, held to 0.1 mm,
    cannot hold either (LAFAN1's kick landing fell back so): not a stance the check passes."""
    check = h1.stance_check
    assert check is not None
    left = np.array(h1.rest_transforms[body.LEFT_FOOT], dtype=float)
    right = np.array(h1.rest_transforms[body.RIGHT_FOOT], dtype=float)
    assert check(left, right)
    right[:2, 3] = left[:2, 3] + [0.021, -0.40]
    residual = check.residual(left, right, enough=1e-9)
    assert CHECK_TOLERANCE < residual < STANCE_TOLERANCE
    assert not check(left, right)


def test_a_stance_check_that_projects_moves_the_landing_onto_its_projection() -> None:
    left = _locks([(0, 20)], [0.0], 1.0)
    right = _locks([(10, 30)], [0.0], -1.0)
    right.positions[0] = [0.5, -0.6, 0.1]

    class Projecting:
        def __call__(self, left_pose: np.ndarray, right_pose: np.ndarray) -> bool:
            return bool(abs(left_pose[1, 3] - right_pose[1, 3]) <= 0.3)

        def project(
            self, standing: np.ndarray, landing: np.ndarray, landing_side: int
        ) -> np.ndarray:
            out = landing.copy()
            out[1, 3] = standing[1, 3] + (0.3 if landing_side == 0 else -0.3)
            return out

    new_left, new_right = reachable_locks(left, right, RANGE, Projecting())
    np.testing.assert_array_equal(new_left.positions, left.positions)  # the standing foot stays
    np.testing.assert_allclose(new_right.positions[0], [0.5, -0.2, 0.1])  # only y given way
    np.testing.assert_allclose(new_right.yaws, right.yaws)


class _ProjectingAstray:
    """Passes feet at most ``reach`` apart sideways; projects 0.45 m apart (a pose it fails)."""

    def __init__(self, reach: float) -> None:
        self.reach = reach

    def __call__(self, left_pose: np.ndarray, right_pose: np.ndarray) -> bool:
        return bool(abs(left_pose[1, 3] - right_pose[1, 3]) <= self.reach)

    def project(self, standing: np.ndarray, landing: np.ndarray, landing_side: int) -> np.ndarray:
        out = landing.copy()
        out[1, 3] = standing[1, 3] + (0.45 if landing_side == 0 else -0.45)
        return out


def _landing_right(check: _ProjectingAstray) -> tuple[FootLocks, FootLocks]:
    left = _locks([(0, 20)], [0.0], 1.0)
    right = _locks([(10, 30)], [0.0], -1.0)
    right.positions[0] = [0.5, -0.6, 0.1]
    new_left, new_right = reachable_locks(left, right, RANGE, check)
    np.testing.assert_array_equal(new_left.positions, left.positions)  # the standing foot stays
    return new_left, new_right


def test_a_projection_the_check_does_not_reach_gives_way_to_the_blend() -> None:
    # the projection's answer is checked from the check's own start; here it fails, and the blend
    # reaches a stance short of the reference stance (right foot at y = -0.1): the blend's lock
    check = _ProjectingAstray(reach=0.3)
    new_left, new_right = _landing_right(check)
    landing = new_right.pose(new_right.positions[0], float(new_right.yaws[0]))
    assert check(new_left.pose(new_left.positions[0], float(new_left.yaws[0])), landing)
    assert -0.2 - 1e-9 < new_right.positions[0, 1] < -0.1 - 1e-3  # not the projection's -0.35


def test_a_projection_is_kept_where_the_blend_meets_only_the_reference_stance() -> None:
    # a thin set of stances (H1's): the check passes only the reference stance, 0.2 m apart; the
    # projection (0.35 m apart) is the nearer lock and is kept although the check misses it
    check = _ProjectingAstray(reach=0.2 + 1e-9)
    _, new_right = _landing_right(check)
    np.testing.assert_allclose(new_right.positions[0], [0.5, -0.35, 0.1])


SHARED_ROBOTS = next(
    (
        d / "shared" / "data" / "robots"
        for d in ROOT.parents
        if (d / "shared" / "data" / "robots").is_dir()
    ),
    ROOT.parent / "shared" / "data" / "robots",
)
H1_2 = SHARED_ROBOTS / "unitree_h1_2" / "h1_2_description" / "h1_2.urdf"


@pytest.mark.skipif(not H1_2.is_file(), reason="../shared/data/robots is absent")
def test_h1_2s_turned_landing_on_lafan1_is_a_stance_its_legs_reach() -> None:
    # LAFAN1 source frame 2393: the left foot lands 0.9 rad turned from the standing right foot;
    # the projection's pose was one the check (from its start, straight knees) missed by 0.12,
    # and level 1 fell back on 8 steps. Every two-feet stance of the targets must pass the check.
    dims = body_dimensions(load_robot(H1_2))
    check = dims.stance_check
    assert isinstance(check, StanceCheck)
    targets = compute_targets(load_motion(LAFAN, start=2370, end=2420), dims)
    left, right = (targets.contacts[foot] for foot in (body.LEFT_FOOT, body.RIGHT_FOOT))
    both = np.flatnonzero(left & right)
    assert both.size > 0
    for run in intervals(left & right):
        frame = run[0]
        poses = []
        for foot in (body.LEFT_FOOT, body.RIGHT_FOOT):
            pose = np.eye(4)
            pose[:3, :3] = targets.rotations[foot][frame]
            pose[:3, 3] = targets.positions[foot][frame]
            poses.append(pose)
        assert check.residual(*poses, enough=1e-9) < CHECK_TOLERANCE, frame


def test_legs_with_a_thin_set_of_stances_keep_their_projection_unchecked() -> None:
    # H1 (no ankle roll, level-pelvis check): the check misses projections the IK holds, so the
    # projection is the lock even where the blend would reach a stance short of the reference one
    check = _ProjectingAstray(reach=0.3)
    check.thin_stances = True  # type: ignore[attr-defined]
    _, new_right = _landing_right(check)
    np.testing.assert_allclose(new_right.positions[0], [0.5, -0.35, 0.1])


def _pivoting_on_both_feet() -> tuple[FootLocks, FootLocks]:
    """The right foot stands 0-40 pivoting -60° -> +60° (mean 0°); the left lands at 20 and
    pivots 60° -> 100° (mean 80°): the performer's feet stand 20-59° apart while both are down
    (the right foot 2-60° off its lock), the mean-yaw locks 80°."""
    count = 60
    frame_yaws = np.zeros((2, count))
    frame_yaws[1, :40] = np.linspace(-60.0, 60.0, 40)
    frame_yaws[0, 20:60] = np.linspace(60.0, 100.0, 40)
    left = _locks([(20, 60)], [80.0], 1.0)
    right = _locks([(0, 40)], [0.0], -1.0)
    return (
        FootLocks(**{**vars(left), "frame_yaws": np.radians(frame_yaws[0])}),
        FootLocks(**{**vars(right), "frame_yaws": np.radians(frame_yaws[1])}),
    )


def test_a_foot_landing_while_the_other_pivots_keeps_near_the_performers_relative_yaw() -> None:
    left, right = _pivoting_on_both_feet()
    shared = np.degrees(left.frame_yaws[20:40] - right.frame_yaws[20:40]).mean()  # type: ignore[index]
    new_left, new_right = reachable_locks(left, right, None, None)
    # the landing turns back to within the tolerance of the performer's mean relative yaw
    np.testing.assert_allclose(
        np.degrees(new_left.yaws), shared + np.degrees(PIVOT_YAW_TOLERANCE), atol=1e-9
    )
    np.testing.assert_array_equal(new_right.yaws, right.yaws)  # the standing foot is not moved
    # without the performer's frame yaws the mean-yaw lock stays
    plain, _ = reachable_locks(
        _locks([(20, 60)], [80.0], 1.0), _locks([(0, 40)], [0.0], -1.0), None, None
    )
    np.testing.assert_allclose(np.degrees(plain.yaws), 80.0)


def test_a_landing_near_the_performers_relative_yaw_is_kept() -> None:
    left, right = _pivoting_on_both_feet()
    near = FootLocks(**{**vars(left), "yaws": np.radians([50.0])})
    new_left, _ = reachable_locks(near, right, None, None)
    np.testing.assert_allclose(np.degrees(new_left.yaws), 50.0)
    # a lock turned less than the performer's feet is never turned further from the standing foot
    less = FootLocks(**{**vars(left), "yaws": np.radians([10.0])})
    new_left, _ = reachable_locks(less, right, None, None)
    np.testing.assert_allclose(np.degrees(new_left.yaws), 10.0)


def test_a_foot_landing_as_the_other_lifts_keeps_near_the_performers_relative_yaw() -> None:
    left, right = _pivoting_on_both_feet()
    # the right contact is 0-20, its lock at its mean yaw (-31.5°)
    lifted = FootLocks(
        **{
            **vars(right),
            "runs": np.array([[0, 20]], dtype=np.int64),
            "yaws": np.radians([-31.5]),
        }
    )
    new_left, _ = reachable_locks(left, lifted, None, None)
    # the contacts share no frame: the performer's relative yaw on the landing frame (20) counts
    shared = np.degrees(left.frame_yaws[20] - right.frame_yaws[20])  # type: ignore[index]
    np.testing.assert_allclose(
        np.degrees(new_left.yaws), -31.5 + shared + np.degrees(PIVOT_YAW_TOLERANCE), atol=1e-9
    )


class _RoomyCheck:
    """A stance check that reaches every stance, with room to spare where ``roomy`` says so."""

    def __init__(self, roomy: bool) -> None:
        self._roomy = roomy

    def __call__(self, left: np.ndarray, right: np.ndarray) -> bool:
        return True

    def roomy(self, left: np.ndarray, right: np.ndarray) -> bool:
        return self._roomy


def test_a_pivoting_landing_the_legs_reach_with_room_to_spare_is_kept() -> None:
    left, right = _pivoting_on_both_feet()
    kept, _ = reachable_locks(left, right, None, _RoomyCheck(True))
    np.testing.assert_allclose(np.degrees(kept.yaws), 80.0)
    turned, _ = reachable_locks(left, right, None, _RoomyCheck(False))
    assert np.degrees(turned.yaws[0]) < 80.0 - 1.0


def test_a_stance_at_the_hip_yaw_stops_is_reached_but_has_no_room(
    jvrc1: RobotBodyDimensions,
) -> None:
    check = jvrc1.stance_check
    assert isinstance(check, StanceCheck)
    left = np.array(jvrc1.rest_transforms[body.LEFT_FOOT], dtype=float)
    right = np.array(jvrc1.rest_transforms[body.RIGHT_FOOT], dtype=float)
    assert check.roomy(left, right)
    # the left foot turned -80° from the right: JVRC-1's legs reach it (its hip yaws allow -90°)
    # with their joints 0.05 rad inside the stops, not 0.05 + ROOMY_MARGIN inside them (-60° is
    # reached with room; measured)
    turned = left.copy()
    turned[:3, :3] = yaw_rotations(np.array([np.radians(-80.0)]))[0] @ left[:3, :3]
    assert check(turned, right)
    assert not check.roomy(turned, right)
