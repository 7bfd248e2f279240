"""Legs and feet: contacts, contact locks, foot tracks, swing feet kept where the legs reach.

Feet: contacts are detected (``contacts.detect_foot_contacts``), drifting contacts are split into
small steps (``contacts.split_drifting_contacts``), each contact gets a lock (``feet.contact_locks``),
a landing foot's lock gives way where the robot could not stand on both feet as the performer does
(``stance.reachable_locks``), then ``feet.foot_track`` holds each contact at its lock, keeps a swing
foot of a leg without an ankle roll turned only as far as its hip yaw and roll can
(``_swing_reach``) and the swing foot's sole clear of the ground (lifts off and lands vertically).

Feet positions: horizontal ``s * x_ankle`` plus a lateral correction (in the pelvis heading) that
puts the feet under the robot's hips as the performer's are under theirs; height ``ankle_height +
s * (z_ankle - z_ankle_ground)``. Once the hip centre is known (``trunk``), swing feet are kept
where the knee's fold and the hip roll let the leg put them (``swing_feet_within_legs``).
Swing feet are kept sideways clear of the standing foot before the hip centre is placed over
the feet (``foot_tracks``, ``swing_clearance.swing_feet_apart``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import LegPlane, RobotBodyDimensions
from retarget.mapping.calibration import Calibration
from retarget.mapping.contacts import (
    detect_foot_contacts,
    ground_level,
    intervals,
    moving_average,
    split_drifting_contacts,
)
from retarget.mapping.feet import (
    SwingReach,
    contact_locks,
    foot_track,
    foot_yaws,
    lift_soles_to,
    lowest_corner_heights,
    smoothstep,
    sole_corners_of,
    yaw_rotations,
)
from retarget.mapping.rest import LEG_SIDES, rest_pose, rotate
from retarget.mapping.rotations import transposed
from retarget.mapping.settings import MappingSettings
from retarget.mapping.stance import (
    FootLocks,
    PelvisHold,
    reachable_locks,
    swing_feet_within_reach,
)
from retarget.mapping.swing_clearance import swing_feet_apart
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Hip yaws tried across a leg's range when keeping a swing foot within its hip roll
#: (``_swing_foot_within_roll``) [-].
YAW_SAMPLES = 9
#: Width of the moving average of those moves [frames] (odd; on LAFAN1's 30 fps, 0.17 s).
ROLL_MOVE_SMOOTHING = 5
#: Those moves are faded out over this many frames next to a contact, none on the swing's first
#: and last frames [frames] (on LAFAN1's 30 fps, 0.1 s: the lift-off and touch-down pins stay).
ROLL_MOVE_FADE = 3


def foot_contacts(motion: Motion, settings: MappingSettings) -> dict[str, BoolArray]:
    """Contact flags of both feet: detected, then drifting contacts split into small steps.

    A split's step is taken only while the other foot is down (the left foot's steps are checked
    against the right foot's detected contacts, the right's against the left's final ones), so
    the feet are never both lifted by a split.

    Args:
        motion: the performer's motion.
        settings: mapping settings.

    Returns:
        foot body -> (N,) flags.
    """
    points = {
        foot: [motion.positions(foot), motion.positions(toe)]
        for foot, (_, toe, _) in LEG_SIDES.items()
    }
    detected = {
        foot: detect_foot_contacts(p, motion.frame_period, settings.contacts)
        for foot, p in points.items()
    }
    if not settings.split_contacts:
        return detected
    left = split_drifting_contacts(
        points[body.LEFT_FOOT],
        detected[body.LEFT_FOOT],
        motion.frame_period,
        settings.contacts,
        other_contact=detected[body.RIGHT_FOOT],
    )
    right = split_drifting_contacts(
        points[body.RIGHT_FOOT],
        detected[body.RIGHT_FOOT],
        motion.frame_period,
        settings.contacts,
        other_contact=left,
    )
    return {body.LEFT_FOOT: left, body.RIGHT_FOOT: right}


def free_foot_targets(
    motion: Motion,
    robot: RobotBodyDimensions,
    calibration: Calibration,
    rotations: dict[str, FloatArray],
    pelvis_heading: FloatArray,
    rest_hip: dict[str, FloatArray],
    settings: MappingSettings,
) -> tuple[dict[str, tuple[FloatArray, FloatArray]], float]:
    """The feet where the performer's are, scaled, before contacts hold them.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        calibration: the calibration (leg scale, performer's hip half width).
        rotations: body -> (N, 3, 3) performer body rotations (``body_rotations``).
        pelvis_heading: (N, 3, 3) the performer's pelvis heading (yaw only).
        rest_hip: hip body -> (3,) its rest position [m].
        settings: mapping settings.

    Returns:
        foot -> ((N, 3) positions [m], (N, 3, 3) rotations) for the feet the robot maps, and the
        performer's ankle ground level [m] (the mean over both feet).
    """
    leg_scale = calibration.leg_scale
    maps = robot.rest_transforms
    robot_half_width = 0.5 * float(
        np.linalg.norm((rest_hip[body.LEFT_HIP] - rest_hip[body.RIGHT_HIP])[:2])
    )
    performer_half_width = calibration.performer_half_width
    lateral_correction = robot_half_width - leg_scale * performer_half_width
    ankle_grounds = []
    free_targets: dict[str, tuple[FloatArray, FloatArray]] = {}
    for foot, (_hip, _toe, side_sign) in LEG_SIDES.items():
        ankle = motion.positions(foot)
        ankle_ground = ground_level(ankle[:, 2], settings.contacts.ground_percentile)
        ankle_grounds.append(ankle_ground)
        if foot not in maps:
            continue
        _, rest_rotation = rest_pose(robot, foot)
        free = np.empty_like(ankle)
        free[:, :2] = leg_scale * ankle[:, :2]
        free += rotate(pelvis_heading, np.array([0.0, side_sign * lateral_correction, 0.0]))
        if robot.ankle_roll_range is not None:
            reach = robot_half_width + robot.leg_length * np.sin(robot.ankle_roll_range)
            free = _within_lateral_reach(
                free,
                motion,
                leg_scale,
                pelvis_heading,
                side_sign,
                robot_half_width,
                reach,
                settings.foot_inward,
            )
        free[:, 2] = robot.ankle_height[foot] + leg_scale * (ankle[:, 2] - ankle_ground)
        free_targets[foot] = (free, rotations[foot] @ rest_rotation)
    return free_targets, float(np.mean(ankle_grounds))


def foot_tracks(
    free_targets: dict[str, tuple[FloatArray, FloatArray]],
    locks: dict[str, tuple[FloatArray, FloatArray]],
    contacts: dict[str, BoolArray],
    pelvis: FloatArray,
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    motion: Motion,
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Each foot held at its locks in contact, lifted clear and kept within its leg's reach in
    the air (``feet.foot_track``), sideways clear of the standing foot
    (``swing_clearance.swing_feet_apart``, by the feet's footprints where known, else their soles).

    Args:
        free_targets: foot -> (free positions, rotations) (:func:`free_foot_targets`).
        locks: foot -> (lock positions, yaws) (:func:`reachable_foot_locks`).
        contacts: foot -> (N,) contact flags.
        pelvis: (N, 3, 3) the pelvis target's rotations.
        robot: the robot's dimensions.
        settings: mapping settings.
        motion: the performer's motion (its frame period).

    Returns:
        foot -> (N, 3) positions [m], and foot -> (N, 3, 3) rotations.
    """
    positions: dict[str, FloatArray] = {}
    target_rotations: dict[str, FloatArray] = {}
    blend_frames = max(0, int(round(settings.blend_time / motion.frame_period)))
    for foot, (free, free_rotation) in free_targets.items():
        _, rest_rotation = rest_pose(robot, foot)
        ankle_height = robot.ankle_height[foot]
        track = foot_track(
            free,
            free_rotation,
            contacts[foot],
            rest_rotation=rest_rotation,
            ankle_height=ankle_height,
            sole_corners=_sole_corners(robot, foot),
            blend_frames=blend_frames,
            lift_frames=settings.lift_time / motion.frame_period,
            clearance=settings.swing_clearance,
            locks=locks.get(foot),
            swing_clearance=settings.swing_lift_clearance,
            within_reach=_swing_reach(pelvis, robot, foot, settings),
        )
        positions[foot] = track.positions
        target_rotations[foot] = track.rotations
    if settings.swing_foot_gap is not None:
        corners = {
            foot: robot.foot_footprints.get(foot, _sole_corners(robot, foot))
            for foot in positions
            if foot in body.FEET
        }
        positions = swing_feet_apart(
            positions,
            target_rotations,
            contacts,
            corners,
            body.LEFT_FOOT,
            body.RIGHT_FOOT,
            settings.swing_foot_gap,
        )
    return positions, target_rotations


def swing_feet_within_legs(
    positions: dict[str, FloatArray],
    target_rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    centre: FloatArray,
    pelvis: FloatArray,
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    robot: RobotBodyDimensions,
    settings: MappingSettings,
) -> dict[str, FloatArray]:
    """Swing feet moved where their legs reach below the hip centre target: no nearer the hip than
    the knee folds (``_swing_foot_unfolded``), within the hip roll of a leg without an ankle roll
    (``_swing_foot_within_roll``).

    Args:
        positions: foot -> (N, 3) positions [m] (:func:`foot_tracks`).
        target_rotations: foot -> (N, 3, 3) rotations.
        contacts: foot -> (N,) contact flags.
        centre: (N, 3) hip centre targets [m].
        pelvis: (N, 3, 3) the pelvis target's rotations.
        rest_hip: hip body -> (3,) its rest position [m].
        rest_centre: (3,) the rest hip centre [m].
        robot: the robot's dimensions.
        settings: mapping settings.

    Returns:
        foot -> (N, 3) positions [m].
    """
    positions = dict(positions)
    if settings.keep_legs_foldable and robot.folded_leg_length is not None:
        for foot, (hip, _, _) in LEG_SIDES.items():
            if foot not in positions:
                continue
            positions[foot] = _swing_foot_unfolded(
                positions[foot],
                target_rotations[foot],
                contacts[foot],
                centre + rotate(pelvis, rest_hip[hip] - rest_centre),
                robot.folded_leg_length,
                _sole_corners(robot, foot),
                settings.swing_clearance,
            )
    if settings.swing_within_hip_roll and robot.leg_planes:
        for foot, plane in robot.leg_planes.items():
            if foot not in positions:
                continue
            _, rest_rotation = rest_pose(robot, foot)
            positions[foot] = _swing_foot_within_roll(
                positions[foot],
                target_rotations[foot],
                contacts[foot],
                centre + rotate(pelvis, plane.yaw_origin - rest_centre),
                pelvis,
                plane,
                robot.leg_yaw_ranges.get(foot),
                settings,
                _sole_corners(robot, foot),
                rest_rotation,
                rest_hip[LEG_SIDES[foot][0]],
                robot.folded_leg_length if settings.keep_legs_foldable else None,
            )
    return positions


def swing_feet_held(
    positions: dict[str, FloatArray],
    target_rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    centre: FloatArray,
    pelvis: FloatArray,
    rest_centre: FloatArray,
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    frame_period: float,
) -> dict[str, FloatArray]:
    """Swing feet moved where the legs reach them with the pelvis near its target
    (``stance.swing_feet_within_reach``); unchanged without ``settings.swing_feet_within_reach``
    or for a robot whose stance check cannot tell (no ``hold_pelvis``, no pelvis frame, a fixed
    base).

    Args:
        positions: foot -> (N, 3) positions [m] (:func:`swing_feet_within_legs`).
        target_rotations: foot -> (N, 3, 3) rotations.
        contacts: foot -> (N,) contact flags.
        centre: (N, 3) hip centre targets [m].
        pelvis: (N, 3, 3) the pelvis target's rotations (the performer's pelvis, turned).
        rest_centre: (3,) the rest hip centre [m].
        robot: the robot's dimensions (its ``stance_check``).
        settings: mapping settings.
        frame_period: time between frames [s].

    Returns:
        foot -> (N, 3) positions [m].
    """
    hold = robot.stance_check
    if (
        not settings.swing_feet_within_reach
        or not isinstance(hold, PelvisHold)
        or getattr(hold, "hold_id", None) is None
        or body.PELVIS not in robot.rest_transforms
        or any(foot not in positions for foot in body.FEET)
    ):
        return positions
    rest_position, rest_rotation = rest_pose(robot, body.PELVIS)
    held = swing_feet_within_reach(
        hold,
        {foot: (positions[foot], target_rotations[foot]) for foot in body.FEET},
        contacts,
        (centre + rotate(pelvis, rest_position - rest_centre), pelvis @ rest_rotation),
        frame_period,
    )
    return {**positions, **held}


def _sole_corners(robot: RobotBodyDimensions, foot: str) -> FloatArray:
    """(4, 3) ``foot``'s sole corners in its frame [m] (``feet.sole_corners_of``)."""
    _, rest_rotation = rest_pose(robot, foot)
    return sole_corners_of(
        robot.sole_corners.get(foot), rest_rotation, robot.ankle_height[foot], robot.foot_length
    )


def _within_lateral_reach(
    feet: FloatArray,
    motion: Motion,
    leg_scale: float,
    heading: FloatArray,
    side_sign: float,
    hip_offset: float,
    reach: float,
    inward: float | None = None,
) -> FloatArray:
    """Feet kept sideways (in the pelvis heading) where a flat foot can stand.

    The lateral offset from the scaled hip centre stays between ``hip_offset - (reach -
    hip_offset)`` and ``reach`` on the foot's side: a leg leans sideways only as far as the ankle
    roll range lets its foot stay flat (exactly the hip offset without an ankle roll); with
    ``inward`` [m] (``MappingSettings.foot_inward``) no more than that inward of the hip offset.
    """
    centre = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    left_axis = heading[:, :, 1]  # the heading frame's +Y in the world, (N, 3)
    relative = feet[:, :2] - leg_scale * centre[:, :2]
    offset = side_sign * np.einsum("ij,ij->i", relative, left_axis[:, :2])  # outward > 0
    lean = reach - hip_offset if inward is None else min(reach - hip_offset, inward)
    clamped = np.clip(offset, hip_offset - lean, reach)
    out = feet.copy()
    out[:, :2] += (side_sign * (clamped - offset))[:, None] * left_axis[:, :2]
    return out


def reachable_foot_locks(
    free_targets: dict[str, tuple[FloatArray, FloatArray]],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    decided: dict[bytes, tuple[FloatArray, float]] | None = None,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Each foot's contact locks, two-feet stances kept where the robot can stand (``stance``;
    ``decided``: the landings already decided, ``stance.reachable_locks``)."""
    locks = {}
    for foot, (free, free_rotation) in free_targets.items():
        rest_position, rest_rotation = rest_pose(robot, foot)
        position, yaw = contact_locks(
            free, free_rotation, contacts[foot], rest_rotation, robot.ankle_height[foot]
        )
        runs = np.array(intervals(contacts[foot]), dtype=np.int64).reshape(-1, 2)
        turned = foot_yaws(free_rotation, rest_rotation)
        locks[foot] = FootLocks(runs, position, yaw, rest_rotation, rest_position, turned)
    if len(locks) < 2 or not settings.reachable_stances:
        return {foot: (lock.positions, lock.yaws) for foot, lock in locks.items()}
    yaw_range = None
    if robot.foot_yaw_range is not None:
        low, high = robot.foot_yaw_range
        margin = min(settings.foot_yaw_margin, 0.25 * (high - low))
        yaw_range = (min(low + margin, 0.0), max(high - margin, 0.0))
    left, right = reachable_locks(
        locks[body.LEFT_FOOT], locks[body.RIGHT_FOOT], yaw_range, robot.stance_check, decided
    )
    return {
        body.LEFT_FOOT: (left.positions, left.yaws),
        body.RIGHT_FOOT: (right.positions, right.yaws),
    }


def locked_foot_rotations(
    contact: BoolArray, yaws: FloatArray, rest_rotation: FloatArray
) -> FloatArray:
    """(N, 3, 3) a foot's locked orientation on its contact frames (the rest orientation elsewhere)."""
    out = np.array(np.broadcast_to(rest_rotation, (contact.size, 3, 3)))
    runs = np.array(intervals(contact), dtype=np.int64).reshape(-1, 2)
    in_contact = np.flatnonzero(contact)
    if in_contact.size:
        run_of = np.searchsorted(runs[:, 0], in_contact, side="right") - 1
        out[in_contact] = yaw_rotations(np.asarray(yaws, dtype=float)[run_of]) @ rest_rotation
    return out


def _swing_reach(
    pelvis: FloatArray, robot: RobotBodyDimensions, foot: str, settings: MappingSettings
) -> SwingReach | None:
    """The swing orientations of ``foot`` its leg can take below the pelvis (``feet.SwingReach``),
    for a leg without an ankle roll (``RobotBodyDimensions.leg_planes``); None for other legs.

    Relative to the pelvis such a leg (H1: hip yaw, hip roll, hip and knee and ankle pitch) turns
    its foot by ``Rz(ψ) Rx(φ) Ry(θ)``: ψ within its ``leg_yaw_ranges``, φ within the plane's
    ``roll_range`` (half the foot yaw margin inside both), θ free. The performer's swing foot is
    decomposed so and ψ and φ clipped; an orientation beyond them is a soft target the robot
    tracks only by turning and tipping its pelvis (measured on H1, LAFAN1: swing feet 1-2 rad off
    their targets pitched the pelvis by 0.6 rad and level 1 fell back).
    """
    plane = robot.leg_planes.get(foot)
    if not settings.swing_within_leg_range or plane is None:
        return None
    yaw_range, roll_range = robot.leg_yaw_ranges.get(foot), plane.roll_range
    margin = settings.hip_yaw_margin

    def inside(bounds: tuple[float, float] | None) -> tuple[float, float]:
        if bounds is None:
            return -np.inf, np.inf
        low, high = bounds
        shrink = min(margin, 0.25 * (high - low))
        return low + shrink, high - shrink

    (yaw_low, yaw_high), (roll_low, roll_high) = inside(yaw_range), inside(roll_range)
    rest_rotation = rest_pose(robot, foot)[1]

    def within_reach(rotations: FloatArray, frames: npt.NDArray[np.int64]) -> FloatArray:
        frame = pelvis[frames]
        relative = transposed(frame) @ rotations @ rest_rotation.T  # Rz(ψ) Rx(φ) Ry(θ)
        roll = np.arcsin(np.clip(relative[:, 2, 1], -1.0, 1.0))
        yaw = np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])
        pitch = np.arctan2(-relative[:, 2, 0], relative[:, 2, 2])
        clipped_yaw = np.clip(yaw, yaw_low, yaw_high)
        clipped_roll = np.clip(roll, roll_low, roll_high)
        if np.array_equal(clipped_yaw, yaw) and np.array_equal(clipped_roll, roll):
            return rotations
        turn = _zxy_rotations(clipped_yaw, clipped_roll, pitch)
        return np.asarray(frame @ turn @ rest_rotation)

    return within_reach


def _zxy_rotations(yaw: FloatArray, roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """(N, 3, 3) ``Rz(yaw) Rx(roll) Ry(pitch)`` [rad]."""
    cz, sz, cx, sx, cy, sy = (f(a) for a in (yaw, roll, pitch) for f in (np.cos, np.sin))
    out = np.empty(yaw.shape + (3, 3))
    out[:, 0, 0] = cz * cy - sz * sx * sy
    out[:, 0, 1] = -sz * cx
    out[:, 0, 2] = cz * sy + sz * sx * cy
    out[:, 1, 0] = sz * cy + cz * sx * sy
    out[:, 1, 1] = cz * cx
    out[:, 1, 2] = sz * sy - cz * sx * cy
    out[:, 2, 0] = -cx * sy
    out[:, 2, 1] = sx
    out[:, 2, 2] = cx * cy
    return out


def _swing_foot_unfolded(
    positions: FloatArray,
    rotations: FloatArray,
    contact: BoolArray,
    hip: FloatArray,
    shortest: float,
    sole_corners: FloatArray,
    clearance: float,
) -> FloatArray:
    """A swing foot's positions kept at least ``shortest`` from its hip target (moved away from
    it along the hip -> foot line), its lowest sole corner then ``clearance`` above the ground.

    A performer's high knee lift folds the leg beyond a robot knee's range (H1: 2.05 rad, a
    hip-ankle distance of 0.41 m; LAFAN1 asks for 0.29 m): the swing position is hard, so the IK
    would drop the pelvis to reach it.
    """
    out = positions.copy()
    swing = np.flatnonzero(~contact)
    leg = positions[swing] - hip[swing]
    length = np.linalg.norm(leg, axis=1)
    short = length < shortest
    if not short.any():
        return out
    frames = swing[short]
    moved = hip[frames] + leg[short] * (shortest / np.maximum(length[short], 1e-9))[:, None]
    lift_soles_to(moved, rotations[frames], sole_corners, clearance)
    out[frames] = moved
    return out


def _swing_foot_within_roll(
    positions: FloatArray,
    rotations: FloatArray,
    contact: BoolArray,
    yaw_joint: FloatArray,
    pelvis: FloatArray,
    plane: LegPlane,
    yaw_range: tuple[float, float] | None,
    settings: MappingSettings,
    sole_corners: FloatArray,
    rest_rotation: FloatArray,
    hip_joint: FloatArray,
    shortest: float | None,
) -> FloatArray:
    """A swing foot's positions kept where its hip yaw and roll can put it below the pelvis target.

    In the pelvis frame, a leg without an ankle roll turned by the hip yaw ``ψ`` keeps its foot
    ``plane.offset`` from the plane through the roll axis turned by the roll ``φ``: with the foot
    at ``ρ (cos α, sin α)`` in the lateral-vertical plane seen from the roll joint,
    ``φ = α + acos(offset / ρ)``. Over ``YAW_SAMPLES`` yaws in the leg's range the one needing the
    least roll beyond ``plane.roll_range`` (both half the foot yaw margin inside) is taken; where
    even it needs more, the foot is turned back about that roll axis into the range (its forward
    coordinate and ``ρ`` kept). The moves are smoothed (``ROLL_MOVE_SMOOTHING``) and faded next
    to contacts (``ROLL_MOVE_FADE``), and never take the lowest sole corner below its own height or
    ``swing_lift_clearance``, whichever is lower, nor below ``swing_clearance`` [m].

    Of the yaws needing the least roll beyond the range the one nearest the foot target's own yaw
    below the pelvis is taken, and with ``shortest`` the foot is also kept that far [m] from the
    hip pitch joint as that yaw and roll place it (``hip_joint``: its (3,) rest position [m]), moved
    away from it in the leg's plane: turned about the roll axis, which the pitch joint is
    ``plane.offset`` beside, a foot comes nearer that joint than the rest hip says (H1, LAFAN1's
    high kicks: 0.38-0.41 m with the knee folding to 0.41 m at its stop, the swing foot up to
    43 mm out of reach with the pelvis on its target).
    """
    out = positions.copy()
    swing = np.flatnonzero(~contact)
    if swing.size == 0:
        return out
    margin = settings.hip_yaw_margin

    def inside(bounds: tuple[float, float]) -> tuple[float, float]:
        shrink = min(margin, 0.25 * (bounds[1] - bounds[0]))
        return bounds[0] + shrink, bounds[1] - shrink

    low, high = inside(plane.roll_range)
    yaw_low, yaw_high = inside(yaw_range) if yaw_range is not None else (0.0, 0.0)
    yaws = np.linspace(yaw_low, yaw_high, YAW_SAMPLES)
    frame = pelvis[swing]
    hip = np.einsum("nji,nj->ni", frame, positions[swing] - yaw_joint[swing])  # (M, 3)
    c, s = np.cos(yaws), np.sin(yaws)
    drop = plane.roll_origin - plane.yaw_origin
    # (M, K, 3): the foot seen from the roll joint with the hip yawed by each sample
    local = np.stack(
        [
            c * hip[:, 0:1] + s * hip[:, 1:2] - drop[0],
            -s * hip[:, 0:1] + c * hip[:, 1:2] - drop[1],
            np.broadcast_to(hip[:, 2:3], (hip.shape[0], yaws.size)) - drop[2],
        ],
        axis=-1,
    )
    rho = np.hypot(local[..., 1], local[..., 2])
    rest = -np.arccos(np.clip(plane.offset / np.maximum(rho, 1e-9), -1.0, 1.0))
    roll = np.angle(np.exp(1j * (np.arctan2(local[..., 2], local[..., 1]) - rest)))
    excess = np.abs(roll - np.clip(roll, low, high))
    excess[rho <= abs(plane.offset) + 1e-6] = 0.0
    relative = transposed(frame) @ rotations[swing] @ rest_rotation.T  # Rz(ψ) Rx(φ) Ry(θ)
    foot_yaw = np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])
    least = excess.min(axis=1, keepdims=True)
    score = np.where(excess <= least + 1e-12, np.abs(yaws[None, :] - foot_yaw[:, None]), np.inf)
    best = np.argmin(score, axis=1)
    rows = np.arange(swing.size)
    rolled = excess[rows, best] > 0.0
    chosen = local[rows, best]
    phi = np.clip(roll[rows, best], low, high)
    new_alpha = rest[rows, best] + phi
    chosen[rolled, 1] = (rho[rows, best] * np.cos(new_alpha))[rolled]
    chosen[rolled, 2] = (rho[rows, best] * np.sin(new_alpha))[rolled]
    moved = rolled.copy()
    if shortest is not None:
        arm = hip_joint - plane.roll_origin  # the pitch joint seen from the roll joint, at rest
        pitch_joint = np.column_stack(
            [
                np.full(phi.shape, arm[0]),
                np.cos(phi) * arm[1] - np.sin(phi) * arm[2],
                np.sin(phi) * arm[1] + np.cos(phi) * arm[2],
            ]
        )
        leg = chosen - pitch_joint
        length = np.linalg.norm(leg, axis=1)
        short = length < shortest
        chosen[short] = (
            pitch_joint[short] + leg[short] * (shortest / np.maximum(length[short], 1e-9))[:, None]
        )
        moved |= short
    if not moved.any():
        return out
    frames = swing[moved]
    k = best[moved]
    chosen = chosen[moved] + drop
    ck, sk = c[k], s[k]
    back = np.column_stack(
        [ck * chosen[:, 0] - sk * chosen[:, 1], sk * chosen[:, 0] + ck * chosen[:, 1], chosen[:, 2]]
    )
    delta = np.zeros_like(out)
    delta[frames] = yaw_joint[frames] + np.einsum("nij,nj->ni", frame[moved], back) - out[frames]
    delta = moving_average(delta, ROLL_MOVE_SMOOTHING)
    down = np.flatnonzero(contact)
    if down.size:
        at = np.arange(contact.size)
        j = np.clip(np.searchsorted(down, at), 1, down.size)
        gap = np.minimum(np.abs(at - down[j - 1]), np.abs(down[np.minimum(j, down.size - 1)] - at))
        delta *= smoothstep((gap - 1.0) / ROLL_MOVE_FADE)[:, None]
    frames = swing
    before = lowest_corner_heights(out[frames], rotations[frames], sole_corners)
    out[frames] += delta[frames]
    # A move never takes a sole nearer the ground than it was or than the lift clearance: a swing
    # foot moving fast a few millimetres up whose orientation the robot follows loosely dips into
    # the contact band and counts as skating.
    lift = settings.swing_lift_clearance
    lift = settings.swing_clearance if lift is None else lift
    floor = np.maximum(np.minimum(before, lift), settings.swing_clearance)
    moved = out[frames]
    lift_soles_to(moved, rotations[frames], sole_corners, floor)
    out[frames] = moved
    return out
