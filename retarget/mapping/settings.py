"""Settings of the performer -> robot mapping (one frozen dataclass, read by every body part)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from retarget.mapping.contacts import ContactSettings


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
            ``trunk._shift_onto_leg_planes``).
        leg_plane_smoothing_time: moving average of that move [s] (a contact beginning or ending
            changes it at once; measured on H1, 0.1 s against none: LAFAN1 91 -> 17 level-1
            fallbacks, CMU 131_01 time dilation 1.48 -> 1.22).
        landing_anticipation_time: over this time before a contact begins the pelvis target
            anticipates the landing foot's lock: the leg-plane move the touch-down brings is
            ramped in (``trunk._ramp_into_landings``) and the pelvis yaw kept within the landing leg's
            hip yaw range (``trunk._pelvis_turn``) [s] (0: from the touch-down on; measured on H1,
            LAFAN1, 0.1 s against 0: level-1 fallbacks 11 -> 10, none at the landings of frames
            640 and 1439).
        swing_within_leg_range: a swing foot's orientation target is kept within the yaw and
            roll a leg without an ankle roll can take below the pelvis target
            (``RobotBodyDimensions.leg_planes``, ``legs._swing_reach``).
        keep_legs_foldable: no leg is asked to be shorter than the robot's knee range folds it
            (``RobotBodyDimensions.folded_leg_length``): the hip centre is raised above standing
            feet, swing feet are moved away from their hips.
        swing_feet_within_reach: swing feet moved where the legs reach them with the pelvis near
            its target (``legs.swing_feet_held``).
        swing_within_hip_roll: a swing foot of a leg without an ankle roll is kept where its hip
            yaw and roll can put it below the pelvis target (``legs._swing_foot_within_roll``;
            measured on H1, LAFAN1: the high kick asked for the hip roll past its 0.43 rad stop,
            3 level-1 fallbacks at scale 1 and 6 at 0.2, feet 10 / 491 mm off, against none).
        swing_foot_gap: a swing foot's sole is kept this far sideways from the standing foot's
            while they pass each other [m] (``swing_clearance.swing_feet_apart``); None: not kept.
        foot_yaw_margin: feet on the ground together keep their relative yaw this far inside the
            range the robot's hip yaw joints allow (``RobotBodyDimensions.foot_yaw_range``) [rad].
            The margin holds the landing feet, and with them the pelvis, turned away from a
            performer who turns further than the hip yaw joints allow, the largest class of
            unlike samples on JVRC-1 and H1 (``benchmarks/unlike_classes.py``). 0 instead of
            10 deg (``benchmarks/quality.py``): LAFAN1 pose mean / unlike JVRC-1 6.0 deg / 3.9 % ->
            5.9 / 3.2 %, H1 18.6 / 34 % -> 17.8 / 29 %, G1 unchanged, but JVRC-1 on CMU 131_01
            then had its links in contact on 3.3 % of the rows instead of 0 (exact meshes): kept
            at 10 deg by default. A robot's ``[weights] foot_yaw_margin``
            (:func:`robot_mapping_settings`) sets its own: with the self-collision dampers now
            131_01 has no contact at 0 either; JVRC-1 takes 5 deg (robots/jvrc1/retarget.toml); H1 gains
            nothing below 10 (LAFAN1 unlike 15.7 -> 15.8 %, skate 1.10 -> 1.19 mm/s at 5 deg).
        hip_yaw_margin: the pelvis yaw above standing feet (``trunk._pelvis_turn``) and a swing
            foot's yaw and roll below the pelvis (``legs._swing_reach``) keep this far inside the
            hip yaw (and roll) ranges [rad]: the smoothed turn and the pelvis's tilt take the
            pelvis past a range's end by as much (H1, LAFAN1's pirouette at frames 1964-1978:
            0.51 rad from the standing foot without it, the range 0.43).
        max_arm_correction: largest rest-arm correction [rad] (0, the default: none; the
            segment-direction tasks make resting arms hang like the performer's: on LAFAN1 -> G1
            with 30 deg the pose mean was 8.6 deg, p95 20.5, unlike 21 %; with 0 7.7 / 18.0 / 18 %;
            JVRC-1 9.0 / 22.5 / 8 %).
        hand_smoothing_time: width of the moving average applied to hand orientations [s]
            (0: none).
        ankle_roll_margin: the hip centre above standing feet keeps each leg's sideways lean
            this far inside the ankle roll range (``RobotBodyDimensions.ankle_roll_range``;
            ``trunk._lean_within_ankle_roll``) [rad]; None: not kept.
        foot_inward: the feet stand at most this far inward (towards the other foot, in the
            pelvis heading) of the robot's hip [m] (``legs._within_lateral_reach``); None: as far
            as the ankle roll lets a flat foot. A robot's ``[weights] foot_inward``
            (:func:`robot_mapping_settings`): JVRC-1's thighs meet its pelvis where its hips
            turn the legs inwards past their reference.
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
    swing_feet_within_reach: bool = True
    swing_within_hip_roll: bool = True
    swing_foot_gap: float | None = 0.04
    foot_yaw_margin: float = float(np.radians(10.0))
    hip_yaw_margin: float = float(np.radians(5.0))
    ankle_roll_margin: float | None = float(np.radians(2.0))
    foot_inward: float | None = None
    max_arm_correction: float = 0.0
    hand_smoothing_time: float = 0.0
    reference_frame: int | None = None


def robot_mapping_settings(weights: Mapping[str, float]) -> MappingSettings:
    """The mapping settings of a robot: the defaults, with the mapping keys of its
    ``[weights]`` (``foot_inward`` [m], ``foot_yaw_margin`` [rad])."""
    inward = weights.get("foot_inward")
    default = MappingSettings()
    return MappingSettings(
        foot_inward=None if inward is None else float(inward),
        foot_yaw_margin=float(weights.get("foot_yaw_margin", default.foot_yaw_margin)),
    )
