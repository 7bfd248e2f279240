"""Fixtures of the peer-benchmark smoke tests: the benchmark's library, one robot, a short clip."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
if str(BENCHMARKS) not in sys.path:
    sys.path.insert(0, str(BENCHMARKS))

from peers_lib.problem import PeerProblem, start_configuration  # noqa: E402

from retarget.mapping.targets import compute_targets  # noqa: E402
from retarget.mocap.motion import Motion, load_motion  # noqa: E402
from retarget.robot import Robot, body_dimensions, load_robot  # noqa: E402

CLIP = (
    Path(__file__).resolve().parents[2]
    / "data"
    / "bandai_namco"
    / "dataset-1"
    / "dataset-1_walk_normal_001.bvh"
)
#: Frames of the smoke clip (a few: the adapters are checked, not benchmarked).
FRAMES = 24


@pytest.fixture(scope="session", params=["g1", "jvrc1"])
def bench_robot(request: pytest.FixtureRequest) -> Robot:
    """Each benchmark robot, loaded once."""
    return load_robot(request.param)


@pytest.fixture(scope="session")
def bench_motion() -> Motion:
    """The first frames of the Bandai walk."""
    return load_motion(CLIP, start=0, end=FRAMES)


@pytest.fixture(scope="session")
def bench_problem(bench_robot: Robot, bench_motion: Motion) -> PeerProblem:
    """What every peer is handed."""
    targets = compute_targets(bench_motion, body_dimensions(bench_robot))
    return PeerProblem(bench_robot, targets, start_configuration(bench_robot, targets))
