"""Property-based tests of the BVH reader and of BVH -> world poses (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from robustness_catalogue import RUN_CLIP, source_text
from robustness_generated import (
    ROTATION_ORDERS,
    GeneratedClip,
    GeneratedJoint,
    TextStyle,
    angles,
    bvh_text,
    generated_clips,
    reference_world_poses,
    text_styles,
)
from scipy.spatial.transform import Rotation

from retarget.mocap.bvh import END_SITE_SUFFIX, parse_bvh, read_bvh
from retarget.mocap.motion import load_motion
from retarget.mocap.normalize import axis_change
from retarget.mocap.skeleton import forward_kinematics

FAST = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(clip=generated_clips(), style=text_styles)
def test_generated_clip_round_trips(clip: GeneratedClip, style: TextStyle) -> None:
    parsed = parse_bvh(bvh_text(clip, style), "generated.bvh")
    assert len(parsed.joints) == len(clip.joints)
    column = 0
    for read, written in zip(parsed.joints, clip.joints, strict=True):
        name = written.name if not written.end_site else None
        if name is not None:
            assert read.name == name
        else:
            assert read.name == parsed.joints[read.parent].name + END_SITE_SUFFIX
        assert read.parent == written.parent
        assert read.is_end_site == written.end_site
        assert read.channels == written.channels
        assert read.first_channel == column
        np.testing.assert_array_equal(read.offset, written.offset)
        column += len(written.channels)
    assert parsed.frame_period == clip.frame_period
    np.testing.assert_array_equal(parsed.channel_values, clip.values)


@FAST
@given(clip=generated_clips(max_joints=8, max_frames=4))
def test_forward_kinematics_matches_scipy_composition(clip: GeneratedClip) -> None:
    poses = forward_kinematics(parse_bvh(bvh_text(clip), "generated.bvh"))
    positions, rotations = reference_world_poses(clip)
    np.testing.assert_allclose(poses.rotations, rotations, atol=1e-9)
    scale = max(1.0, float(np.abs(positions).max()))
    np.testing.assert_allclose(poses.positions, positions, atol=1e-9 * scale)


@pytest.mark.parametrize("order", ROTATION_ORDERS)
@settings(max_examples=60, deadline=None)
@given(
    rotations=arrays(np.float64, (5, 3), elements=angles),
    translation=arrays(np.float64, (3,), elements=st.floats(-500, 500)),
)
def test_every_channel_order_matches_intrinsic_euler(
    order: str, rotations: np.ndarray, translation: np.ndarray
) -> None:
    # root with positions + rotations in `order`, then a rotating child and its End Site
    channels = ("Xposition", "Yposition", "Zposition", *(f"{a}rotation" for a in order))
    joints = (
        GeneratedJoint("Root", -1, (0.0, 0.0, 0.0), channels),
        GeneratedJoint("Child", 0, (1.0, 2.0, 3.0), tuple(f"{a}rotation" for a in order)),
        GeneratedJoint("Child_EndSite", 1, (0.0, 4.0, 0.0), (), end_site=True),
    )
    values = np.hstack([np.tile(translation, (5, 1)), rotations, rotations[::-1]])
    clip = GeneratedClip(joints, 0.01, values)
    poses = forward_kinematics(parse_bvh(bvh_text(clip), "order.bvh"))
    root = Rotation.from_euler(order, rotations, degrees=True)
    child = root * Rotation.from_euler(order, rotations[::-1], degrees=True)
    np.testing.assert_allclose(poses.rotations[:, 0], root.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(poses.rotations[:, 1], child.as_matrix(), atol=1e-12)
    end = translation + root.apply([1.0, 2.0, 3.0]) + child.apply([0.0, 4.0, 0.0])
    np.testing.assert_allclose(poses.positions[:, 2], end, atol=1e-9)


@pytest.fixture(scope="module")
def real_clip_text() -> str:
    return source_text(RUN_CLIP)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_world_poses_of_the_real_skeleton_with_random_motion(
    real_clip_text: str, tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    """The real Bandai Namco skeleton, random angles: load_motion = A @ (scipy FK) in metres."""
    head, _, _ = real_clip_text.partition("MOTION")
    reference = read_bvh(RUN_CLIP)
    width = reference.channel_count
    frames = data.draw(st.integers(2, 4))
    values = data.draw(arrays(np.float64, (frames, width), elements=angles))
    # keep the real positions (so the body stays a body), randomise every rotation
    rotation_columns = [
        j.first_channel + k
        for j in reference.joints
        for k, c in enumerate(j.channels)
        if c.endswith("rotation")
    ]
    mixed = np.tile(reference.channel_values[0], (frames, 1))
    mixed[:, rotation_columns] = values[:, rotation_columns]
    rows = "\n".join(" ".join(repr(float(v)) for v in row) for row in mixed)
    path = tmp_path_factory.mktemp("random") / "random.bvh"
    path.write_text(f"{head}MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n{rows}\n")
    motion = load_motion(path, units="cm", up_axis="y", start=0)  # random, not human: keep frame 0
    generated = GeneratedClip(
        tuple(
            GeneratedJoint(j.name, j.parent, tuple(j.offset), j.channels, j.is_end_site)
            for j in reference.joints
        ),
        0.0333333,
        mixed,
    )
    positions, rotations = reference_world_poses(generated)
    change = axis_change("y")
    np.testing.assert_allclose(motion.world_rotations, change @ rotations, atol=1e-9)
    np.testing.assert_allclose(motion.world_positions, positions @ change.T * 0.01, atol=1e-9)
