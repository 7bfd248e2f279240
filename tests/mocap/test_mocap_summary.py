"""The text of ``retarget inspect CLIP.bvh``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from retarget.errors import BVHError
from retarget.mocap.summary import describe_clip

DATA = Path(__file__).resolve().parents[2] / "data"


def test_describe_lafan1() -> None:
    text = describe_clip(DATA / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh")
    assert "frames:      3945" in text
    assert "30.00 fps" in text and "131.465 s" in text
    assert "units:       cm" in text and "up-axis:     y (detected)" in text
    assert "convention:  lafan1" in text and "joints:      22:" in text
    left, right = (float(x) for x in re.findall(r"_foot (\d+)% of frames", text))
    assert 50 <= left <= 90 and 50 <= right <= 90


def test_describe_with_overrides() -> None:
    text = describe_clip(DATA / "cmu" / "fairmotion" / "01_01.bvh", units="cmu", up_axis="y")
    assert "units:       cmu (0.056444 m per unit, given)" in text
    assert "up-axis:     y (given)" in text and "convention:  cmu_motionbuilder" in text


def test_describe_bad_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.bvh"
    path.write_text("")
    with pytest.raises(BVHError, match="empty.bvh:1: file is empty"):
        describe_clip(path)
