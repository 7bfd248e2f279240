"""The compiled IK step (retarget.ik.native_step) against the Python step it mirrors, on real clips.

Each compiled step is compared with the Python step solved from the same configuration, targets
and carried solver state; then whole runs with and without it, and with steps declined to Python.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import retarget.pipeline.solve as solve_stage
import retarget.problem as problem_module
from retarget.ik import native_step
from retarget.ik.native_step import NativeStepper, PlainSteps, native_available, native_stepper
from retarget.ik.solver import StepResult
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, format_summary, retarget_motion
from retarget.robot import load_robot

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"

needs_native = pytest.mark.skipif(
    not native_available(), reason="the compiled step (retarget.ik._native) is not built"
)


def test_the_compiled_step_is_built_where_it_is_required() -> None:
    # .ci/run sets RETARGET_REQUIRE_NATIVE: an install that silently fell back to the Python step
    # would pass every other test there at a third of the speed
    if os.environ.get("RETARGET_REQUIRE_NATIVE"):
        assert native_available(), "retarget.ik._native did not build: see the pip install log"


class _Checking(NativeStepper):
    """Runs the Python step beside every compiled one, from the same state, and records both."""

    def __init__(self, stepper: NativeStepper, set_targets: object) -> None:
        super().__init__(stepper._native, stepper._solvers, stepper._names, stepper._keep)
        self.set_targets = set_targets
        self.pairs: list[tuple[StepResult, StepResult, bool]] = []

    def run(self, k0: int, q: np.ndarray, max_steps: int) -> PlainSteps:
        return super().run(k0, q, 0)  # no block of steps: every one through step() below

    def step(self, mode: int, k: int, q: np.ndarray, epsilon: float | None) -> StepResult | None:
        before = self._native.state(mode)
        compiled = super().step(mode, k, q, epsilon)
        if compiled is None:
            return None
        solver = self._solvers[mode]
        solver._try_nominal = bool(before[0])
        solver._velocity_watch = np.asarray(before[1], dtype=bool)
        self.set_targets(k)  # type: ignore[operator]
        python = solver.step(q, epsilon)
        after = self._native.state(mode)
        same_state = bool(after[0]) == solver._try_nominal and np.array_equal(
            np.asarray(after[1], dtype=bool), solver._velocity_watch
        )
        self.pairs.append((compiled, python, same_state))
        return compiled


def _checked_run(monkeypatch: pytest.MonkeyPatch, clip: Path, robot: str, **slice_: int):
    built: dict[str, object] = {}
    build = problem_module.build_problem

    def keep_problem(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        built["problem"] = build(*args, **kwargs)  # type: ignore[arg-type]
        return built["problem"]

    checkers: list[_Checking] = []

    def checking_stepper(*args: object, **kwargs: object) -> NativeStepper | None:
        stepper = native_stepper(*args, **kwargs)  # type: ignore[arg-type]
        assert stepper is not None, "the retargeting solvers must be eligible for the compiled step"
        checkers.append(_Checking(stepper, built["problem"].set_targets))  # type: ignore[attr-defined]
        return checkers[-1]

    monkeypatch.setattr(solve_stage, "build_problem", keep_problem)
    monkeypatch.setattr(solve_stage, "native_stepper", checking_stepper)
    motion = load_motion(clip, **slice_)
    result = retarget_motion(motion, load_robot(robot), RunOptions(robot=robot))
    return result, checkers[0]


@needs_native
@pytest.mark.parametrize(
    ("clip", "robot", "slice_"),
    [
        (WALK, "jvrc1", {"end": 150}),
        # the kick, crouch and lunge of LAFAN1 on H1 (landings, sole constraints, slowed steps)
        (LAFAN, "h1", {"start": 2200, "end": 2500}),
        (LAFAN, "g1", {"start": 3150, "end": 3400}),
    ],
)
def test_every_compiled_step_matches_the_python_step_from_the_same_state(
    monkeypatch: pytest.MonkeyPatch, clip: Path, robot: str, slice_: dict[str, int]
) -> None:
    result, checker = _checked_run(monkeypatch, clip, robot, **slice_)
    # (a step whose level 1 is out of reach has no unique answer: the slices have none)
    assert result.report["level1_fallback_steps"] == 0
    assert len(checker.pairs) >= 0.95 * result.report["steps"]
    for k, (compiled, python, same_state) in enumerate(checker.pairs):
        assert np.abs(compiled.increment - python.increment).max() < 1e-8, k
        assert compiled.midpoint is not None and python.midpoint is not None
        assert np.abs(compiled.midpoint - python.midpoint).max() < 1e-8, k
        assert compiled.step_duration == pytest.approx(python.step_duration, rel=1e-9, abs=1e-12)
        assert compiled.step_duration_qp == pytest.approx(python.step_duration_qp, rel=1e-9)
        assert compiled.fallback == python.fallback, k
        assert compiled.qp_count == python.qp_count, k
        assert same_state, f"step {k}: carried solver state differs"
        assert compiled.errors.keys() == python.errors.keys()
        for name, value in python.errors.items():
            assert compiled.errors[name] == pytest.approx(value, abs=1e-12), (k, name)
    if robot != "jvrc1":
        assert result.report["slowed_steps"], "the slice should include steps a limit slowed"


def _run(
    monkeypatch: pytest.MonkeyPatch,
    *,
    compiled: bool,
    decline_every: int = 0,
    one_by_one: bool = False,
):
    monkeypatch.setenv(native_step.ENV_SWITCH, "1" if compiled else "0")
    if decline_every or one_by_one:
        real_run = NativeStepper.run

        def no_blocks(self, k0, q, max_steps):  # type: ignore[no-untyped-def]
            return real_run(self, k0, q, 0)

        monkeypatch.setattr(NativeStepper, "run", no_blocks)
    if decline_every:
        real = NativeStepper.step

        def sometimes_declined(self, mode, k, q, epsilon):  # type: ignore[no-untyped-def]
            return None if k % decline_every == 0 else real(self, mode, k, q, epsilon)

        monkeypatch.setattr(NativeStepper, "step", sometimes_declined)
    motion = load_motion(WALK, end=200)
    result = retarget_motion(motion, load_robot("jvrc1"), RunOptions(robot="jvrc1"))
    monkeypatch.undo()
    return result


@needs_native
def test_whole_runs_with_and_without_the_compiled_step_agree(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    python = _run(monkeypatch, compiled=False)
    compiled = _run(monkeypatch, compiled=True)
    # steps the compiled step declines run in Python from its state, and hand their state back
    mixed = _run(monkeypatch, compiled=True, decline_every=3)
    assert python.report["compiled_steps"] == 0
    assert compiled.report["compiled_steps"] == compiled.report["steps"]
    assert 0 < mixed.report["compiled_steps"] < mixed.report["steps"]
    for other in (compiled, mixed):
        a, b = python.trajectory, other.trajectory
        assert a.times.shape == b.times.shape
        assert np.abs(a.joint_positions - b.joint_positions).max() < 1e-7
        assert np.abs(a.base_positions - b.base_positions).max() < 1e-7
        assert other.report["time_dilation"] == pytest.approx(python.report["time_dilation"])
        qa, qb = python.report["quality"], other.report["quality"]
        assert qb["position_violations"] == qa["position_violations"] == 0
        assert qb["velocity_violations"] == qa["velocity_violations"] == 0
        assert qb["level1_error_max"] == pytest.approx(qa["level1_error_max"], abs=1e-9)


@needs_native
def test_blocks_of_compiled_steps_give_the_same_run_as_one_step_at_a_time(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # track_path hands runs of plain steps to the compiled loop (NativeStepper.run)
    blocks = _run(monkeypatch, compiled=True)
    single = _run(monkeypatch, compiled=True, one_by_one=True)
    a, b = blocks.trajectory, single.trajectory
    for name in ("times", "base_positions", "base_quaternions", "joint_positions"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert blocks.report["compiled_steps"] == single.report["compiled_steps"]
    qa, qb = blocks.report["quality"]["task_errors"], single.report["quality"]["task_errors"]
    assert qa == qb


def test_the_python_step_runs_when_the_compiled_one_is_switched_off(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(native_step.ENV_SWITCH, "0")
    assert not native_available()
    robot = load_robot("jvrc1")
    result = retarget_motion(load_motion(WALK, end=40), robot, RunOptions(robot="jvrc1"))
    assert result.report["compiled_steps"] == 0
    assert result.report["quality"]["level1_error_max"] < 1e-4
    # the summary tells the user, who would otherwise not know why the run is slow
    assert "frames/s (Python IK step: the compiled one is not built" in format_summary(
        result.report
    )


@needs_native
def test_solvers_of_another_form_are_left_to_python() -> None:
    robot = load_robot("jvrc1")
    motion = load_motion(WALK, end=40)
    # the conventional method (fixed T) is not what the compiled step solves
    result = retarget_motion(motion, robot, RunOptions(robot="jvrc1", method="conventional"))
    assert result.report["compiled_steps"] == 0
