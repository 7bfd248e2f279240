"""A swing foot of a leg without an ankle roll is kept where its hip yaw and roll reach (H1)."""

from __future__ import annotations

import numpy as np
import pytest

from retarget import body
from retarget.body import LegPlane, RobotBodyDimensions
from retarget.mapping.feet import sole_corners_of
from retarget.mapping.legs import _swing_foot_within_roll
from retarget.mapping.rest import rest_pose
from retarget.mapping.settings import MappingSettings
from retarget.robot import body_dimensions, load_robot

FOOT = body.RIGHT_FOOT


@pytest.fixture(scope="module")
def h1() -> RobotBodyDimensions:
    return body_dimensions(load_robot("h1"))


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _best_plane_residual(
    foot: np.ndarray, plane: LegPlane, yaw_range: tuple[float, float]
) -> float:
    """Smallest |distance - offset| [m] of ``foot`` (pelvis at rest) from the leg's plane over hip
    yaws and rolls sampled in their ranges: ~0 where the leg reaches the foot (independent of the
    mapping's closed form)."""
    best = np.inf
    for yaw in np.linspace(*yaw_range, 61):
        turn = _rz(yaw)
        roll_origin = plane.yaw_origin + turn @ (plane.roll_origin - plane.yaw_origin)
        for roll in np.linspace(*plane.roll_range, 121):
            normal = turn @ _rx(roll) @ plane.pitch_axis
            best = min(best, abs(float(normal @ (foot - roll_origin)) - plane.offset))
    return best


def _pitch_joint_distances(
    foot: np.ndarray, plane: LegPlane, yaw_range: tuple[float, float], hip: np.ndarray
) -> np.ndarray:
    """Distances [m] from ``foot`` to the hip pitch joint (rest position ``hip``) over the hip yaws
    and rolls in their ranges that put ``foot`` on the leg's plane (within 2 mm)."""
    out = []
    for yaw in np.linspace(*yaw_range, 61):
        turn = _rz(yaw)
        roll_origin = plane.yaw_origin + turn @ (plane.roll_origin - plane.yaw_origin)
        for roll in np.linspace(*plane.roll_range, 241):
            normal = turn @ _rx(roll) @ plane.pitch_axis
            if abs(float(normal @ (foot - roll_origin)) - plane.offset) < 2e-3:
                joint = roll_origin + turn @ _rx(roll) @ (hip - plane.roll_origin)
                out.append(float(np.linalg.norm(foot - joint)))
    return np.array(out)


def _moved(h1: RobotBodyDimensions, foot: np.ndarray, shortest: float | None = None) -> np.ndarray:
    plane, frames = h1.leg_planes[FOOT], 9
    _, rest_rotation = rest_pose(h1, FOOT)
    corners = sole_corners_of(
        h1.sole_corners.get(FOOT), rest_rotation, h1.ankle_height[FOOT], h1.foot_length
    )
    out = _swing_foot_within_roll(
        np.tile(foot, (frames, 1)),
        np.tile(rest_rotation, (frames, 1, 1)),
        np.zeros(frames, dtype=bool),
        np.tile(plane.yaw_origin, (frames, 1)),
        np.tile(np.eye(3), (frames, 1, 1)),
        plane,
        h1.leg_yaw_ranges[FOOT],
        MappingSettings(),
        corners,
        rest_rotation,
        rest_pose(h1, body.RIGHT_HIP)[0],
        shortest,
    )
    return np.asarray(out[frames // 2])


def test_a_foot_the_hip_reaches_stays(h1: RobotBodyDimensions) -> None:
    rest_foot = rest_pose(h1, FOOT)[0] + np.array([0.15, 0.0, 0.2])  # a forward swing
    np.testing.assert_allclose(_moved(h1, rest_foot), rest_foot, atol=1e-9)


def test_a_side_kick_beyond_the_hip_roll_is_brought_within_it(h1: RobotBodyDimensions) -> None:
    plane, yaw_range = h1.leg_planes[FOOT], h1.leg_yaw_ranges[FOOT]
    # outward and up, as LAFAN1's high kick asks: a roll beyond H1's 0.43 rad whatever the yaw
    kick = rest_pose(h1, FOOT)[0] + np.array([0.1, -0.45, 0.35])
    assert _best_plane_residual(kick, plane, yaw_range) > 0.02
    moved = _moved(h1, kick)
    assert _best_plane_residual(moved, plane, yaw_range) < 2e-3
    # turned about the (yawed) roll axis, not dropped to the rest stance
    assert np.linalg.norm(moved - kick) < 0.3
    assert moved[2] > rest_pose(h1, FOOT)[0][2] + 0.1


def test_a_kick_is_kept_as_far_from_the_hip_pitch_joint_as_the_knee_folds(
    h1: RobotBodyDimensions,
) -> None:
    """Turned about the roll axis the pitch joint moves: a foot the rest hip finds far enough is
    nearer the joint the leg must reach it from (LAFAN1's kicks: 0.38-0.41 m against 0.45)."""
    plane, yaw_range = h1.leg_planes[FOOT], h1.leg_yaw_ranges[FOOT]
    shortest = h1.folded_leg_length
    assert shortest is not None
    hip = rest_pose(h1, body.RIGHT_HIP)[0]
    kick = hip + np.array([0.35, 0.2, -0.2])  # a high kick across the body, the knee folded
    assert np.linalg.norm(kick - hip) > shortest  # the rest hip finds it far enough
    assert _pitch_joint_distances(kick, plane, yaw_range, hip).max() < shortest - 0.01
    moved = _moved(h1, kick, shortest)
    distances = _pitch_joint_distances(moved, plane, yaw_range, hip)
    assert distances.size and distances.max() > shortest - 2e-3
    # without the fold the roll move alone leaves it out of the knee's reach
    assert _pitch_joint_distances(_moved(h1, kick), plane, yaw_range, hip).max() < shortest - 0.01


def test_lafan1_swing_feet_are_not_brought_nearer_the_ground(h1: RobotBodyDimensions) -> None:
    """Turning a kick back within the hip roll lowers it: it stays above the lift clearance (or its
    own height), not the touch-down's (with ``swing_clearance`` as the floor LAFAN1's fast swings
    ran 10 mm up at 5 m/s, and the robot's loosely followed foot skated through the contact band:
    H1 skating 3.1 -> 5.1 mm/s)."""
    from pathlib import Path

    from retarget.mapping.feet import lowest_corner_heights
    from retarget.mapping.targets import compute_targets
    from retarget.mocap.motion import load_motion

    root = Path(__file__).resolve().parents[2]
    motion = load_motion(root / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh")
    settings = MappingSettings()
    targets = {
        on: compute_targets(motion, h1, settings=MappingSettings(swing_within_hip_roll=on))
        for on in (False, True)
    }
    lift = settings.swing_lift_clearance
    assert lift is not None
    moved_any = False
    for foot in body.FEET:
        _, rest_rotation = rest_pose(h1, foot)
        corners = sole_corners_of(
            h1.sole_corners.get(foot), rest_rotation, h1.ankle_height[foot], h1.foot_length
        )
        swing = ~targets[True].contacts[foot]
        low = {
            on: lowest_corner_heights(t.positions[foot], t.rotations[foot], corners)[swing]
            for on, t in targets.items()
        }
        moved = (
            np.linalg.norm(
                (targets[True].positions[foot] - targets[False].positions[foot])[swing], axis=1
            )
            > 1e-6
        )
        moved_any |= bool(moved.any())
        assert np.all(low[True][moved] >= np.minimum(low[False][moved], lift) - 1e-9)
    assert moved_any
