"""Session fixtures of the pipeline tests (helpers live in ``pipeline_cases``)."""

from __future__ import annotations

import pytest
from pipeline_cases import WALK, retargeted

from retarget.pipeline import RetargetResult


@pytest.fixture(scope="session")
def walk_results() -> dict[str, RetargetResult]:
    """The Bandai walk (150 frames, 5 s) on each shipped humanoid."""
    return {name: retargeted(WALK, name) for name in ("jvrc1", "g1", "h1")}
