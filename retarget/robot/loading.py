"""Load a robot by shipped name or URDF path: settings, model, frames, soles, reference pose."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget.body import (
    FEET,
    HANDS,
    LANDMARKS,
    LEFT_FOOT,
    LEFT_HIP,
    PELVIS,
    RIGHT_HIP,
    RobotBodyDimensions,
)
from retarget.errors import ConfigurationError, RobotModelError, UnknownNameError, UnknownRobotError
from retarget.ik.model import JointLimits, KinematicModel
from retarget.paths import robots_dir
from retarget.robot.detection import Detection, detect_frames, finger_bases, mimic_joints
from retarget.robot.dimensions import joint_configuration, measure_body_dimensions, place_on_ground
from retarget.robot.geometry import (
    Sole,
    SoleMeasurement,
    body_inertia,
    measure_sole,
    sole_at_sole_frame,
    sole_from_frames,
    sole_from_inertia,
    sole_from_leg,
)
from retarget.robot.reference import find_reference_pose
from retarget.robot.settings import SETTINGS_FILE_NAME, RobotSettings, find_key_line, parse_settings
from retarget.robot.shoulder_branches import keep_shoulders_on_reference_side
from retarget.robot.structure import check_urdf_tree
from retarget.robot.urdf_text import CleanedUrdf, clean_urdf

FloatArray = npt.NDArray[np.float64]
Reporter = Callable[[str], None]

#: Folder of the shipped robots (one sub-folder with a ``retarget.toml`` each).
ROBOTS_DIR: Final = robots_dir()
#: Robot used when none is given.
DEFAULT_ROBOT: Final = "jvrc1"
#: Frames every robot must map (the rest, torso and head, are optional; a robot detected without
#: arms maps no hands and no shoulders).
REQUIRED_FRAMES: Final = (PELVIS, *FEET, *HANDS, *LANDMARKS)


@dataclass
class Robot:
    """A loaded robot, ready for the IK.

    Attributes:
        name: robot name.
        settings: the settings in force, completed by detection and measurement where the file was
            silent (``settings.source`` is the file, or ``None``).
        model: the kinematic model (free-flyer root, locked joints removed, operating limits set).
        urdf_path: the URDF file.
        frames: semantic body or landmark -> frame name, as used.
        reference_configuration: (nq,) standing reference: soles flat on ``z = 0``, pelvis above
            ``x = y = 0``, facing ``+X``.
        velocity_scale: the factor every velocity limit was derated by when loading.
    """

    name: str
    settings: RobotSettings
    model: KinematicModel
    urdf_path: Path
    frames: dict[str, str]
    reference_configuration: FloatArray
    velocity_scale: float = 1.0

    @property
    def hands(self) -> tuple[str, ...]:
        """The hand bodies the robot maps (``()`` for a legs-only robot: no hand tasks)."""
        return tuple(hand for hand in HANDS if hand in self.frames)

    @property
    def soles(self) -> dict[str, Sole]:
        """Foot body -> sole, in the foot frame."""
        return self.settings.soles


def shipped_robots() -> dict[str, Path]:
    """Shipped robot name -> its settings file, found by scanning ``robots/*/retarget.toml``."""
    if not ROBOTS_DIR.is_dir():
        return {}
    return {p.parent.name: p for p in sorted(ROBOTS_DIR.glob(f"*/{SETTINGS_FILE_NAME}"))}


def _settings_for(robot: str | Path) -> RobotSettings:
    """The settings of a robot name or path (empty ones, to be detected, for a bare URDF)."""
    text = str(robot)
    looks_like_path = (
        isinstance(robot, Path)
        or text.endswith((".urdf", ".toml", ".xml"))
        or ("/" in text or "\\" in text)
    )
    if not looks_like_path:
        shipped = shipped_robots()
        if text in shipped:
            return parse_settings(shipped[text])
        names = ", ".join(shipped) or "none"
        raise UnknownRobotError(
            f"unknown robot '{text}'; shipped robots: {names} (or give the path to a .urdf file)"
        )
    path = Path(robot)
    if path.suffix == ".toml":
        if not path.is_file():
            raise RobotModelError(path, "robot settings file not found")
        return parse_settings(path)
    if not path.is_file():
        raise RobotModelError(path, "URDF file not found (give the path to a .urdf file)")
    beside = path.parent / SETTINGS_FILE_NAME
    if beside.is_file():
        return parse_settings(beside, urdf=path)
    return RobotSettings(name=path.stem, urdf=path.resolve(), frames={}, soles={})


def _in_settings(
    settings: RobotSettings, key: str, error: UnknownNameError, table: str | None = None
) -> UnknownNameError:
    """Re-issue ``error`` as naming the settings file (and line) instead of the URDF."""
    if settings.source is None:
        return error
    text = settings.source.read_text(encoding="utf-8")
    line = find_key_line(text, key, table)
    where = f"{settings.source}" + (f":{line}" if line else "")
    return UnknownNameError(error.kind, error.name, error.available, where=where)


def _build_model(
    settings: RobotSettings,
    cleaned: CleanedUrdf,
    report: Reporter,
    extra_locked: Mapping[str, float] | None = None,
) -> KinematicModel:
    """The kinematic model: the settings' locked joints (for a bare URDF: the mimic joints and
    the joints they follow, and ``extra_locked``) removed."""
    locked = dict(settings.locked_joints)
    if settings.source is None:
        mimics = mimic_joints(settings.urdf)
        if mimics:
            full = KinematicModel.from_urdf(settings.urdf, text=cleaned.text)
            names = sorted(set(mimics) | set(mimics.values()))
            for name in names:
                if name in full.joint_names:
                    i = full.joint_index(name)
                    locked[name] = float(np.clip(0.0, full.limits.lower[i], full.limits.upper[i]))
            report(
                f"locked {len(locked)} mimic joints and the joints they follow: {', '.join(names)}"
            )
        locked.update(extra_locked or {})
    try:
        return KinematicModel.from_urdf(
            settings.urdf, floating_base=True, locked_joints=locked, text=cleaned.text
        )
    except UnknownNameError as e:
        raise _in_settings(settings, e.name, e, "locked_joints") from None


def _operating_limits(
    model: KinematicModel, settings: RobotSettings, velocity_scale: float
) -> JointLimits:
    """The limits in force: the settings' operating velocity and position limits in place of the
    URDF's, then every velocity limit times ``velocity_scale``.

    Raises:
        UnknownNameError: a joint the model does not have.
        RobotModelError: an operating position range outside the URDF's.
    """
    velocity = np.array(model.limits.velocity, dtype=float)
    for name, limit in settings.velocity_limits.items():
        try:
            velocity[model.joint_index(name)] = limit
        except UnknownNameError as e:
            raise _in_settings(settings, name, e, "velocity_limits") from None
    lower, upper = model.limits.lower.copy(), model.limits.upper.copy()
    for name, (low, high) in settings.position_limits.items():
        try:
            i = model.joint_index(name)
        except UnknownNameError as e:
            raise _in_settings(settings, name, e, "position_limits") from None
        if low < lower[i] - 1e-9 or high > upper[i] + 1e-9:
            source = settings.source or settings.urdf
            text = source.read_text(encoding="utf-8") if settings.source else ""
            raise RobotModelError(
                source,
                f"[position_limits] {name} = [{low:g}, {high:g}] is outside the URDF's range "
                f"[{lower[i]:g}, {upper[i]:g}]: an operating range narrows the rated one",
                line=find_key_line(text, name, "position_limits") if text else None,
            )
        lower[i], upper[i] = max(low, lower[i]), min(high, upper[i])
    return JointLimits(lower=lower, upper=upper, velocity=velocity * velocity_scale)


def _complete_frames(
    model: KinematicModel, settings: RobotSettings, report: Reporter
) -> tuple[dict[str, str], Detection | None]:
    """The settings' frames, completed by detection where they are silent (and the detection)."""
    frames = dict(settings.frames)
    missing = [b for b in REQUIRED_FRAMES if b not in frames]
    detection = None
    if missing:
        hand_links: set[str] = set()
        finger_links: set[str] = set()
        if settings.source is None:
            fingers = mimic_joints(settings.urdf)
            hand_links, finger_links = finger_bases(
                settings.urdf, set(fingers) | set(fingers.values())
            )
        try:
            detection = detect_frames(model, hand_links=hand_links, finger_links=finger_links)
        except RobotModelError as e:
            if settings.source is None:
                raise
            raise RobotModelError(
                settings.source,
                f"[frames] lacks {', '.join(missing)} and they cannot be detected: {e.message}",
            ) from e
        added = {b: f for b, f in detection.frames.items() if b not in frames}
        frames.update(added)
        chosen = ", ".join(f"{b}={f}" for b, f in added.items())
        origin = "no settings file" if settings.source is None else f"not in {settings.source}"
        report(
            f"robot '{settings.name}': frames detected from the kinematic tree ({origin}): {chosen}"
        )
        for note in detection.notes:
            report(f"detection: {note}")
        if not any(hand in frames for hand in HANDS):
            report(
                f"robot '{settings.name}' has no arms: legs, pelvis and torso are retargeted, "
                "no hands"
            )
    for body, frame in frames.items():
        if not model.model.existFrame(frame):
            error = UnknownNameError("frame", frame, set(model.frame_names))
            raise _in_settings(settings, body, error, "frames")
    return frames, detection


def _quiet(_message: str) -> None:
    """A reporter that drops its notes (a step repeated: only the last one is reported)."""


def _joints_off_the_body(
    model: KinematicModel, frames: Mapping[str, str], joints: tuple[str, ...]
) -> list[str]:
    """Those of ``joints`` that move none of the chosen frames (e.g. a spinning lidar)."""
    on_body: set[str] = set()
    for frame in frames.values():
        joint = int(model.model.frames[model.frame_id(frame)].parentJoint)
        while joint > 0:
            on_body.add(str(model.model.names[joint]))
            joint = int(model.model.parents[joint])
    return [j for j in joints if j in model.joint_names and j not in on_body]


def _leg_length(model: KinematicModel, frames: Mapping[str, str], foot: str) -> float:
    """Hip-to-foot-frame distance [m] of a foot's leg in the neutral configuration."""
    hip = LEFT_HIP if foot == LEFT_FOOT else RIGHT_HIP
    model.update_placements(model.neutral_configuration())
    points = [model.frame_pose(model.frame_id(frames[b])).translation for b in (hip, foot)]
    return float(np.linalg.norm(np.asarray(points[0]) - np.asarray(points[1])))


def _sole_without_geometry(
    model: KinematicModel, frames: Mapping[str, str], foot: str
) -> SoleMeasurement:
    """A foot's sole when it has no readable geometry, from the best of what remains: the frames
    fixed below it (contact points), the foot frame itself where it is a sole frame, the foot's
    inertia (the equivalent box's bottom face), else the leg's length. A length or width the
    source leaves unknown comes from the inertia, else from the leg's length; and then the
    centre, unknown too, is put under the foot's centre of mass (where it has a mass)."""
    frame = frames[foot]
    leg = sole_from_leg(_leg_length(model, frames, foot))
    inertia = sole_from_inertia(model, frame)
    found = sole_from_frames(model, frame) or sole_at_sole_frame(model, frame) or inertia or leg
    s = found.sole
    if s.length > 0.0 and s.width > 0.0 and found is not leg:
        return found
    size = inertia or leg
    length = s.length if s.length > 0.0 else size.sole.length
    width = s.width if s.width > 0.0 else size.sole.width
    offset = np.array(s.offset, dtype=float)
    source = found.source if found is leg else f"{found.source}; its size from {size.source}"
    mass, _ = body_inertia(model, frame)
    if mass is not None and (found is leg or s.length <= 0.0):
        offset[:2] = mass.centre[:2]
        source += "; centred under the foot's centre of mass"
    return SoleMeasurement(Sole(offset=offset, length=length, width=width), source)


def _complete_soles(
    model: KinematicModel, settings: RobotSettings, frames: Mapping[str, str], report: Reporter
) -> dict[str, Sole]:
    """The settings' soles, completed where they are silent: measured from the foot's geometry,
    else found without it (:func:`_sole_without_geometry`); each with a note saying where it came
    from."""
    soles = dict(settings.soles)
    for foot in FEET:
        if foot in soles:
            continue
        measured = measure_sole(model, frames[foot]) or _sole_without_geometry(model, frames, foot)
        soles[foot] = measured.sole
        s = measured.sole
        report(
            f"{foot}: sole {s.length:.3f} x {s.width:.3f} m, {round(-s.offset[2], 3) + 0.0:.3f} m below "
            f"{frames[foot]}, measured from {measured.source}"
        )
    return soles


def _keep_bent(
    model: KinematicModel,
    settings: RobotSettings,
    ranges: Mapping[str, tuple[float, float]],
    joints: str,
    report: Reporter,
) -> None:
    """Narrow the ranges in force of the knees or elbows (``joints``, for the note) to ``ranges``
    (the found reference's: bent off straight), but not those the settings give an operating
    range."""
    limits = model.limits
    lower, upper = limits.lower.copy(), limits.upper.copy()
    kept = []
    for name, (low, high) in ranges.items():
        if name in settings.position_limits:
            continue
        i = model.joint_index(name)
        lower[i], upper[i] = max(low, lower[i]), min(high, upper[i])
        kept.append(f"{name} [{lower[i]:+.2f}, {upper[i]:+.2f}]")
    if kept:
        model.with_limits(JointLimits(lower=lower, upper=upper, velocity=limits.velocity))
        report(f"{joints} kept bent off straight (operating ranges, rad): {', '.join(kept)}")


def load_robot(
    robot: str | Path = DEFAULT_ROBOT,
    *,
    velocity_scale: float = 1.0,
    report: Reporter | None = None,
) -> Robot:
    """Load a shipped robot by name, or any URDF by path.

    A URDF path uses the ``retarget.toml`` beside it when there is one; otherwise (or for what that
    file leaves out) feet, hands, pelvis, hips and shoulders are detected from the kinematic tree,
    soles are measured from the foot geometry (without readable geometry: from the contact frames
    below the foot, a sole frame, the foot's inertia or the leg length), a standing reference pose
    is found and mimic joints are locked — each choice, and where it came from, is passed to
    ``report``.

    Args:
        robot: a shipped robot name (see :func:`shipped_robots`), a ``.urdf`` path, or a settings
        file.
        velocity_scale: factor ``0 < s <= 1`` applied to every velocity limit (after the settings'
            operating limits replaced the URDF's).
        report: receives human-readable notes (what detection chose, what was measured).

    Raises:
        ConfigurationError: ``velocity_scale`` out of range.
        UnknownRobotError: not a shipped name and not a path.
        RobotModelError: the URDF or settings file is missing or invalid, or detection is ambiguous.
        UnknownNameError: the settings name a frame or joint the URDF does not have (the message
            names
            the settings file and line).
    """
    if not (isinstance(velocity_scale, (int, float)) and math.isfinite(velocity_scale)) or not (
        0.0 < velocity_scale <= 1.0
    ):
        raise ConfigurationError(f"velocity scale must be in (0, 1], got {velocity_scale!r}")
    notes: Reporter = report or (lambda _message: None)
    settings = _settings_for(robot)
    check_urdf_tree(settings.urdf)  # pinocchio's URDF parser crashes on a cycle
    cleaned = clean_urdf(settings.urdf)
    for note in cleaned.notes:
        notes(f"robot '{settings.name}': {note}")
    limits = float(velocity_scale)
    continuous = cleaned.continuous if settings.source is None else ()
    # continuous joints locked for detection; those on the chains to the chosen frames then freed
    model = _build_model(settings, cleaned, notes, dict.fromkeys(continuous, 0.0))
    model.with_limits(_operating_limits(model, settings, limits))
    frames, detection = _complete_frames(model, settings, notes if not continuous else _quiet)
    if continuous:
        free = _build_model(settings, cleaned, _quiet)
        spinning = _joints_off_the_body(free, frames, continuous)
        if spinning:
            notes(
                f"robot '{settings.name}': locked the continuous joints off the body chains at "
                f"0: {', '.join(spinning)}"
            )
        model = _build_model(settings, cleaned, _quiet, dict.fromkeys(spinning, 0.0))
        model.with_limits(_operating_limits(model, settings, limits))
        frames, detection = _complete_frames(model, settings, notes)
    own = set(settings.frames) | set(settings.frame_offsets)  # what the settings say stays
    for body, frame in list(frames.items()):
        if sum(f.name == frame for f in model.model.frames) > 1 and body not in own:
            frames[body] = model.add_point_frame(f"retarget_{body}", frame, np.zeros(3))
            notes(f"{body}: {frame} names a link and a joint; the link's frame is '{frames[body]}'")
    for body, rotation in (detection.foot_rotations if detection else {}).items():
        if body not in own:
            level = model.add_point_frame(
                f"retarget_{body}_level", frames[body], np.zeros(3), rotation
            )
            notes(
                f"{body}: no frame on the foot has z up; a level frame '{level}' on {frames[body]}"
            )
            frames[body] = level
    for body, point in (detection.hand_points if detection else {}).items():
        if frames.get(body) == detection.frames[body] and body not in own:  # type: ignore[union-attr]
            frames[body] = model.add_point_frame(f"retarget_{body}", frames[body], point)
    for body, offset in settings.frame_offsets.items():
        if body not in frames:
            raise RobotModelError(
                settings.source or settings.urdf,
                f"[frame_offsets] names '{body}', which has no frame",
            )
        frames[body] = model.add_point_frame(f"retarget_{body}", frames[body], offset)
    soles = _complete_soles(model, settings, frames, notes)
    forward = detection.forward if detection is not None else None
    pose = dict(settings.reference_pose)
    if not pose:  # no [reference_pose]: found (every shipped robot has one)
        found = find_reference_pose(model, frames, forward)
        pose = found.pose
        for note in found.notes:
            notes(f"reference pose: {note}")
        _keep_bent(model, settings, found.knee_ranges, "knees", notes)
        _keep_bent(model, settings, found.elbow_ranges, "elbows", notes)
    try:
        q = joint_configuration(model, pose)
    except UnknownNameError as e:
        raise _in_settings(settings, e.name, e, "reference_pose") from None
    if not pose:
        notes(f"robot '{settings.name}': reference pose = neutral configuration (found natural)")
    reference = place_on_ground(model, q, frames, soles, forward=forward)
    settings = dataclasses.replace(settings, frames=frames, soles=soles)
    loaded = Robot(
        name=settings.name,
        settings=settings,
        model=model,
        urdf_path=settings.urdf,
        frames=frames,
        reference_configuration=reference,
        velocity_scale=float(velocity_scale),
    )
    narrowed = keep_shoulders_on_reference_side(
        model, frames, reference, fixed=set(settings.position_limits)
    )
    for branch in narrowed:
        if settings.source is None:  # reported like every choice made without a settings file
            notes(f"robot '{settings.name}': {branch.note()}")

    return loaded


def body_dimensions(robot: Robot) -> RobotBodyDimensions:
    """The robot's sizes for calibration, by forward kinematics in its reference configuration."""
    return measure_body_dimensions(
        robot.model, robot.reference_configuration, robot.frames, robot.soles
    )
