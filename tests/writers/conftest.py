"""Fixtures of the writer tests: trajectories of the real shipped robots (writers_trajectories)."""

from __future__ import annotations

import pytest
from writers_trajectories import make_targets, make_trajectory

from retarget.body import BodyTargets
from retarget.trajectory import Trajectory


@pytest.fixture(scope="session")
def jvrc1_trajectory() -> Trajectory:
    return make_trajectory("jvrc1")


@pytest.fixture(scope="session")
def jvrc1_targets(jvrc1_trajectory: Trajectory) -> BodyTargets:
    return make_targets("jvrc1", jvrc1_trajectory)
