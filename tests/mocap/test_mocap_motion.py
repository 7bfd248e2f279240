"""load_motion on the real clips: units, up-axis, hip height, root path, clip selection."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from retarget import body
from retarget.errors import ConfigurationError
from retarget.mocap.motion import ClipBound, Motion, load_motion, parse_clip_bound

DATA = Path(__file__).resolve().parents[2] / "data"
CLIPS = sorted(DATA.rglob("*.bvh"))
LAFAN1 = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
CMU = DATA / "cmu" / "bvh11_3dsmax_friendly" / "131_01.bvh"
CMU_METRES = DATA / "cmu" / "bvh11_3dsmax_friendly" / "scaled_131_01.bvh"

EXPECTED_UNITS = {
    "lafan1": "cm",
    "bandai_namco": "cm",
    "geno": "cm",
    "131_01.bvh": "cmu",
    "01_01.bvh": "cmu",
    "scaled_131_01.bvh": "m",
}


@cache
def motion_of(path: Path) -> Motion:
    return load_motion(path)


def _expected_units(path: Path) -> str:
    return EXPECTED_UNITS.get(path.name) or EXPECTED_UNITS[path.relative_to(DATA).parts[0]]


def _standing_hip_height(motion: Motion) -> float:
    hips = 0.5 * (motion.positions(body.LEFT_HIP) + motion.positions(body.RIGHT_HIP))
    return float(np.median(hips[:, 2]))


@pytest.mark.parametrize("path", CLIPS, ids=lambda p: p.name)
def test_units_and_up_axis_detected(path: Path) -> None:
    motion = motion_of(path)
    assert motion.units == _expected_units(path)
    assert motion.up_axis == "y"
    assert 0.7 <= _standing_hip_height(motion) <= 1.0
    assert motion.world_positions.shape == (motion.frame_count, len(motion.joint_names), 3)
    # the head is above the hips, the hips above the feet: Z is up
    head = motion.positions(body.HEAD)[:, 2]
    assert (
        np.median(head)
        > _standing_hip_height(motion)
        > np.median(motion.positions("left_foot")[:, 2])
    )


def test_metres_and_cmu_units_give_the_same_motion() -> None:
    in_units, in_metres = motion_of(CMU), motion_of(CMU_METRES)
    count = min(in_units.frame_count, in_metres.frame_count)
    difference = np.abs(in_units.world_positions[:count] - in_metres.world_positions[:count])
    assert in_units.unit_scale == pytest.approx(0.056444)
    assert float(np.median(difference)) < 0.01  # the scaled file was re-exported, not bit-equal


def test_lafan1_root_path_length() -> None:
    motion = motion_of(LAFAN1)
    root = motion.world_positions[:, 0, :2]
    path_length = float(np.sum(np.linalg.norm(np.diff(root, axis=0), axis=1)))
    assert 66.0 < path_length < 70.0
    assert motion.frame_count == 3945 and motion.duration == pytest.approx(131.47, abs=0.01)


def test_lafan1_forward_is_x_left_is_y() -> None:
    motion = motion_of(LAFAN1)
    left = motion.positions(body.LEFT_HIP) - motion.positions(body.RIGHT_HIP)
    toes = motion.positions("left_toe") - motion.positions(body.LEFT_FOOT)
    # right-handed: forward (toe direction) x left = up, on average over the clip
    up = np.cross(toes, left)[:, 2]
    assert np.mean(up > 0) > 0.95


def test_overrides(tmp_path: Path) -> None:
    given = load_motion(CMU, units="m")
    assert given.units == "m" and not given.units_detected
    assert _standing_hip_height(given) == pytest.approx(
        _standing_hip_height(motion_of(CMU)) / 0.056444
    )
    with pytest.raises(ConfigurationError, match="unknown units"):
        load_motion(CMU, units="furlong")
    with pytest.raises(ConfigurationError, match="up-axis"):
        load_motion(CMU, up_axis="w")


def test_z_up_file_is_detected(tmp_path: Path) -> None:
    """A derived file: the LAFAN1 skeleton under a new root turned 90 deg about X (Y up -> Z up)."""
    text = LAFAN1.read_text().replace("\r\n", "\n")
    hierarchy, motion_block = text.split("MOTION\n")
    hierarchy = (
        hierarchy.replace(
            "HIERARCHY\nROOT Hips",
            "HIERARCHY\nROOT World\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nJOINT Hips",
            1,
        )
        + "}\n"
    )
    lines = motion_block.split("\n")
    rows = [line for line in lines[2:301] if line.strip()]
    derived = tmp_path / "z_up.bvh"
    derived.write_text(
        hierarchy
        + "MOTION\nFrames: 299\n"
        + lines[1]
        + "\n"
        + "\n".join("90 " + r for r in rows)
        + "\n"
    )
    turned = load_motion(derived)
    original = load_motion(LAFAN1, end=299)
    assert turned.up_axis == "z" and turned.convention == "lafan1"
    hips_turned = turned.world_positions[:, turned.joint_index("Hips")]
    hips = original.world_positions[:, original.joint_index("Hips")]
    # Y-up file: ours = (z, x, y) of the file; Z-up file (y_file -> z_file): ours = file axes
    # Rx(90): (x, y, z) -> (x, -z, y); so ours_turned = (x, -z, y) of the original file
    np.testing.assert_allclose(hips_turned[:, 2], hips[:, 2], atol=1e-9)
    np.testing.assert_allclose(hips_turned[:, 0], hips[:, 1], atol=1e-9)
    np.testing.assert_allclose(hips_turned[:, 1], -hips[:, 0], atol=1e-9)


def test_parse_clip_bound() -> None:
    assert parse_clip_bound("120") == ClipBound(120, "frame")
    assert parse_clip_bound("4.5s") == ClipBound(4.5, "s")
    assert parse_clip_bound(" 3s ") == ClipBound(3.0, "s")
    for bad in ("-3", "4.5", "abc", "1e", ""):
        with pytest.raises(ConfigurationError):
            parse_clip_bound(bad)


def test_start_end_select_frames() -> None:
    full = motion_of(LAFAN1)
    part = load_motion(LAFAN1, start=parse_clip_bound("100"), end=parse_clip_bound("10s"))
    assert part.start_frame == 100
    assert part.frame_count == 300 - 100
    np.testing.assert_allclose(part.world_positions, full.world_positions[100:300])
    seconds = load_motion(LAFAN1, start=ClipBound(1.0, "s"), end=120)
    assert (seconds.start_frame, seconds.frame_count) == (30, 90)
    with pytest.raises(ConfigurationError, match="past the clip"):
        load_motion(LAFAN1, start=5000)
    with pytest.raises(ConfigurationError, match="at least 2"):
        load_motion(LAFAN1, start=10, end=11)


def test_a_leading_calibration_pose_is_skipped() -> None:
    """CMU 01_01 starts with a T-pose the performer leaves at 85 m/s: not motion to follow."""
    from retarget.mocap.motion import MAX_JOINT_SPEED

    cmu = Path(__file__).resolve().parents[2] / "data" / "cmu" / "fairmotion" / "01_01.bvh"
    motion = load_motion(cmu)
    assert motion.leading_poses_skipped == 1
    assert motion.start_frame == 1
    assert motion.frame_count == motion.file_frame_count - 1
    jump = np.linalg.norm(motion.world_positions[1] - motion.world_positions[0], axis=1).max()
    assert jump < MAX_JOINT_SPEED * motion.frame_period
    # an explicit start keeps what the user asked for
    kept = load_motion(cmu, start=0, end=10)
    assert kept.leading_poses_skipped == 0 and kept.start_frame == 0
    walk = Path(__file__).resolve().parents[2] / "data" / "bandai_namco" / "dataset-2"
    assert load_motion(walk / "dataset-2_walk_normal_001.bvh").leading_poses_skipped == 0
