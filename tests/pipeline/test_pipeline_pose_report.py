"""The run measures its pose fidelity (SPEC §5) and reports it: report section, summary line."""

from __future__ import annotations

import pytest

from retarget.pipeline import RetargetResult
from retarget.quality import PoseMeasure


@pytest.mark.parametrize("robot", ["jvrc1", "g1", "h1"])
def test_pose_section_in_report(walk_results: dict[str, RetargetResult], robot: str) -> None:
    result = walk_results[robot]
    assert isinstance(result.pose, PoseMeasure)
    pose = result.report["pose"]
    # a walk on a humanoid: segments point roughly like the performer's, never all wrong
    assert 0.0 < pose["mean_deg"] < 45.0
    means = [s["mean_deg"] for s in pose["segments"].values()]
    assert min(means) <= pose["mean_deg"] <= max(means)
    assert set(pose["segments"]) >= {
        "left_thigh",
        "right_shin",
        "left_upper_arm",
        "right_forearm",
        "trunk",
    }
    assert 0.0 <= pose["unlike_share"] <= 1.0
    assert pose["samples"] == result.pose.sample_count > 10
    assert f"Pose: {pose['mean_deg']:.1f} deg mean" in result.summary
