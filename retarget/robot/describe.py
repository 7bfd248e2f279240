"""Human-readable text about robots, for ``retarget robots`` and ``retarget inspect ROBOT``."""

from __future__ import annotations

from pathlib import Path

from retarget.robot.loading import (
    DEFAULT_ROBOT,
    ROBOTS_DIR,
    body_dimensions,
    load_robot,
    shipped_robots,
)
from retarget.robot.settings import parse_settings


def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(ROBOTS_DIR.parent))
    except ValueError:
        return str(path)


def list_robots() -> str:
    """One line per shipped robot: name, description and URDF (the default is marked)."""
    lines = []
    for name, settings_path in shipped_robots().items():
        settings = parse_settings(settings_path)
        mark = " (default)" if name == DEFAULT_ROBOT else ""
        lines.append(f"{name}{mark}: {settings.description or '-'} [{_relative(settings.urdf)}]")
    if not lines:
        return f"no shipped robots found in {ROBOTS_DIR}"
    lines.append("Any other robot: --robot path/to/robot.urdf (see `retarget inspect PATH`).")
    return "\n".join(lines)


def describe_robot(robot: str | Path) -> str:
    """Joints, limits, chosen frames, soles and sizes of a robot (name or URDF path).

    Raises:
        RetargetError: the robot cannot be loaded (see :func:`retarget.robot.load_robot`).
    """
    notes: list[str] = []
    loaded = load_robot(robot, report=notes.append)
    model, settings = loaded.model, loaded.settings
    dims = body_dimensions(loaded)
    source = _relative(settings.source) if settings.source else "none (frames detected)"
    lines = [
        f"robot {loaded.name}: {settings.description or model.name}",
        f"  URDF: {_relative(loaded.urdf_path)}",
        f"  settings: {source}",
        f"  control period: {settings.control_period:g} s",
        f"  {len(model.joint_names)} actuated joints, free-flyer root "
        f"(nq={model.nq}, nv={model.nv})",
    ]
    if settings.locked_joints:
        locked = ", ".join(f"{k}={v:g}" for k, v in settings.locked_joints.items())
        lines.append(f"  locked joints: {locked}")
    lines += [f"  note: {n}" for n in notes]
    model.update_placements(loaded.reference_configuration)
    lines.append("  frames (position in the reference pose [m]):")
    for body, frame in loaded.frames.items():
        fid = model.frame_id(frame)
        x, y, z = model.frame_pose(fid).translation
        shown = frame
        if body in loaded.settings.frame_offsets:  # a point of another frame: name that frame
            ox, oy, oz = loaded.settings.frame_offsets[body]
            parent = model.model.frames[model.model.frames[fid].parentFrame].name
            shown = f"{parent} + ({ox:g}, {oy:g}, {oz:g})"
        lines.append(f"    {body:15s} {shown:28s} ({x:+.3f}, {y:+.3f}, {z:+.3f})")
    lines.append("  soles (centre in the foot frame, length x width [m]):")
    for foot, sole in loaded.soles.items():
        ox, oy, oz = sole.offset
        lines.append(
            f"    {foot:15s} ({ox:+.4f}, {oy:+.4f}, {oz:+.4f})  "
            f"{sole.length:.4f} x {sole.width:.4f}"
        )
    ankle = ", ".join(f"{k} {v:.4f}" for k, v in dims.ankle_height.items())
    lines += [
        "  sizes [m]: "
        f"leg {dims.leg_length:.3f}, arm {dims.arm_length:.3f}, pelvis height "
        f"{dims.pelvis_height:.3f}, ankle height {ankle}, foot length {dims.foot_length:.3f}",
        "  weights: " + ", ".join(f"{k} {v:g}" for k, v in settings.weights.items()),
        "  joints: name, lower, upper [rad], velocity [rad/s], reference [rad]",
    ]
    reference = model.joint_positions(loaded.reference_configuration)
    limits = model.limits
    for i, name in enumerate(model.joint_names):
        lines.append(
            f"    {name:28s} {limits.lower[i]:+8.3f} {limits.upper[i]:+8.3f} "
            f"{limits.velocity[i]:7.2f} {reference[i]:+7.3f}"
        )
    return "\n".join(lines)
