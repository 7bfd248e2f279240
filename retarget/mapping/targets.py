"""Per-frame task targets for a robot from a performer's motion (``Motion`` -> ``BodyTargets``).

Positions (``s`` = leg scale, ``a`` = arm scale, robot rest poses from ``robot.rest_transforms``):

- hip centre (mid-point of the hips): horizontal ``s * x_performer``; height
  ``ankle_height + s * (z_performer - z_ankle_ground)``: heights above the performer's ankle level
  scale like the legs. For legs without an ankle roll it is moved onto the planes their standing
  feet must lie on (``_shift_onto_leg_planes``); it is lowered where a leg would otherwise be
  stretched beyond ``max_leg_extension`` of the robot's leg;
- pelvis, torso, head: the hip centre plus the robot's rest offset from its own hip centre, turned
  by the performer's pelvis (pelvis) or torso (torso, head) orientation;
- feet: horizontal ``s * x_ankle`` plus a lateral correction (in the pelvis heading) that puts the
  feet under the robot's hips as the performer's are under theirs; height ``ankle_height +
  s * (z_ankle - z_ankle_ground)``;
- hands: the robot's shoulder (hip centre + rest offset turned by the torso) plus ``a`` times the
  performer's shoulder -> wrist vector, turned in the torso frame by the arm's correction
  (``calibration``: resting arms hang like the robot's, raised arms point like the performer's).

Orientations: performer body frame (``calibration.body_rotations``) composed with the robot frame's
rest orientation, so a performer standing like the reference gives the robot's reference pose,
yawed by the performer's heading; hands are turned by their arm's correction too, so hand position
and orientation stay consistent. Hand orientations are smoothed over ``hand_smoothing_time``.

Feet: contacts are detected (``contacts.detect_foot_contacts``), drifting contacts are split into
small steps (``contacts.split_drifting_contacts``), each contact gets a lock (``feet.contact_locks``),
a landing foot's lock gives way where the robot could not stand on both feet as the performer does
(``stance.reachable_locks``), the pelvis yaw is kept within the hip yaw ranges of the standing feet
(``_pelvis_turn``), then ``feet.foot_track`` holds each contact at its lock, keeps a swing foot of a
leg without an ankle roll turned only as far as its hip yaw and roll can (``_swing_reach``) and the
swing foot's sole clear of the ground (lifts off and lands vertically).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import BodyTargets, LegPlane, RobotBodyDimensions
from retarget.errors import ConfigurationError
from retarget.mapping.calibration import (
    SHOULDER_OF,
    Calibration,
    arm_correction_weights,
    body_rotations,
    calibrate,
    heading_rotations,
)
from retarget.mapping.contacts import (
    ContactSettings,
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
    lift_soles_to,
    lowest_corner_heights,
    smoothstep,
    sole_corners_of,
    yaw_rotations,
)
from retarget.mapping.rotations import (
    exp_rotations,
    log_rotations,
    smooth_rotations,
    transposed,
)
from retarget.mapping.stance import FootLocks, reachable_locks, wrap_angle
from retarget.mocap.conventions import LEFT_TOE, RIGHT_TOE
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_SIDES = {
    body.LEFT_FOOT: (body.LEFT_HIP, LEFT_TOE, 1.0),
    body.RIGHT_FOOT: (body.RIGHT_HIP, RIGHT_TOE, -1.0),
}


#: Damping of the least-squares hip-centre move onto two legs' planes [-] (``_shift_onto_leg_planes``):
#: small against the unit normals, so one plane is met to 0.1 %.
LEG_PLANE_DAMPING = 1e-3

#: Hip yaws tried across a leg's range when keeping a swing foot within its hip roll
#: (``_swing_foot_within_roll``) [-].
YAW_SAMPLES = 9
#: Width of the moving average of those moves [frames] (odd; on LAFAN1's 30 fps, 0.17 s).
ROLL_MOVE_SMOOTHING = 5
#: Those moves are faded out over this many frames next to a contact, none on the swing's first
#: and last frames [frames] (on LAFAN1's 30 fps, 0.1 s: the lift-off and touch-down pins stay).
ROLL_MOVE_FADE = 3


@dataclass(frozen=True)
class MappingSettings:
    """Settings of the performer -> robot mapping.

    Attributes:
        contacts: foot contact detection thresholds.
        blend_time: fade-out of the lock offset before the first and after the last contact [s]
            (between two contacts the offset is spread over the whole swing).
        lift_time: a swing foot is pinned above its lock (horizontal position and orientation)
            on the first / last swing frame, the pin fading out over this time [s].
        swing_clearance: the lowest sole corner of a swing foot stays this high at lift-off and
            touch-down (first / last swing frame) [m]; above SPEC §5's 5 mm contact band so that a
            moving swing foot is never counted as skating.
        swing_lift_clearance: the floor of the lowest sole corner away from the transitions,
            reached while the lift-off pin fades (``feet.foot_track``) [m]: the margin for a swing
            foot whose orientation the robot does not follow exactly; None: ``swing_clearance``.
            20 / 30 mm (were 10 / 25): H1's short, fast LAFAN1 swings 10 mm up and its landing
            foot pitched past its target ran through the 5 mm band (skating 3.79 -> 1.93 mm/s,
            with the soft swing clearance on landing steps; benchmarks/quality.py).
        split_contacts: split contacts whose foot drifts into small steps.
        max_leg_extension: hip -> ankle target distance is kept under this fraction of the robot's
            leg length, by lowering the hips [-].
        reachable_stances: feet on the ground together are kept where the robot can stand
            (``stance.reachable_locks``): relative yaw within the hip yaw range, a stance the legs
            reach (``RobotBodyDimensions.stance_check``).
        pelvis_yaw_from_feet: the pelvis target's yaw is kept within the hip yaw ranges of the
            legs whose feet are on the ground (``RobotBodyDimensions.leg_yaw_ranges``).
        pelvis_yaw_smoothing_time: moving average of that pelvis turn [s].
        pelvis_on_leg_planes: the hip centre above standing feet is moved onto the planes that
            legs without an ankle roll reach flat feet on (``RobotBodyDimensions.leg_planes``,
            ``_shift_onto_leg_planes``).
        leg_plane_smoothing_time: moving average of that move [s] (a contact beginning or ending
            changes it at once; measured on H1, 0.1 s against none: LAFAN1 91 -> 17 level-1
            fallbacks, CMU 131_01 time dilation 1.48 -> 1.22).
        landing_anticipation_time: over this time before a contact begins the pelvis target
            anticipates the landing foot's lock: the leg-plane move the touch-down brings is
            ramped in (``_ramp_into_landings``) and the pelvis yaw kept within the landing leg's
            hip yaw range (``_pelvis_turn``) [s] (0: from the touch-down on; measured on H1,
            LAFAN1, 0.1 s against 0: level-1 fallbacks 11 -> 10, none at the landings of frames
            640 and 1439).
        swing_within_leg_range: a swing foot's orientation target is kept within the yaw and
            roll a leg without an ankle roll can take below the pelvis target
            (``RobotBodyDimensions.leg_planes``, ``_swing_reach``).
        keep_legs_foldable: no leg is asked to be shorter than the robot's knee range folds it
            (``RobotBodyDimensions.folded_leg_length``): the hip centre is raised above standing
            feet, swing feet are moved away from their hips.
        swing_within_hip_roll: a swing foot of a leg without an ankle roll is kept where its hip
            yaw and roll can put it below the pelvis target (``_swing_foot_within_roll``;
            measured on H1, LAFAN1: the high kick asked for the hip roll past its 0.43 rad stop,
            3 level-1 fallbacks at scale 1 and 6 at 0.2, feet 10 / 491 mm off, against none).
        foot_yaw_margin: feet on the ground together keep their relative yaw this far inside the
            range the robot's hip yaw joints allow (``RobotBodyDimensions.foot_yaw_range``) [rad].
        max_arm_correction: largest rest-arm correction [rad] (0: none).
        hand_smoothing_time: width of the moving average applied to hand orientations [s]
            (0: none).
        reference_frame: standing frame for calibration; automatic when None.
    """

    contacts: ContactSettings = field(default_factory=ContactSettings)
    blend_time: float = 0.1
    lift_time: float = 0.1
    swing_clearance: float = 0.02
    swing_lift_clearance: float | None = 0.03
    split_contacts: bool = True
    max_leg_extension: float = 0.98
    reachable_stances: bool = True
    pelvis_yaw_from_feet: bool = True
    pelvis_yaw_smoothing_time: float = 0.2
    pelvis_on_leg_planes: bool = True
    leg_plane_smoothing_time: float = 0.1
    landing_anticipation_time: float = 0.1
    swing_within_leg_range: bool = True
    keep_legs_foldable: bool = True
    swing_within_hip_roll: bool = True
    foot_yaw_margin: float = float(np.radians(10.0))
    max_arm_correction: float = float(np.radians(30.0))
    hand_smoothing_time: float = 0.0
    reference_frame: int | None = None


def _rest(robot: RobotBodyDimensions, name: str) -> tuple[FloatArray, FloatArray]:
    if name not in robot.rest_transforms:
        raise ConfigurationError(
            f"the robot's dimensions have no rest pose for '{name}'; "
            f"they have: {', '.join(sorted(robot.rest_transforms))}"
        )
    transform = np.asarray(robot.rest_transforms[name], dtype=float)
    return transform[:3, 3], transform[:3, :3]


def _rotate(rotations: FloatArray, vector: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("nij,j->ni", rotations, vector))


def compute_targets(
    motion: Motion,
    robot: RobotBodyDimensions,
    *,
    settings: MappingSettings | None = None,
    calibration_motion: Motion | None = None,
) -> BodyTargets:
    """Calibrated world pose targets of the robot's frames, one per source frame.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions and rest frames.
        settings: mapping settings; defaults when None.
        calibration_motion: the motion to calibrate on (None: ``motion``). A part of a clip is
            calibrated on the whole clip, so that it maps exactly as the same frames of the whole
            clip do: a part may hold no good standing frame (CMU 01_01's frames 0-600 have one, with
            the torso leaning 8° away from the clip's best, which put JVRC-1's hands 30 mm off).

    Returns:
        Targets for every task body the robot maps, foot contacts, scales and the performer's
        joint positions.

    Raises:
        ConfigurationError: the robot lacks a landmark the mapping needs.
    """
    settings = settings or MappingSettings()
    source = motion if calibration_motion is None else calibration_motion
    calibration = calibrate(
        source,
        robot,
        reference_frame=settings.reference_frame,
        max_arm_correction=settings.max_arm_correction,
        foot_contacts=foot_contacts(source, settings),
    )
    return targets_from_calibration(motion, robot, calibration, settings)


def _within_lateral_reach(
    feet: FloatArray,
    motion: Motion,
    leg_scale: float,
    heading: FloatArray,
    side_sign: float,
    hip_offset: float,
    reach: float,
) -> FloatArray:
    """Feet kept sideways (in the pelvis heading) where a flat foot can stand.

    The lateral offset from the scaled hip centre stays between ``hip_offset - (reach -
    hip_offset)`` and ``reach`` on the foot's side: a leg leans sideways only as far as the ankle
    roll range lets its foot stay flat (exactly the hip offset without an ankle roll).
    """
    centre = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    left_axis = heading[:, :, 1]  # the heading frame's +Y in the world, (N, 3)
    relative = feet[:, :2] - leg_scale * centre[:, :2]
    offset = side_sign * np.einsum("ij,ij->i", relative, left_axis[:, :2])  # outward > 0
    lean = reach - hip_offset
    clamped = np.clip(offset, hip_offset - lean, reach)
    out = feet.copy()
    out[:, :2] += (side_sign * (clamped - offset))[:, None] * left_axis[:, :2]
    return out


def targets_from_calibration(
    motion: Motion,
    robot: RobotBodyDimensions,
    calibration: Calibration,
    settings: MappingSettings,
) -> BodyTargets:
    """``compute_targets`` with a given calibration (e.g. one shared by several clips).

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions and rest frames.
        calibration: performer-to-robot calibration.
        settings: mapping settings.

    Returns:
        The targets.
    """
    leg_scale = calibration.leg_scale
    arm_scale = calibration.arm_scale
    rotations = body_rotations(motion, calibration)
    pelvis_heading = heading_rotations(rotations[body.PELVIS])
    maps = robot.rest_transforms

    rest_hip = {side: _rest(robot, side)[0] for side in (body.LEFT_HIP, body.RIGHT_HIP)}
    rest_centre = 0.5 * (rest_hip[body.LEFT_HIP] + rest_hip[body.RIGHT_HIP])
    robot_half_width = 0.5 * float(
        np.linalg.norm((rest_hip[body.LEFT_HIP] - rest_hip[body.RIGHT_HIP])[:2])
    )
    performer_half_width = calibration.performer_half_width
    lateral_correction = robot_half_width - leg_scale * performer_half_width

    positions: dict[str, FloatArray] = {}
    target_rotations: dict[str, FloatArray] = {}
    contacts = foot_contacts(motion, settings)
    ankle_grounds = []
    blend_frames = max(0, int(round(settings.blend_time / motion.frame_period)))
    free_targets: dict[str, tuple[FloatArray, FloatArray]] = {}
    for foot, (_hip, _toe, side_sign) in _SIDES.items():
        ankle = motion.positions(foot)
        ankle_ground = ground_level(ankle[:, 2], settings.contacts.ground_percentile)
        ankle_grounds.append(ankle_ground)
        if foot not in maps:
            continue
        _, rest_rotation = _rest(robot, foot)
        free = np.empty_like(ankle)
        free[:, :2] = leg_scale * ankle[:, :2]
        free += _rotate(pelvis_heading, np.array([0.0, side_sign * lateral_correction, 0.0]))
        if robot.ankle_roll_range is not None:
            reach = robot_half_width + robot.leg_length * np.sin(robot.ankle_roll_range)
            free = _within_lateral_reach(
                free, motion, leg_scale, pelvis_heading, side_sign, robot_half_width, reach
            )
        free[:, 2] = robot.ankle_height[foot] + leg_scale * (ankle[:, 2] - ankle_ground)
        free_targets[foot] = (free, rotations[foot] @ rest_rotation)
    locks = _reachable_locks(free_targets, contacts, robot, settings)
    if settings.pelvis_yaw_from_feet and robot.leg_yaw_ranges:
        rotations = dict(rotations)
        standing = {
            foot: _lock_rotations(contacts[foot], yaws, _rest(robot, foot)[1])
            for foot, (_, yaws) in locks.items()
        }
        turn = _pelvis_turn(rotations[body.PELVIS], standing, contacts, robot, settings, motion)
        rotations[body.PELVIS] = yaw_rotations(turn) @ rotations[body.PELVIS]
    for foot, (free, free_rotation) in free_targets.items():
        _, rest_rotation = _rest(robot, foot)
        ankle_height = robot.ankle_height[foot]
        track = foot_track(
            free,
            free_rotation,
            contacts[foot],
            rest_rotation=rest_rotation,
            ankle_height=ankle_height,
            sole_corners=sole_corners_of(
                robot.sole_corners.get(foot), rest_rotation, ankle_height, robot.foot_length
            ),
            blend_frames=blend_frames,
            lift_frames=settings.lift_time / motion.frame_period,
            clearance=settings.swing_clearance,
            locks=locks.get(foot),
            swing_clearance=settings.swing_lift_clearance,
            within_reach=_swing_reach(rotations[body.PELVIS], robot, foot, settings),
        )
        positions[foot] = track.positions
        target_rotations[foot] = track.rotations

    centre = _hip_centre_targets(motion, robot, leg_scale, float(np.mean(ankle_grounds)))
    if settings.pelvis_on_leg_planes and robot.leg_planes:
        shift = _shift_onto_leg_planes(
            centre,
            rotations[body.PELVIS],
            positions,
            target_rotations,
            contacts,
            robot,
            rest_centre,
        )
        landing_frames = int(round(settings.landing_anticipation_time / motion.frame_period))
        shift = _ramp_into_landings(shift, contacts, landing_frames)
        width = max(1, int(round(settings.leg_plane_smoothing_time / motion.frame_period)) | 1)
        centre = centre + moving_average(shift, width)
    if settings.keep_legs_foldable and robot.folded_leg_length is not None:
        centre = _raise_over_folded_legs(
            centre, rotations[body.PELVIS], rest_hip, rest_centre, positions, contacts, robot
        )
    centre = _limit_leg_extension(
        centre, rotations[body.PELVIS], rest_hip, rest_centre, positions, robot, settings
    )
    if settings.keep_legs_foldable and robot.folded_leg_length is not None:
        for foot, (hip, _, _) in _SIDES.items():
            if foot not in positions:
                continue
            _, rest_rotation = _rest(robot, foot)
            positions[foot] = _swing_foot_unfolded(
                positions[foot],
                target_rotations[foot],
                contacts[foot],
                centre + _rotate(rotations[body.PELVIS], rest_hip[hip] - rest_centre),
                robot.folded_leg_length,
                sole_corners_of(
                    robot.sole_corners.get(foot),
                    rest_rotation,
                    robot.ankle_height[foot],
                    robot.foot_length,
                ),
                settings.swing_clearance,
            )
    if settings.swing_within_hip_roll and robot.leg_planes:
        for foot, plane in robot.leg_planes.items():
            if foot not in positions:
                continue
            _, rest_rotation = _rest(robot, foot)
            positions[foot] = _swing_foot_within_roll(
                positions[foot],
                target_rotations[foot],
                contacts[foot],
                centre + _rotate(rotations[body.PELVIS], plane.yaw_origin - rest_centre),
                rotations[body.PELVIS],
                plane,
                robot.leg_yaw_ranges.get(foot),
                settings,
                sole_corners_of(
                    robot.sole_corners.get(foot),
                    rest_rotation,
                    robot.ankle_height[foot],
                    robot.foot_length,
                ),
                rest_rotation,
                rest_hip[_SIDES[foot][0]],
                robot.folded_leg_length if settings.keep_legs_foldable else None,
            )

    for name, carrier in (
        (body.PELVIS, body.PELVIS),
        (body.TORSO, body.TORSO),
        (body.HEAD, body.TORSO),
    ):
        if name not in maps:
            continue
        rest_position, rest_rotation = _rest(robot, name)
        positions[name] = centre + _rotate(rotations[carrier], rest_position - rest_centre)
        target_rotations[name] = rotations[name] @ rest_rotation
    for hand, (hand_position, hand_rotation) in hand_targets(
        motion, robot, calibration, rotations, centre, rest_centre, settings
    ).items():
        positions[hand] = hand_position
        target_rotations[hand] = hand_rotation

    ordered = [b for b in body.TASK_BODIES if b in positions]
    return BodyTargets(
        frame_period=motion.frame_period,
        positions={b: positions[b] for b in ordered},
        rotations={b: target_rotations[b] for b in ordered},
        contacts=contacts,
        leg_scale=leg_scale,
        arm_scale=arm_scale,
        source_positions=_displayed_joints(motion),
    )


def _displayed_joints(motion: Motion) -> dict[str, FloatArray]:
    """The performer's joints to draw beside the robot: all but those that never move while the
    rest of the body does (a BVH container root left at the origin, which would be drawn as a
    bone from the floor origin to the performer)."""
    positions = motion.world_positions
    spread = positions.std(axis=0).max(axis=1) if positions.shape[0] > 1 else None
    moving = spread is not None and float(spread.max()) > 1e-3
    return {
        name: positions[:, i]
        for i, name in enumerate(motion.joint_names)
        if not moving or spread is None or float(spread[i]) > 1e-9
    }


def _reachable_locks(
    free_targets: dict[str, tuple[FloatArray, FloatArray]],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Each foot's contact locks, two-feet stances kept where the robot can stand (``stance``)."""
    locks = {}
    for foot, (free, free_rotation) in free_targets.items():
        rest_position, rest_rotation = _rest(robot, foot)
        position, yaw = contact_locks(
            free, free_rotation, contacts[foot], rest_rotation, robot.ankle_height[foot]
        )
        runs = np.array(intervals(contacts[foot]), dtype=np.int64).reshape(-1, 2)
        locks[foot] = FootLocks(runs, position, yaw, rest_rotation, rest_position)
    if len(locks) < 2 or not settings.reachable_stances:
        return {foot: (lock.positions, lock.yaws) for foot, lock in locks.items()}
    yaw_range = None
    if robot.foot_yaw_range is not None:
        low, high = robot.foot_yaw_range
        margin = min(settings.foot_yaw_margin, 0.25 * (high - low))
        yaw_range = (min(low + margin, 0.0), max(high - margin, 0.0))
    left, right = reachable_locks(
        locks[body.LEFT_FOOT], locks[body.RIGHT_FOOT], yaw_range, robot.stance_check
    )
    return {
        body.LEFT_FOOT: (left.positions, left.yaws),
        body.RIGHT_FOOT: (right.positions, right.yaws),
    }


def _lock_rotations(contact: BoolArray, yaws: FloatArray, rest_rotation: FloatArray) -> FloatArray:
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
    margin = 0.5 * settings.foot_yaw_margin

    def inside(bounds: tuple[float, float] | None) -> tuple[float, float]:
        if bounds is None:
            return -np.inf, np.inf
        low, high = bounds
        shrink = min(margin, 0.25 * (high - low))
        return low + shrink, high - shrink

    (yaw_low, yaw_high), (roll_low, roll_high) = inside(yaw_range), inside(roll_range)
    rest_rotation = _rest(robot, foot)[1]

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


def _pelvis_turn(
    pelvis: FloatArray,
    feet: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    motion: Motion,
) -> FloatArray:
    """(N,) turn [rad] about +Z of the performer's pelvis into the yaw its standing feet let the
    robot's take.

    A foot about to land counts as standing with its lock's yaw over the
    ``landing_anticipation_time`` before its contact begins (``_landing_frames``): it turns to that
    lock while the IK weighs its orientation 100x (``retarget.problem.LANDING_ORIENTATION_WEIGHT``),
    which its hip yaw reaches only with the pelvis within its range. Measured on H1, LAFAN1 frames
    1436-1438: the landing foot 25° from the pelvis target in yaw (hip yaw range ±25°). Only for
    legs without an ankle roll (``RobotBodyDimensions.leg_planes``): JVRC-1 lands turned feet
    without it, and with it CMU 131_01 took 1.25x its duration instead of 1.17x (pelvis 22 mm
    mean instead of 14).

    On every frame the pelvis yaw is kept within each grounded foot's lock yaw (``feet``: (N, 3,
    3) orientations, read on the contact frames) minus that leg's hip yaw range (half the foot yaw
    margin inside it); the turn is unwrapped (a performer turning on a standing foot past 180°
    from it, a pirouette, flips the nearest end of the range: a 2π jump of the wrapped turn, which
    the average would cancel) and smoothed over ``pelvis_yaw_smoothing_time`` (contacts begin and
    end at once, the turn may not).
    """
    landing_frames = int(round(settings.landing_anticipation_time / motion.frame_period))
    yaw = np.arctan2(pelvis[:, 1, 0], pelvis[:, 0, 0])
    low = np.full(yaw.shape, -np.inf)
    high = np.full(yaw.shape, np.inf)
    margin = 0.5 * settings.foot_yaw_margin
    for foot, (leg_low, leg_high) in robot.leg_yaw_ranges.items():
        if foot not in feet:
            continue
        rest = _rest(robot, foot)[1]
        ahead = landing_frames if foot in robot.leg_planes else 0
        down, lock_frame = _landing_frames(contacts[foot], ahead)
        heading = (feet[foot][lock_frame] @ rest.T)[:, :, 0]
        foot_yaw = np.arctan2(heading[:, 1], heading[:, 0])
        # pelvis yaw, unwrapped next to the foot's: within [foot - high, foot - low]
        offset = yaw - wrap_angle(yaw - foot_yaw)
        low[down] = np.maximum(low, offset - leg_high + margin)[down]
        high[down] = np.minimum(high, offset - leg_low - margin)[down]
    empty = low > high
    low[empty] = high[empty] = 0.5 * (low[empty] + high[empty])
    turn = np.clip(yaw, low, high) - yaw
    turn = np.unwrap(turn)
    width = max(1, int(round(settings.pelvis_yaw_smoothing_time / motion.frame_period)) | 1)
    return np.asarray(moving_average(turn, width))


def _shift_onto_leg_planes(
    centre: FloatArray,
    pelvis: FloatArray,
    foot_positions: dict[str, FloatArray],
    foot_rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    rest_centre: FloatArray,
) -> FloatArray:
    """(N, 3) move [m] of the hip centre (least squares) that puts every standing foot on its
    leg's plane.

    A leg without an ankle roll (``RobotBodyDimensions.leg_planes``) reaches a flat foot only on
    one plane below the pelvis: with the pelvis turned by ``P`` (the performer's, ``pelvis``) and
    the foot by ``F``, the hip yaw ψ and roll φ are those of ``Pᵀ F = Rz(ψ) Rx(φ) Ry(θ)``, and the
    foot must be ``offset`` from the roll joint along ``P Rz(ψ) Rx(φ) pitch_axis``. The performer's
    pelvis is not there in general (a person sways over a standing foot, an ankle roll takes the
    difference); the robot would have to roll its pelvis instead, by as much as 0.3 rad (measured
    on H1, LAFAN1: the pelvis 0.1-0.3 m off its target, level 1 falling back). Each frame's centre
    moves by the smallest ``Δ`` with ``n · Δ = residual`` for each standing foot's plane normal
    ``n`` (damped for two nearly parallel planes, whose residuals the double-support stance check
    already made consistent for a level pelvis).
    """
    count = centre.shape[0]
    normals = np.zeros((count, 2, 3))
    residuals = np.zeros((count, 2))
    for row, (foot, plane) in enumerate(robot.leg_planes.items()):
        down = np.flatnonzero(contacts[foot])
        if down.size == 0 or foot not in foot_positions:
            continue
        turn = pelvis[down]
        rest_foot = _rest(robot, foot)[1]
        relative = transposed(turn) @ foot_rotations[foot][down] @ rest_foot.T
        yaw = np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])
        roll = np.arcsin(np.clip(relative[:, 2, 1], -1.0, 1.0))
        hip_yaw = yaw_rotations(yaw)
        c, s = np.cos(roll), np.sin(roll)
        hip_roll = np.zeros((down.size, 3, 3))
        hip_roll[:, 0, 0] = 1.0
        hip_roll[:, 1, 1], hip_roll[:, 1, 2], hip_roll[:, 2, 1], hip_roll[:, 2, 2] = c, -s, s, c
        yaw_joint = centre[down] + _rotate(turn, plane.yaw_origin - rest_centre)
        roll_joint = yaw_joint + _rotate(turn @ hip_yaw, plane.roll_origin - plane.yaw_origin)
        normal = np.einsum("nij,j->ni", turn @ hip_yaw @ hip_roll, plane.pitch_axis)
        gap = foot_positions[foot][down] - roll_joint
        normals[down, row] = normal
        residuals[down, row] = np.einsum("ni,ni->n", normal, gap) - plane.offset
    gram = normals @ np.transpose(normals, (0, 2, 1)) + LEG_PLANE_DAMPING * np.eye(2)
    weights = np.linalg.solve(gram, residuals[:, :, None])[:, :, 0]
    return np.asarray(np.einsum("nki,nk->ni", normals, weights))


def _landing_frames(
    contact: BoolArray, landing_frames: int
) -> tuple[BoolArray, npt.NDArray[np.int64]]:
    """A foot's contact frames and the ``landing_frames`` frames in the air before each contact
    begins; (N,) the frame of the contact each of those is held by (itself on the contact frames,
    the contact's first frame before it)."""
    held = contact.copy()
    frame = np.arange(contact.size)
    for start, _ in intervals(contact):
        for j in range(1, min(landing_frames, start) + 1):
            if contact[start - j]:
                break
            held[start - j] = True
            frame[start - j] = start
    return held, frame


def _ramp_into_landings(
    shift: FloatArray, contacts: dict[str, BoolArray], landing_frames: int
) -> FloatArray:
    """(N, 3) the hip centre's move onto the leg planes [m], ramped into each touch-down.

    On the frame ``j`` frames before a foot's contact begins (``1 <= j <= landing_frames``, the
    foot still in the air) the move becomes ``(1 - w) shift + w shift_touch-down`` with
    ``w = 1 - j / (landing_frames + 1)``: the pelvis target is where the landing foot's plane
    needs it by the time the foot lands, as the foot turns to its lock (the IK weighs the landing
    orientation 100x over the last 0.1 s, ``retarget.problem.LANDING_ORIENTATION_WEIGHT``), which
    a leg without an ankle roll reaches only on that plane. Measured on H1, LAFAN1 frame 640: the
    touch-down's move 0.41 m (two nearly parallel planes, the feet 15° apart in yaw), reached
    within one step; the robot crouched by 0.45 m turning the landing foot, and level 1 fell back.
    """
    out = shift.copy()
    for contact in contacts.values():
        for start, _ in intervals(contact):
            for j in range(1, min(landing_frames, start) + 1):
                if contact[start - j]:
                    break
                w = 1.0 - j / (landing_frames + 1)
                out[start - j] = (1.0 - w) * out[start - j] + w * shift[start]
    return out


def _hip_centre_targets(
    motion: Motion, robot: RobotBodyDimensions, leg_scale: float, ankle_ground: float
) -> FloatArray:
    """Scaled hip centre: horizontal ``s * x``, height above the ankle level scaled by ``s``."""
    centre = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    ankle_height = float(
        np.mean([robot.ankle_height[f] for f in body.FEET if f in robot.ankle_height])
    )
    target = leg_scale * centre
    target[:, 2] = ankle_height + leg_scale * (centre[:, 2] - ankle_ground)
    return target


def _raise_over_folded_legs(
    centre: FloatArray,
    pelvis_rotations: FloatArray,
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    foot_positions: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
) -> FloatArray:
    """The hip centre raised where a standing foot's leg would be folded beyond its knee's range
    (shorter than ``RobotBodyDimensions.folded_leg_length``): a deep crouch (LAFAN1 on H1, whose
    knees stop at 2.05 rad: the pelvis target 0.6 m high, level 1 falling back)."""
    assert robot.folded_leg_length is not None
    shortest = robot.folded_leg_length
    lift = np.zeros(centre.shape[0])
    for foot, (hip, _, _) in _SIDES.items():
        if foot not in foot_positions:
            continue
        down = contacts[foot]
        leg = centre + _rotate(pelvis_rotations, rest_hip[hip] - rest_centre) - foot_positions[foot]
        horizontal = np.linalg.norm(leg[:, :2], axis=1)
        needed = np.sqrt(np.maximum(shortest**2 - horizontal**2, 0.0))
        lift = np.where(down, np.maximum(lift, needed - leg[:, 2]), lift)
    raised = centre.copy()
    raised[:, 2] += np.maximum(lift, 0.0)
    return raised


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
    margin = 0.5 * settings.foot_yaw_margin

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


def _limit_leg_extension(
    centre: FloatArray,
    pelvis_rotations: FloatArray,
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    foot_positions: dict[str, FloatArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
) -> FloatArray:
    """Lower the hip centre where a robot leg would be stretched beyond the allowed extension."""
    reach = settings.max_leg_extension * robot.leg_length
    drop = np.zeros(centre.shape[0])
    for foot, (hip, _, _) in _SIDES.items():
        if foot not in foot_positions:
            continue
        hip_position = centre + _rotate(pelvis_rotations, rest_hip[hip] - rest_centre)
        leg = hip_position - foot_positions[foot]
        # Lowering cannot shorten a leg whose horizontal span alone is too long: there the
        # hips drop only as far as for 90 % of the reach, and the soft pelvis task gives way.
        horizontal = np.minimum(np.linalg.norm(leg[:, :2], axis=1), 0.9 * reach)
        allowed_height = np.sqrt(reach**2 - horizontal**2)
        drop = np.maximum(drop, leg[:, 2] - allowed_height)
    limited = centre.copy()
    limited[:, 2] -= drop
    return limited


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
        for foot, (_, toe, _) in _SIDES.items()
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


def hand_targets(
    motion: Motion,
    robot: RobotBodyDimensions,
    calibration: Calibration,
    rotations: dict[str, FloatArray],
    centre: FloatArray,
    rest_centre: FloatArray,
    settings: MappingSettings,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Hand targets: the robot's shoulder plus the scaled, corrected performer reach.

    With ``T`` the performer's torso rotation, ``r`` the shoulder -> wrist vector in the torso
    frame and ``K(w) = exp(w log K)`` the arm's correction applied with the weight ``w`` of
    ``calibration.arm_correction_weights``: position ``shoulder + a T K(w) r``, orientation
    ``T K(w) Tᵀ R_hand R_rest`` (the correction turns the hand with the arm).

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        calibration: the calibration (scales, offsets, arm corrections).
        rotations: body -> (N, 3, 3) performer body rotations (``body_rotations``).
        centre: (N, 3) hip centre targets [m].
        rest_centre: (3,) the robot's hip centre in its reference pose [m].
        settings: mapping settings.

    Returns:
        hand -> ((N, 3) positions [m], (N, 3, 3) rotations), for the hands the robot maps.
    """
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    torso = rotations[body.TORSO]
    smoothing = int(round(settings.hand_smoothing_time / motion.frame_period)) | 1
    for hand, shoulder in SHOULDER_OF.items():
        if hand not in robot.rest_transforms:
            continue
        rest_shoulder, _ = _rest(robot, shoulder)
        _, rest_rotation = _rest(robot, hand)
        robot_shoulder = centre + _rotate(torso, rest_shoulder - rest_centre)
        reach = np.einsum("nji,nj->ni", torso, motion.positions(hand) - motion.positions(shoulder))
        weight = arm_correction_weights(reach, calibration.arm_reference_directions[hand])
        correction = exp_rotations(
            weight[:, None] * log_rotations(calibration.arm_corrections[hand])[None, :]
        )
        turn = torso @ correction
        position = robot_shoulder + calibration.arm_scale * np.einsum("nij,nj->ni", turn, reach)
        rotation = turn @ transposed(torso) @ rotations[hand] @ rest_rotation
        out[hand] = (position, smooth_rotations(rotation, smoothing))
    return out
