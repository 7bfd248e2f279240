"""Mocap in: BVH parsing, forward kinematics, skeleton conventions, normalisation to metres/Z-up."""

from retarget.mocap.motion import ClipBound, Motion, load_motion, parse_clip_bound
from retarget.mocap.summary import describe_clip

__all__ = ["ClipBound", "Motion", "describe_clip", "load_motion", "parse_clip_bound"]
