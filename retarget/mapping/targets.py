"""Per-frame task targets for a robot from a performer's motion (``Motion`` -> ``BodyTargets``).

The body parts are computed in their own modules and assembled here, in the order their
dependencies take (``s`` = leg scale, ``a`` = arm scale, robot rest poses from
``robot.rest_transforms``):

1. the feet where the performer's are, scaled, and the locks their contacts hold them at
   (``legs``: ``free_foot_targets``, ``reachable_foot_locks``);
2. the pelvis yaw kept within the hip yaw ranges of the standing feet (``trunk``);
3. the feet tracks: held at their locks, lifted clear, within the legs' reach (``legs``);
4. the hip centre, from the performer's, onto the leg planes of standing feet, within the legs'
   fold and extension (``trunk.hip_centre_targets``); swing feet then kept where their legs reach
   below it (``legs.swing_feet_within_legs``);
5. pelvis, torso and head carried by the hip centre (``trunk.trunk_targets``);
6. the hands at the robot's shoulders (``arms.hand_targets``).

Orientations: performer body frame (``calibration.body_rotations``) composed with the robot frame's
rest orientation, so a performer standing like the reference gives the robot's reference pose,
yawed by the performer's heading.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.body import BodyTargets, RobotBodyDimensions
from retarget.mapping.arms import hand_targets
from retarget.mapping.calibration import Calibration, body_rotations, calibrate, heading_rotations
from retarget.mapping.feet import foot_yaws
from retarget.mapping.legs import (
    foot_contacts,
    foot_tracks,
    free_foot_targets,
    locked_foot_rotations,
    reachable_foot_locks,
    swing_feet_held,
    swing_feet_within_legs,
)
from retarget.mapping.rest import hip_rest, rest_pose
from retarget.mapping.settings import MappingSettings
from retarget.mapping.stance import (
    RELEASE_FLIGHT_TIME,
    RELEASE_LANDING_TIME,
    RELEASE_TIME,
    RESTEP_PIECE_TIME,
    RESTEP_ROUNDS,
    RESTEP_TIME,
    relative_yaw_range,
    release_short_overlaps,
    restep_lagging_contacts,
)
from retarget.mapping.trunk import hip_centre_targets, pelvis_turned_to_feet, trunk_targets
from retarget.mocap.motion import Motion

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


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
    source_contacts = foot_contacts(source, settings)
    calibration = calibrate(
        source,
        robot,
        reference_frame=settings.reference_frame,
        max_arm_correction=settings.max_arm_correction,
        foot_contacts=source_contacts,
    )
    contacts = source_contacts if calibration_motion is None else None
    return targets_from_calibration(motion, robot, calibration, settings, contacts=contacts)


def targets_from_calibration(
    motion: Motion,
    robot: RobotBodyDimensions,
    calibration: Calibration,
    settings: MappingSettings,
    *,
    contacts: dict[str, BoolArray] | None = None,
) -> BodyTargets:
    """``compute_targets`` with a given calibration (e.g. one shared by several clips).

    Args:
        motion: the performer's motion.
        robot: the robot's dimensions and rest frames.
        calibration: performer-to-robot calibration.
        settings: mapping settings.
        contacts: ``legs.foot_contacts(motion, settings)`` when already found (None: found here).

    Returns:
        The targets.
    """
    leg_scale = calibration.leg_scale
    rotations = body_rotations(motion, calibration)
    pelvis_heading = heading_rotations(rotations[body.PELVIS])
    rest_hip, rest_centre = hip_rest(robot)
    if contacts is None:
        contacts = foot_contacts(motion, settings)

    free_targets, ankle_ground = free_foot_targets(
        motion, robot, calibration, rotations, pelvis_heading, rest_hip, settings
    )
    contacts, locks = _restepped_locks(free_targets, contacts, robot, settings, motion.frame_period)
    if settings.pelvis_yaw_from_feet and robot.leg_yaw_ranges:
        rotations = dict(rotations)
        standing = {
            foot: locked_foot_rotations(contacts[foot], yaws, rest_pose(robot, foot)[1])
            for foot, (_, yaws) in locks.items()
        }
        rotations[body.PELVIS] = pelvis_turned_to_feet(
            rotations[body.PELVIS], standing, contacts, robot, settings, motion
        )
    pelvis = rotations[body.PELVIS]
    positions, target_rotations = foot_tracks(
        free_targets, locks, contacts, pelvis, robot, settings, motion
    )

    centre = hip_centre_targets(
        motion,
        robot,
        leg_scale,
        ankle_ground,
        pelvis,
        positions,
        target_rotations,
        contacts,
        rest_hip,
        rest_centre,
        settings,
    )
    positions = swing_feet_within_legs(
        positions,
        target_rotations,
        contacts,
        centre,
        pelvis,
        rest_hip,
        rest_centre,
        robot,
        settings,
    )

    positions = swing_feet_held(
        positions,
        target_rotations,
        contacts,
        centre,
        pelvis,
        rest_centre,
        robot,
        settings,
        motion.frame_period,
    )
    parts = trunk_targets(robot, rotations, centre, rest_centre)
    parts.update(hand_targets(motion, robot, calibration, rotations, centre, rest_centre, settings))
    for name, (part_position, part_rotation) in parts.items():
        positions[name] = part_position
        target_rotations[name] = part_rotation

    ordered = [b for b in body.TASK_BODIES if b in positions]
    return BodyTargets(
        frame_period=motion.frame_period,
        positions={b: positions[b] for b in ordered},
        rotations={b: target_rotations[b] for b in ordered},
        contacts=contacts,
        leg_scale=leg_scale,
        arm_scale=calibration.arm_scale,
        source_positions=_displayed_joints(motion),
    )


def _restepped_locks(
    free_targets: dict[str, tuple[FloatArray, FloatArray]],
    contacts: dict[str, BoolArray],
    robot: RobotBodyDimensions,
    settings: MappingSettings,
    frame_period: float,
) -> tuple[dict[str, BoolArray], dict[str, tuple[FloatArray, FloatArray]]]:
    """The contacts with re-steps cut into those whose locks lag the performer's feet and short
    two-feet stances released (``stance.restep_lagging_contacts``, ``release_short_overlaps``),
    the locks (``legs.reachable_foot_locks``) decided again after each change, for up to
    ``RESTEP_ROUNDS`` rounds (a new lock may lag in turn).

    Returns:
        foot -> (N,) contact flags, and foot -> ((R, 3) lock positions [m], (R,) yaws [rad]).
    """
    # the landings decided so far, by their inputs: a round decides again only those a change
    # of the contacts reaches (the landings are decided in the order the contacts begin, each
    # from its own lock and the standing foot's decided one)
    decided: dict[bytes, tuple[FloatArray, float]] = {}
    locks = reachable_foot_locks(free_targets, contacts, robot, settings, decided)
    feet = (body.LEFT_FOOT, body.RIGHT_FOOT)
    if not all(foot in locks for foot in feet) or not settings.reachable_stances:
        return contacts, locks
    frame_yaws = (
        foot_yaws(free_targets[feet[0]][1], rest_pose(robot, feet[0])[1]),
        foot_yaws(free_targets[feet[1]][1], rest_pose(robot, feet[1])[1]),
    )
    yaw_range = relative_yaw_range(robot.foot_yaw_range, settings.foot_yaw_margin)
    piece = int(round(settings.contacts.min_contact_time / frame_period))
    step = int(round(RESTEP_TIME / frame_period))
    restep_piece = int(round(RESTEP_PIECE_TIME / frame_period))
    overlap = int(round(RELEASE_TIME / frame_period))
    flight = int(round(RELEASE_FLIGHT_TIME / frame_period))
    landing = int(round(RELEASE_LANDING_TIME / frame_period))

    def restep(
        flags: tuple[BoolArray, BoolArray], yaws: tuple[FloatArray, FloatArray]
    ) -> tuple[BoolArray, BoolArray]:
        return restep_lagging_contacts(flags, yaws, frame_yaws, yaw_range, step, restep_piece)

    def release(
        flags: tuple[BoolArray, BoolArray], yaws: tuple[FloatArray, FloatArray]
    ) -> tuple[BoolArray, BoolArray]:
        return release_short_overlaps(
            flags, yaws, frame_yaws, yaw_range, overlap, piece, flight, landing
        )

    for _ in range(RESTEP_ROUNDS):
        changed = False
        for change in (restep, release):
            cut = change(
                (contacts[feet[0]], contacts[feet[1]]), (locks[feet[0]][1], locks[feet[1]][1])
            )
            if np.array_equal(cut[0], contacts[feet[0]]) and np.array_equal(
                cut[1], contacts[feet[1]]
            ):
                continue
            changed = True
            contacts = {**contacts, feet[0]: cut[0], feet[1]: cut[1]}
            locks = reachable_foot_locks(free_targets, contacts, robot, settings, decided)
        if not changed:
            break
    return contacts, locks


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


__all__ = ["MappingSettings", "compute_targets", "foot_contacts", "targets_from_calibration"]
