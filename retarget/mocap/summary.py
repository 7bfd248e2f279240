"""Text summary of a clip, for ``retarget inspect CLIP.bvh``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from retarget import body
from retarget.mapping.contacts import detect_foot_contacts
from retarget.mocap.conventions import LEFT_TOE, RIGHT_TOE, SEMANTIC_JOINTS
from retarget.mocap.motion import Motion, load_motion


def foot_contact_fractions(motion: Motion) -> dict[str, float]:
    """Fraction of frames each foot is in contact (default detection settings).

    Args:
        motion: the performer's motion.

    Returns:
        foot body name -> fraction in [0, 1].
    """
    fractions = {}
    for foot, toe in ((body.LEFT_FOOT, LEFT_TOE), (body.RIGHT_FOOT, RIGHT_TOE)):
        contact = detect_foot_contacts(
            [motion.positions(foot), motion.positions(toe)], motion.frame_period
        )
        fractions[foot] = float(np.mean(contact))
    return fractions


def describe_motion(motion: Motion) -> str:
    """Human-readable summary of a loaded motion.

    Args:
        motion: the performer's motion.

    Returns:
        Several lines of text (no trailing newline).
    """
    real_joints = [n for n in motion.joint_names if not n.endswith("_EndSite")]
    hips = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    path = float(np.sum(np.linalg.norm(np.diff(hips[:, :2], axis=0), axis=1)))
    units_note = "detected" if motion.units_detected else "given"
    up_note = "detected" if motion.up_axis_detected else "given"
    contacts = foot_contact_fractions(motion)
    lines = [
        f"clip:        {motion.source}",
        f"frames:      {motion.frame_count} (from frame {motion.start_frame} of "
        f"{motion.file_frame_count})",
        f"rate:        {1.0 / motion.frame_period:.2f} fps "
        f"(frame time {motion.frame_period:.6f} s)",
        f"duration:    {motion.duration:.3f} s",
        f"units:       {motion.units} ({motion.unit_scale:g} m per unit, {units_note})",
        f"up-axis:     {motion.up_axis} ({up_note})",
        f"convention:  {motion.convention}",
        f"joints:      {len(real_joints)}: {', '.join(real_joints)}",
        f"leg length:  {motion.leg_length():.3f} m, arm length {motion.arm_length():.3f} m, "
        f"hip height {float(np.median(hips[:, 2])):.3f} m (median)",
        f"root path:   {path:.2f} m (horizontal)",
        "contacts:    "
        + ", ".join(f"{foot} {100.0 * share:.0f}% of frames" for foot, share in contacts.items()),
        "mapping:     " + ", ".join(f"{s}={motion.body_joints[s]}" for s in SEMANTIC_JOINTS),
    ]
    return "\n".join(lines)


def describe_clip(
    path: Path,
    *,
    units: str | None = None,
    up_axis: str | None = None,
    mapping_file: Path | None = None,
) -> str:
    """Read a clip and summarise it: joints, frames, rate, duration, units, up-axis, convention,
    foot contacts.

    Args:
        path: the BVH file.
        units: override the detected length unit.
        up_axis: override the detected up-axis.
        mapping_file: TOML skeleton mapping.

    Returns:
        The summary text.

    Raises:
        RetargetError: the clip cannot be read (see ``load_motion``).
    """
    motion = load_motion(path, units=units, up_axis=up_axis, mapping_file=mapping_file)
    return describe_motion(motion)
