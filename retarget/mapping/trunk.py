"""Trunk: the hip centre, and the pelvis, torso and head targets carried by it.

- hip centre (mid-point of the hips): horizontal ``s * x_performer``; height
  ``ankle_height + s * (z_performer - z_ankle_ground)``: heights above the performer's ankle level
  scale like the legs. For legs without an ankle roll it is moved onto the planes their standing
  feet must lie on (``_shift_onto_leg_planes``); it is raised where a standing leg would fold
  beyond its knee's range and lowered where a leg would otherwise be stretched beyond
  ``max_leg_extension`` of the robot's leg; above standing feet it is moved sideways where a leg
  would lean further than its ankle roll turns (``_lean_within_ankle_roll``);
- pelvis, torso, head: the hip centre plus the robot's rest offset from its own hip centre, turned
  by the performer's pelvis (pelvis) or torso (torso, head) orientation; the pelvis yaw is kept
  within the hip yaw ranges of the standing feet (``pelvis_turned_to_feet``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import RobotBodyDimensions
from retarget.mapping.contacts import intervals, moving_average
from retarget.mapping.feet import yaw_rotations
from retarget.mapping.rest import LEG_SIDES, rest_pose, rotate
from retarget.mapping.rotations import transposed
from retarget.mapping.settings import MappingSettings
from retarget.mapping.stance import wrap_angle
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Damping of the least-squares hip-centre move onto two legs' planes [-] (``_shift_onto_leg_planes``):
#: small against the unit normals, so one plane is met to 0.1 %.
LEG_PLANE_DAMPING = 1e-3
#: Passes of the standing legs' lean clips over both feet (``_lean_within_ankle_roll``) [-].
LEAN_PASSES = 3


def pelvis_turned_to_feet(
    pelvis: FloatArray,
    standing: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    motion: Motion,
) -> FloatArray:
    """(N, 3, 3) the performer's pelvis rotations turned about +Z into the yaw the standing feet
    let the robot's take (``_pelvis_turn``; ``standing``: foot -> (N, 3, 3) locked orientations,
    ``legs.locked_foot_rotations``)."""
    turn = _pelvis_turn(pelvis, standing, contacts, robot, settings, motion)
    return yaw_rotations(turn) @ pelvis


def hip_centre_targets(
    motion: Motion,
    robot: RobotBodyDimensions,
    leg_scale: float,
    ankle_ground: float,
    pelvis: FloatArray,
    foot_positions: dict[str, FloatArray],
    foot_rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    settings: MappingSettings,
) -> FloatArray:
    """(N, 3) hip centre targets [m]: scaled from the performer's, moved onto the leg planes of
    standing feet, raised over folded legs, lowered under stretched ones.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions.
        leg_scale: robot / performer leg length [-].
        ankle_ground: the performer's ankle ground level [m].
        pelvis: (N, 3, 3) the pelvis target's rotations.
        foot_positions: foot -> (N, 3) positions [m] (``legs.foot_tracks``).
        foot_rotations: foot -> (N, 3, 3) rotations.
        contacts: foot -> (N,) contact flags.
        rest_hip: hip body -> (3,) its rest position [m].
        rest_centre: (3,) the rest hip centre [m].
        settings: mapping settings.
    """
    centre = _scaled_hip_centre(motion, robot, leg_scale, ankle_ground)
    if settings.pelvis_on_leg_planes and robot.leg_planes:
        shift = _shift_onto_leg_planes(
            centre,
            pelvis,
            foot_positions,
            foot_rotations,
            contacts,
            robot,
            rest_centre,
        )
        centre = centre + _eased_move(shift, contacts, settings, motion.frame_period)
    if settings.ankle_roll_margin is not None and robot.ankle_roll_range:
        lean = _lean_within_ankle_roll(
            centre,
            pelvis,
            foot_positions,
            foot_rotations,
            contacts,
            robot,
            rest_hip,
            rest_centre,
            robot.ankle_roll_range - settings.ankle_roll_margin,
        )
        if lean.any():
            centre = centre + _eased_move(lean, contacts, settings, motion.frame_period)
    if settings.keep_legs_foldable and robot.folded_leg_length is not None:
        centre = _raise_over_folded_legs(
            centre, pelvis, rest_hip, rest_centre, foot_positions, contacts, robot
        )
    return _limit_leg_extension(
        centre, pelvis, rest_hip, rest_centre, foot_positions, robot, settings
    )


def trunk_targets(
    robot: RobotBodyDimensions,
    rotations: dict[str, FloatArray],
    centre: FloatArray,
    rest_centre: FloatArray,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Pelvis, torso and head targets: the hip centre plus the rest offset, turned by the pelvis
    (pelvis) or the torso (torso, head).

    Args:
        robot: the robot's dimensions.
        rotations: body -> (N, 3, 3) performer body rotations (the pelvis turned to the feet).
        centre: (N, 3) hip centre targets [m].
        rest_centre: (3,) the rest hip centre [m].

    Returns:
        body -> ((N, 3) positions [m], (N, 3, 3) rotations), for the bodies the robot maps.
    """
    out: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, carrier in (
        (body.PELVIS, body.PELVIS),
        (body.TORSO, body.TORSO),
        (body.HEAD, body.TORSO),
    ):
        if name not in robot.rest_transforms:
            continue
        rest_position, rest_rotation = rest_pose(robot, name)
        out[name] = (
            centre + rotate(rotations[carrier], rest_position - rest_centre),
            rotations[name] @ rest_rotation,
        )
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
    margin = settings.hip_yaw_margin
    for foot, (leg_low, leg_high) in robot.leg_yaw_ranges.items():
        if foot not in feet:
            continue
        rest = rest_pose(robot, foot)[1]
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
        rest_foot = rest_pose(robot, foot)[1]
        relative = transposed(turn) @ foot_rotations[foot][down] @ rest_foot.T
        yaw = np.arctan2(-relative[:, 0, 1], relative[:, 1, 1])
        roll = np.arcsin(np.clip(relative[:, 2, 1], -1.0, 1.0))
        hip_yaw = yaw_rotations(yaw)
        c, s = np.cos(roll), np.sin(roll)
        hip_roll = np.zeros((down.size, 3, 3))
        hip_roll[:, 0, 0] = 1.0
        hip_roll[:, 1, 1], hip_roll[:, 1, 2], hip_roll[:, 2, 1], hip_roll[:, 2, 2] = c, -s, s, c
        yaw_joint = centre[down] + rotate(turn, plane.yaw_origin - rest_centre)
        roll_joint = yaw_joint + rotate(turn @ hip_yaw, plane.roll_origin - plane.yaw_origin)
        normal = np.einsum("nij,j->ni", turn @ hip_yaw @ hip_roll, plane.pitch_axis)
        gap = foot_positions[foot][down] - roll_joint
        normals[down, row] = normal
        residuals[down, row] = np.einsum("ni,ni->n", normal, gap) - plane.offset
    gram = normals @ np.transpose(normals, (0, 2, 1)) + LEG_PLANE_DAMPING * np.eye(2)
    weights = np.linalg.solve(gram, residuals[:, :, None])[:, :, 0]
    return np.asarray(np.einsum("nki,nk->ni", normals, weights))


def _lean_within_ankle_roll(
    centre: FloatArray,
    pelvis: FloatArray,
    foot_positions: dict[str, FloatArray],
    foot_rotations: dict[str, FloatArray],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    limit: float,
) -> FloatArray:
    """(N, 3) horizontal move [m] of the hip centre that keeps every standing leg's sideways lean
    within ``limit`` [rad] of its lean in the reference pose.

    With its foot flat on the ground a leg leans sideways (its hip point off the ankle along the
    foot's lateral axis) only as far as the ankle roll joint turns: the hip, knee and ankle pitch
    axes are parallel, so the ankle roll is the tilt of the hip-ankle line about the foot's
    forward axis. A performer sways further over a standing foot than a robot ankle with a short
    roll range allows (G1: 15 deg; measured on LAFAN1, the targets asked 14-21 deg on 5 % of the
    stance frames of each foot): there the pelvis, at level 2, gave way (the ankle roll at its
    stop on 25 % of the steps, with 41 % of the pelvis error; benchmarks/fidelity_hip_path.py).
    Each standing foot's lean is clipped, the hip centre moved along that foot's lateral axis by
    what the clip takes; with both feet down the two moves are applied in turn, ``LEAN_PASSES``
    times. G1, pelvis error: LAFAN1 40 -> 37 mm, CMU 131_01 48 -> 45 mm (benchmarks/results/fid7.md).
    """
    shift = np.zeros_like(centre)
    for _ in range(LEAN_PASSES):
        for foot, (hip, _, _) in LEG_SIDES.items():
            if foot not in foot_positions or hip not in rest_hip:
                continue
            down = contacts[foot]
            if not down.any():
                continue
            rest_position, rest_rotation = rest_pose(robot, foot)
            reference = rest_hip[hip] - rest_position
            lean_reference = np.arctan2(reference[1], reference[2])
            flat = foot_rotations[foot][down] @ rest_rotation.T  # world from the flat foot
            hip_point = (
                centre[down] + shift[down] + rotate(pelvis[down], rest_hip[hip] - rest_centre)
            )
            leg = np.einsum("nji,nj->ni", flat, hip_point - foot_positions[foot][down])
            lean = np.arctan2(leg[:, 1], leg[:, 2])
            allowed = np.clip(lean, lean_reference - limit, lean_reference + limit)
            lateral = np.where(allowed != lean, leg[:, 2] * np.tan(allowed) - leg[:, 1], 0.0)
            shift[down] += lateral[:, None] * flat[:, :, 1]
    return shift


def _eased_move(
    move: FloatArray, contacts: dict[str, BoolArray], settings: MappingSettings, period: float
) -> FloatArray:
    """(N, 3) a hip-centre move [m] ramped into each touch-down over the
    ``landing_anticipation_time`` (``_ramp_into_landings``) and smoothed over the
    ``leg_plane_smoothing_time`` (a contact beginning or ending changes it at once);
    ``period``: the source frame period [s]."""
    landing_frames = int(round(settings.landing_anticipation_time / period))
    ramped = _ramp_into_landings(move, contacts, landing_frames)
    width = max(1, int(round(settings.leg_plane_smoothing_time / period)) | 1)
    return np.asarray(moving_average(ramped, width))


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


def _scaled_hip_centre(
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


def _hip_to_foot(
    centre: FloatArray,
    pelvis_rotations: FloatArray,
    rest_hip: dict[str, FloatArray],
    rest_centre: FloatArray,
    foot_positions: dict[str, FloatArray],
) -> dict[str, FloatArray]:
    """Foot -> (N, 3) vector from its foot target up to its hip [m], the hips carried by the hip
    centre and the pelvis rotations, for the feet with targets."""
    return {
        foot: centre + rotate(pelvis_rotations, rest_hip[hip] - rest_centre) - foot_positions[foot]
        for foot, (hip, _, _) in LEG_SIDES.items()
        if foot in foot_positions
    }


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
    legs = _hip_to_foot(centre, pelvis_rotations, rest_hip, rest_centre, foot_positions)
    for foot, leg in legs.items():
        down = contacts[foot]
        horizontal = np.linalg.norm(leg[:, :2], axis=1)
        needed = np.sqrt(np.maximum(shortest**2 - horizontal**2, 0.0))
        lift = np.where(down, np.maximum(lift, needed - leg[:, 2]), lift)
    raised = centre.copy()
    raised[:, 2] += np.maximum(lift, 0.0)
    return raised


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
    for leg in _hip_to_foot(
        centre, pelvis_rotations, rest_hip, rest_centre, foot_positions
    ).values():
        # Lowering cannot shorten a leg whose horizontal span alone is too long: there the
        # hips drop only as far as for 90 % of the reach, and the soft pelvis task gives way.
        horizontal = np.minimum(np.linalg.norm(leg[:, :2], axis=1), 0.9 * reach)
        allowed_height = np.sqrt(reach**2 - horizontal**2)
        drop = np.maximum(drop, leg[:, 2] - allowed_height)
    limited = centre.copy()
    limited[:, 2] -= drop
    return limited
