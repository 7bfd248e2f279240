"""Stage 1: a loaded ``Motion`` onto a loaded ``Robot`` as the robot's ``BodyTargets``.

The performer's world poses are calibrated to the robot's dimensions (``retarget.mapping``), and
torso and head orientations are kept within what the robot's joints between them can turn.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from retarget.body import HEAD, PELVIS, TORSO, BodyTargets
from retarget.capsules import foot_footprints
from retarget.errors import ConfigurationError, RetargetError
from retarget.ik.model import KinematicModel
from retarget.mapping.segments import target_directions
from retarget.mapping.settings import robot_mapping_settings
from retarget.mapping.targets import compute_targets
from retarget.mapping.upper_body import within_single_axis
from retarget.mocap.motion import Motion, load_motion
from retarget.pipeline.options import RunOptions
from retarget.robot import Robot, body_dimensions

FloatArray = npt.NDArray[np.float64]

#: Joints whose world axes in the reference pose are within this angle of each other turn about
#: one axis (``single_joint_axis``) [rad].
SAME_AXIS = 1e-3


def body_targets(motion: Motion, robot: Robot, options: RunOptions) -> BodyTargets:
    """The robot's frame targets for every source frame of ``motion``.

    Args:
        motion: the performer's motion (world poses [m], Z up).
        robot: the robot (its dimensions and reference pose are used).
        options: run options (the BVH overrides, to read the whole file again for calibration).

    Raises:
        ConfigurationError: the clip has fewer than 2 frames.
    """
    dimensions = dataclasses.replace(body_dimensions(robot), foot_footprints=foot_footprints(robot))
    targets = compute_targets(
        motion,
        dimensions,
        settings=robot_mapping_settings(robot.settings.weights),
        calibration_motion=whole_clip(motion, options),
    )
    targets = upper_body_within_joints(
        robot.model, robot.frames, robot.reference_configuration, targets
    )
    targets = dataclasses.replace(targets, directions=target_directions(motion, targets, robot))
    if targets.frame_count < 2:
        raise ConfigurationError(f"{motion.source}: the clip needs at least 2 frames to retarget")
    return targets


def whole_clip(motion: Motion, options: RunOptions) -> Motion | None:
    """The whole file a part of a clip (``--start``/``--end``) was cut from, to calibrate on.

    None when ``motion`` is the whole file, or the file cannot be read again (then the part is
    calibrated on itself).
    """
    start = int(motion.start_frame)
    total = int(motion.file_frame_count)
    skipped = int(motion.leading_poses_skipped)  # not motion: not part of a clip
    if start == skipped and (total == 0 or start + motion.frame_count >= total):
        return None
    try:
        return load_motion(
            motion.source,
            units=options.units,
            up_axis=options.up_axis,
            mapping_file=options.mapping_file,
        )
    except (RetargetError, OSError):
        return None


def single_joint_axis(
    model: KinematicModel,
    frames: dict[str, str],
    reference: FloatArray,
    body_name: str,
    carrier: str = "pelvis",
) -> tuple[FloatArray, FloatArray] | None:
    """The axis the joints between ``carrier``'s and ``body_name``'s frames turn about, if one.

    The joints on the chain are those moving ``body_name``'s frame and not ``carrier``'s (their
    columns of the frames' Jacobians, the free-flyer's moving both), their axes the angular parts
    of those columns, in the reference pose.

    Args:
        model: the robot's ``KinematicModel``.
        frames: semantic body -> frame name.
        reference: the reference configuration (nq,).
        body_name: the upper body (e.g. ``torso``).
        carrier: the body the chain starts from.

    Returns:
        ``(axis, rest_relative)``: the (3,) unit axis in ``carrier``'s frame and the (3, 3)
        rotation ``carrier`` -> ``body_name`` in the reference pose; None when either body is not
        mapped, or no joint or joints with two or more axes lie between them.
    """
    if body_name not in frames or carrier not in frames:
        return None
    model.update(reference)
    ids = [model.frame_id(frames[name]) for name in (carrier, body_name)]
    moved = [np.abs(model.frame_jacobian(i)).max(axis=0) > 1e-12 for i in ids]
    axes = model.frame_jacobian(ids[1])[3:, moved[1] & ~moved[0]]
    if axes.shape[1] == 0:
        return None
    axes = axes / np.linalg.norm(axes, axis=0, keepdims=True)
    if np.linalg.norm(np.cross(axes[:, :1].T, axes.T), axis=1).max() > SAME_AXIS:
        return None
    carrier_rotation = model.frame_pose(ids[0]).rotation
    axis = carrier_rotation.T @ axes[:, 0]
    return axis, carrier_rotation.T @ model.frame_pose(ids[1]).rotation


def upper_body_within_joints(
    model: KinematicModel, frames: dict[str, str], reference: FloatArray, targets: BodyTargets
) -> BodyTargets:
    """Torso and head orientation targets turned relative to the pelvis target only about the axis
    of the joints between them where those turn about one axis (H1's torso yaw;
    ``retarget.mapping.upper_body``); other targets unchanged."""
    for name in (TORSO, HEAD):
        found = single_joint_axis(model, frames, reference, name, PELVIS)
        if found is not None:
            targets = within_single_axis(targets, name, found[0], found[1], PELVIS)
    return targets
