"""BVH parsing: every shipped clip, format variants, and bad input with file + line in the error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from retarget.errors import BVHError
from retarget.mocap.bvh import parse_bvh, read_bvh

DATA = Path(__file__).resolve().parents[2] / "data"
CLIPS = sorted(DATA.rglob("*.bvh"))
LAFAN1 = DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
BANDAI_RUN = DATA / "bandai_namco" / "dataset-2" / "dataset-2_run_normal_001.bvh"

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Leg
  {
    OFFSET 1 -2 0
    CHANNELS 3 Yrotation Zrotation Xrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 1 2 10 20 30 1 2 3
0 1 2 11 21 31 4 5 6
"""


def test_every_shipped_clip_parses() -> None:
    assert len(CLIPS) == 19  # every clip of ../shared/data/bvh (data/README.md)
    for path in CLIPS:
        clip = read_bvh(path)
        assert clip.frame_count >= 2, path
        assert clip.frame_period > 0.0
        assert np.all(np.isfinite(clip.channel_values))
        assert clip.channel_count == sum(len(j.channels) for j in clip.joints)


def test_shipped_clip_shapes() -> None:
    lafan = read_bvh(LAFAN1)
    assert (lafan.frame_count, lafan.channel_count) == (3945, 69)
    assert lafan.frame_period == pytest.approx(0.033333)
    assert lafan.joints[0].channels == (
        "Xposition",
        "Yposition",
        "Zposition",
        "Zrotation",
        "Yrotation",
        "Xrotation",
    )
    run = read_bvh(BANDAI_RUN)
    assert run.joints[0].name == "joint_Root"
    assert all(len(j.channels) == 6 for j in run.joints if not j.is_end_site)
    assert run.joints[1].channels[3:] == ("Zrotation", "Xrotation", "Yrotation")


def test_small_file_structure() -> None:
    clip = parse_bvh(SMALL, "small.bvh")
    assert clip.joint_names == ("Hips", "Leg", "Leg_EndSite")
    assert [j.parent for j in clip.joints] == [-1, 0, 1]
    assert clip.joints[2].is_end_site and clip.joints[2].channels == ()
    np.testing.assert_allclose(clip.joints[2].offset, [0, -3, 0])
    assert clip.joints[1].first_channel == 6
    np.testing.assert_allclose(clip.channel_values[1], [0, 1, 2, 11, 21, 31, 4, 5, 6])


def test_crlf_tabs_blank_lines_and_wrapped_rows() -> None:
    reference = parse_bvh(SMALL, "small.bvh")
    variant = SMALL.replace("  ", "\t").replace("\n", "\r\n").replace("MOTION", "\r\nMOTION\r\n")
    variant = variant.replace("0 1 2 10 20 30 1 2 3", "0 1 2 10 20 30\r\n1 2 3\r\n\r\n")
    clip = parse_bvh(variant, "variant.bvh")
    assert clip.joint_names == reference.joint_names
    np.testing.assert_array_equal(clip.channel_values, reference.channel_values)


def _error(text: str, tmp_path: Path) -> BVHError:
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    error = info.value
    assert str(error).startswith(str(path))
    assert "\n" not in str(error)
    return error


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", 1, "empty"),
        ("   \n\n", 1, "empty"),
        ("hello world\n", 1, "not a BVH"),
        (SMALL.replace("OFFSET 1 -2 0", "OFFSET 1 x 0"), 8, "OFFSET"),
        (SMALL.replace("Yrotation Zrotation", "Yrotation Wrotation"), 9, "unknown channel"),
        (SMALL.split("MOTION")[0], 15, "MOTION"),
        (SMALL.replace("Frames: 2", "Frames: 3"), 20, "declares 3 frames"),
        (SMALL.replace("Frames: 2", "Frames: 1"), 20, "more data rows"),
        (SMALL.replace("Frames: 2", "Frames: two"), 17, "integer"),
        (SMALL.replace("Frame Time: 0.5", "Frame Time: 0"), 18, "positive"),
        (SMALL.replace("Frame Time: 0.5", "Frame Time: -0.1"), 18, "positive"),
        (SMALL.replace("Frame Time: 0.5", "Frame Time: nan"), 18, "positive"),
        (SMALL.replace("11 21 31", "11 abc 31"), 20, "not a number"),
        (SMALL.replace("11 21 31", "11 nan 31"), 20, "not finite"),
        (SMALL.replace("10 20 30", "10 inf 30"), 19, "not finite"),
        (SMALL[: SMALL.rindex(" 5 6")], 20, "truncated"),
        (SMALL.replace("11 21 31 4 5 6", "11 21 31 4 5 6 7"), 20, "has 10 values"),
    ],
)
def test_bad_input_names_file_and_line(tmp_path: Path, text: str, line: int, words: str) -> None:
    error = _error(text, tmp_path)
    assert error.line == line, str(error)
    assert f"bad.bvh:{line}:" in str(error)
    assert words in str(error)


def test_truncated_real_clip(tmp_path: Path) -> None:
    text = LAFAN1.read_text()
    error = _error(text[: len(text) // 2], tmp_path)
    assert error.line is not None and error.line > 134
    assert "truncated" in str(error)


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(BVHError, match="no such file"):
        read_bvh(tmp_path / "absent.bvh")
    with pytest.raises(BVHError, match="is a directory") as info:
        read_bvh(tmp_path)
    assert str(tmp_path) in str(info.value)
