"""Per-frame task targets for a robot from a performer's motion (``Motion`` -> ``BodyTargets``).

Positions (``s`` = leg scale, ``a`` = arm scale, robot rest poses from ``robot.rest_transforms``):

- hip centre (mid-point of the hips): horizontal ``s * x_performer``; height
  ``ankle_height + s * (z_performer - z_ankle_ground)``: heights above the performer's ankle level
  scale like the legs. It is lowered where a leg would otherwise be stretched beyond
  ``max_leg_extension`` of the robot's leg;
- pelvis, torso, head: the hip centre plus the robot's rest offset from its own hip centre, turned
  by the performer's pelvis (pelvis) or torso (torso, head) orientation;
- feet: horizontal ``s * x_ankle`` plus a lateral correction (in the pelvis heading) that puts the
  feet under the robot's hips as the performer's are under theirs; height ``ankle_height +
  s * (z_ankle - z_ankle_ground)``, never below ``ankle_height``;
- hands: the robot's shoulder (hip centre + rest offset turned by the torso) plus ``a`` times the
  performer's shoulder -> wrist vector.

Orientations: performer body frame (``calibration.body_rotations``) composed with the robot frame's
rest orientation, so a performer standing like the reference gives the robot's reference pose,
yawed by the performer's heading.

Feet in contact (``contacts.detect_foot_contacts``) are locked: flat (a pure yaw composed with the
rest orientation), at ``ankle_height``, at the contact's mean horizontal position and mean yaw,
constant over the whole contact. In swing the free target is shifted by an offset that joins the
lock before and the lock after (smoothstep in time, rotations along the geodesic), so the target is
continuous at every contact transition and the correction is spread over the whole swing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.errors import ConfigurationError
from retarget.mapping.calibration import (
    Calibration,
    body_rotations,
    calibrate,
    heading_rotations,
    level_frame_from_forward,
)
from retarget.mapping.contacts import (
    ContactSettings,
    detect_foot_contacts,
    ground_level,
    intervals,
)
from retarget.mocap.conventions import LEFT_TOE, RIGHT_TOE
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_SIDES = {
    body.LEFT_FOOT: (body.LEFT_HIP, LEFT_TOE, 1.0),
    body.RIGHT_FOOT: (body.RIGHT_HIP, RIGHT_TOE, -1.0),
}
_HAND_SHOULDER = {body.LEFT_HAND: body.LEFT_SHOULDER, body.RIGHT_HAND: body.RIGHT_SHOULDER}


@dataclass(frozen=True)
class MappingSettings:
    """Settings of the performer -> robot mapping.

    Attributes:
        contacts: foot contact detection thresholds.
        blend_time: fade-out of the lock offset before the first and after the last contact [s]
            (between two contacts the offset is spread over the whole swing).
        max_leg_extension: hip -> ankle target distance is kept under this fraction of the robot's
            leg length, by lowering the hips [-].
        reference_frame: standing frame for calibration; automatic when None.
    """

    contacts: ContactSettings = field(default_factory=ContactSettings)
    blend_time: float = 0.1
    max_leg_extension: float = 0.98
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


def _yaw_rotations(yaw: FloatArray) -> FloatArray:
    return level_frame_from_forward(np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1))


@dataclass(frozen=True)
class _FootTrack:
    positions: FloatArray
    rotations: FloatArray
    contact: BoolArray


def _smoothstep(u: FloatArray) -> FloatArray:
    u = np.clip(u, 0.0, 1.0)
    return np.asarray(u * u * (3.0 - 2.0 * u))


def _along_geodesic(start: Rotation, stop: Rotation, weight: FloatArray) -> FloatArray:
    """Rotations from ``start`` (weight 0) to ``stop`` (weight 1), element-wise, as matrices."""
    step = (start.inv() * stop).as_rotvec()
    return np.asarray((start * Rotation.from_rotvec(weight[:, None] * step)).as_matrix())


def _transposed(rotations: FloatArray) -> FloatArray:
    return np.transpose(rotations, (0, 2, 1))


def _lock_foot(
    free_positions: FloatArray,
    free_rotations: FloatArray,
    contact: BoolArray,
    rest_rotation: FloatArray,
    ankle_height: float,
    blend_frames: int,
) -> _FootTrack:
    """Lock a foot target during each contact; in swing, add an offset that joins the locks.

    The offset (locked pose minus free pose) is measured at the last frame of a contact and at the
    first frame of the next one, and interpolated (smoothstep in time, geodesic for rotations)
    over the swing between them, so the target is continuous and the correction is spread over the
    whole swing. Before the first and after the last contact the offset fades out over
    ``blend_frames``. Vectorised over contacts and frames.
    """
    positions = free_positions.copy()
    rotations = free_rotations.copy()
    runs = np.array(intervals(contact), dtype=np.int64).reshape(-1, 2)
    if runs.shape[0] > 0:
        starts, stops = runs[:, 0], runs[:, 1]
        in_contact = np.flatnonzero(contact)
        run_of = np.searchsorted(starts, in_contact, side="right") - 1
        lengths = (stops - starts).astype(float)
        heading = (free_rotations[in_contact] @ rest_rotation.T)[:, :, 0]
        mean_x = np.bincount(run_of, free_positions[in_contact, 0]) / lengths
        mean_y = np.bincount(run_of, free_positions[in_contact, 1]) / lengths
        yaw = np.arctan2(np.bincount(run_of, heading[:, 1]), np.bincount(run_of, heading[:, 0]))
        lock_positions = np.column_stack([mean_x, mean_y, np.full(len(starts), ankle_height)])
        lock_rotations = _yaw_rotations(yaw) @ rest_rotation
        positions[in_contact] = lock_positions[run_of]
        rotations[in_contact] = lock_rotations[run_of]

        last, first = stops - 1, starts
        shift_end = lock_positions - free_positions[last]
        shift_start = lock_positions - free_positions[first]
        turn_end = Rotation.from_matrix(lock_rotations @ _transposed(free_rotations[last]))
        turn_start = Rotation.from_matrix(lock_rotations @ _transposed(free_rotations[first]))

        swing = np.flatnonzero(~contact)
        between = swing[(swing > first[0]) & (swing < last[-1])]
        if between.size:
            k = np.searchsorted(stops, between, side="right") - 1
            weight = _smoothstep((between - last[k]) / (first[k + 1] - last[k]).astype(float))
            positions[between] += (1.0 - weight)[:, None] * shift_end[k] + (
                weight[:, None] * shift_start[k + 1]
            )
            rotations[between] = (
                _along_geodesic(turn_end[k], turn_start[k + 1], weight) @ free_rotations[between]
            )
        identity = Rotation.identity()
        for frames, boundary, shift, turn in (
            (swing[swing < first[0]], first[0], shift_start[0], turn_start[0]),
            (swing[swing > last[-1]], last[-1], shift_end[-1], turn_end[-1]),
        ):
            if frames.size == 0:
                continue
            distance = np.abs(frames - boundary).astype(float)
            weight = _smoothstep(1.0 - distance / (blend_frames + 1.0))
            positions[frames] += weight[:, None] * shift
            turns = _along_geodesic(
                Rotation.concatenate([identity] * frames.size),
                Rotation.concatenate([turn] * frames.size),
                weight,
            )
            rotations[frames] = turns @ free_rotations[frames]
    swing_mask = ~contact
    positions[swing_mask, 2] = np.maximum(positions[swing_mask, 2], ankle_height)
    return _FootTrack(positions, rotations, contact.copy())


def compute_targets(
    motion: Motion, robot: RobotBodyDimensions, *, settings: MappingSettings | None = None
) -> BodyTargets:
    """Calibrated world pose targets of the robot's frames, one per source frame.

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions and rest frames.
        settings: mapping settings; defaults when None.

    Returns:
        Targets for every task body the robot maps, foot contacts, scales and the performer's
        joint positions.

    Raises:
        ConfigurationError: the robot lacks a landmark the mapping needs.
    """
    settings = settings or MappingSettings()
    calibration = calibrate(motion, robot, reference_frame=settings.reference_frame)
    return targets_from_calibration(motion, robot, calibration, settings)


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
    performer_hips = motion.positions(body.LEFT_HIP) - motion.positions(body.RIGHT_HIP)
    performer_half_width = 0.5 * float(
        np.linalg.norm(performer_hips[calibration.reference_frame, :2])
    )
    lateral_correction = robot_half_width - leg_scale * performer_half_width

    positions: dict[str, FloatArray] = {}
    target_rotations: dict[str, FloatArray] = {}
    contacts: dict[str, BoolArray] = {}
    ankle_grounds = []
    blend_frames = max(0, int(round(settings.blend_time / motion.frame_period)))
    for foot, (_hip, toe, side_sign) in _SIDES.items():
        ankle = motion.positions(foot)
        contact = detect_foot_contacts(
            [ankle, motion.positions(toe)], motion.frame_period, settings.contacts
        )
        ankle_ground = ground_level(ankle[:, 2], settings.contacts.ground_percentile)
        ankle_grounds.append(ankle_ground)
        if foot not in maps:
            contacts[foot] = contact
            continue
        _, rest_rotation = _rest(robot, foot)
        ankle_height = robot.ankle_height[foot]
        free = np.empty_like(ankle)
        free[:, :2] = leg_scale * ankle[:, :2]
        free += _rotate(pelvis_heading, np.array([0.0, side_sign * lateral_correction, 0.0]))
        free[:, 2] = ankle_height + leg_scale * (ankle[:, 2] - ankle_ground)
        track = _lock_foot(
            free,
            rotations[foot] @ rest_rotation,
            contact,
            rest_rotation,
            ankle_height,
            blend_frames,
        )
        positions[foot] = track.positions
        target_rotations[foot] = track.rotations
        contacts[foot] = track.contact

    centre = _hip_centre_targets(motion, robot, leg_scale, float(np.mean(ankle_grounds)))
    centre = _limit_leg_extension(
        centre, rotations[body.PELVIS], rest_hip, rest_centre, positions, robot, settings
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
    for hand, shoulder in _HAND_SHOULDER.items():
        if hand not in maps:
            continue
        rest_shoulder, _ = _rest(robot, shoulder)
        _, rest_rotation = _rest(robot, hand)
        robot_shoulder = centre + _rotate(rotations[body.TORSO], rest_shoulder - rest_centre)
        reach = motion.positions(hand) - motion.positions(shoulder)
        positions[hand] = robot_shoulder + arm_scale * reach
        target_rotations[hand] = rotations[hand] @ rest_rotation

    ordered = [b for b in body.TASK_BODIES if b in positions]
    return BodyTargets(
        frame_period=motion.frame_period,
        positions={b: positions[b] for b in ordered},
        rotations={b: target_rotations[b] for b in ordered},
        contacts=contacts,
        leg_scale=leg_scale,
        arm_scale=arm_scale,
        source_positions={
            name: motion.world_positions[:, i] for i, name in enumerate(motion.joint_names)
        },
    )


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
