"""Fixtures of the paper-scenario tests: every scenario solved once per session."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from retarget.paper import CaseResult, PaperSetup, scenario1, scenario2, scenario3, scenario4


@pytest.fixture(scope="session")
def setup() -> PaperSetup:
    return PaperSetup()


@pytest.fixture(scope="session")
def scenario1_cases(setup: PaperSetup) -> dict[str, CaseResult]:
    return scenario1(setup)


@pytest.fixture(scope="session")
def scenario2_cases(setup: PaperSetup) -> dict[str, CaseResult]:
    return scenario2(setup)


@pytest.fixture(scope="session")
def scenario3_cases(setup: PaperSetup) -> dict[str, CaseResult]:
    return scenario3(setup)


@pytest.fixture(scope="session")
def scenario4_case(setup: PaperSetup) -> CaseResult:
    return scenario4(setup)


@pytest.fixture(scope="session")
def paper_output(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """``run_scenarios`` into a fresh directory: (directory, returned figures)."""
    from retarget.paper import run_scenarios

    directory = tmp_path_factory.mktemp("paper") / "out"
    lines: list[str] = []
    figures = run_scenarios(directory, report=lines.append)
    assert lines, "run_scenarios reported nothing"
    return directory, figures
