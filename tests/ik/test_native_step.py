"""The compiled path loop (retarget.ik.native_step.NativeStepper.run: every step, plain, level-1
fallback, retried, split) over the problem's target tables against the same loop over the
targets track_path records from the Python tasks (each step's own pair), on real clips and on a
level 1 out of reach; blocks of steps against one step a call.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from ik_cases import SETTINGS, crouched

import retarget.problem as problem_module
from retarget.ik.model import KinematicModel
from retarget.ik.native_step import NativeStepper, native_stepper
from retarget.ik.solver import PrioritizedIK
from retarget.ik.tasks import FrameTask, PostureTask
from retarget.ik.tracking import PathSolution, track_path
from retarget.mocap.motion import load_motion
from retarget.pipeline import RunOptions, retarget_motion
from retarget.robot import load_robot

ROOT = Path(__file__).resolve().parents[2]
WALK = ROOT / "data" / "bandai_namco" / "dataset-2" / "dataset-2_walk_normal_001.bvh"
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"


def _both_runs(
    monkeypatch: pytest.MonkeyPatch, clip: Path, robot: str, dampers: bool = True, **slice_: int
) -> tuple[PathSolution, PathSolution, dict[str, object]]:
    """The path solution of one retargeting run over the targets ``track_path`` records from the
    Python tasks, then over the problem's own tables (``dampers``: with the robot's
    self-collision dampers)."""
    solutions: list[PathSolution] = []
    reports: list[dict[str, object]] = []
    track = problem_module.track_path

    def keep(*args: object, **kwargs: object) -> PathSolution:
        solutions.append(track(*args, **kwargs))  # type: ignore[arg-type]
        return solutions[-1]

    monkeypatch.setattr(problem_module, "track_path", keep)
    for compiled in (False, True):
        if not compiled:
            monkeypatch.setattr(problem_module, "native_stepper", lambda *args, **kwargs: None)
        else:
            monkeypatch.setattr(problem_module, "native_stepper", native_stepper)
        motion = load_motion(clip, **slice_)
        loaded = load_robot(robot)
        if not dampers:
            loaded = replace(
                loaded, settings=replace(loaded.settings, self_collision_dampers=False)
            )
        result = retarget_motion(motion, loaded, RunOptions(robot=robot))
        reports.append(result.report)
    monkeypatch.undo()
    assert reports[0]["compiled_steps"] == 0
    assert reports[1]["compiled_steps"] == reports[1]["steps"], "every step compiled"
    return solutions[0], solutions[1], reports[1]


@pytest.mark.parametrize(
    ("clip", "robot", "slice_", "split", "dampers"),
    [
        (WALK, "jvrc1", {"end": 150}, False, True),
        # the kick, crouch and lunge of LAFAN1 on H1 (landings, sole constraints, slowed steps,
        # four split touch-downs, the self-collision dampers) and a G1 touch-down split in two
        # (on its path without the dampers)
        (LAFAN, "h1", {"start": 2200, "end": 2500}, True, True),
        (LAFAN, "g1", {"start": 900, "end": 1050}, True, False),
    ],
)
def test_the_compiled_loop_solves_the_path_the_python_step_solves(
    monkeypatch: pytest.MonkeyPatch,
    clip: Path,
    robot: str,
    slice_: dict[str, int],
    split: bool,
    dampers: bool,
) -> None:
    python, compiled, report = _both_runs(monkeypatch, clip, robot, dampers, **slice_)
    assert (python.steps is not None) == split == (compiled.steps is not None)
    if split:
        np.testing.assert_array_equal(python.steps, compiled.steps)
        np.testing.assert_allclose(compiled.min_step_durations, python.min_step_durations)
    assert python.configurations.shape == compiled.configurations.shape
    assert np.abs(python.configurations - compiled.configurations).max() < 1e-7
    assert python.midpoints is not None and compiled.midpoints is not None
    assert np.abs(python.midpoints - compiled.midpoints).max() < 1e-7
    np.testing.assert_allclose(compiled.step_durations, python.step_durations, rtol=1e-7)
    np.testing.assert_array_equal(compiled.fallback, python.fallback)
    np.testing.assert_array_equal(compiled.qp_counts, python.qp_counts)
    assert compiled.task_errors.keys() == python.task_errors.keys()
    for name, errors in python.task_errors.items():
        np.testing.assert_allclose(compiled.task_errors[name], errors, atol=1e-8, err_msg=name)
    if robot != "jvrc1":
        assert report["slowed_steps"], "the slice should include steps a limit slowed"


def _reach_case(
    jvrc1: KinematicModel,
) -> tuple[list[PrioritizedIK], np.ndarray, object, list[tuple[np.ndarray, ...]]]:
    """Two solvers of JVRC-1's feet, the left one's target 2 m aside (level 1 out of reach in the
    first solver, where both feet are hard; the left foot soft in the second)."""
    q0 = crouched(jvrc1)
    jvrc1.update(q0)
    left, right = (FrameTask(n, jvrc1, n, gain=10.0) for n in ("l_ankle", "r_ankle"))
    posture = PostureTask("posture", jvrc1, jvrc1.joint_positions(q0), weight=1e-3)
    far = jvrc1.frame_pose(left.frame_id).homogeneous.copy()
    far[:3, 3] += [0.0, 2.0, 0.0]
    here = jvrc1.frame_pose(right.frame_id).homogeneous.copy()

    def set_targets(k: int) -> None:
        left.set_target(far, far)
        right.set_target(here, here)

    strict = PrioritizedIK(jvrc1, [left, right], [posture], settings=SETTINGS)
    loose = PrioritizedIK(jvrc1, [right], [left, posture], settings=SETTINGS)
    tables = [
        (
            np.repeat(pose[None, :3, 3], 2, axis=0),
            np.repeat(pose[None, :3, :3], 2, axis=0),
            np.zeros((1, 6)),
            [task],
        )
        for pose, task in ((far, left), (here, right))
    ]
    return [strict, loose], q0, set_targets, tables  # type: ignore[return-value]


@pytest.mark.parametrize("retry", [-1, 1])
def test_level1_out_of_reach_falls_back_and_is_retried_in_the_compiled_loop(
    jvrc1: KinematicModel, retry: int
) -> None:
    solvers, q0, set_targets, tables = _reach_case(jvrc1)
    stepper = native_stepper(solvers, tables, [])  # type: ignore[arg-type]
    assert stepper is not None
    modes = np.zeros(1, dtype=np.int64)
    retries = np.full(1, retry, dtype=np.int64)
    python = track_path(solvers, q0, 1, set_targets, step_modes=modes, retry_modes=retries)  # type: ignore[arg-type]
    solvers, q0, set_targets, tables = _reach_case(jvrc1)
    stepper = native_stepper(solvers, tables, [])  # type: ignore[arg-type]
    compiled = track_path(
        solvers,
        q0,
        1,
        set_targets,
        step_modes=modes,
        retry_modes=retries,
        native=stepper,  # type: ignore[arg-type]
    )
    assert stepper is not None and stepper.native_steps == 1
    # alone, level 1 falls back to its slack; retried with the left foot soft, it does not
    assert bool(compiled.fallback[0]) == (retry < 0) == bool(python.fallback[0])
    assert np.abs(compiled.increments - python.increments).max() < 1e-8
    assert np.abs(compiled.configurations - python.configurations).max() < 1e-8
    assert compiled.qp_counts[0] == python.qp_counts[0]
    if retry >= 0:
        assert compiled.task_errors["r_ankle.position"][-1] < 1e-6


def _run(monkeypatch: pytest.MonkeyPatch, *, one_by_one: bool = False):  # type: ignore[no-untyped-def]
    if one_by_one:
        real_run = NativeStepper.run

        def single(self, k0, q, max_steps):  # type: ignore[no-untyped-def]
            return real_run(self, k0, q, 1)

        monkeypatch.setattr(NativeStepper, "run", single)
    motion = load_motion(WALK, end=200)
    result = retarget_motion(motion, load_robot("jvrc1"), RunOptions(robot="jvrc1"))
    monkeypatch.undo()
    return result


def test_blocks_of_compiled_steps_give_the_same_run_as_one_step_at_a_time(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # track_path hands the compiled loop chunks of up to 64 steps (NativeStepper.run)
    blocks = _run(monkeypatch)
    single = _run(monkeypatch, one_by_one=True)
    a, b = blocks.trajectory, single.trajectory
    for name in ("times", "base_positions", "base_quaternions", "joint_positions"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert blocks.report["compiled_steps"] == single.report["compiled_steps"]
    qa, qb = blocks.report["quality"]["task_errors"], single.report["quality"]["task_errors"]
    assert qa == qb


def test_solvers_of_another_form_are_left_to_python() -> None:
    robot = load_robot("jvrc1")
    motion = load_motion(WALK, end=40)
    # the conventional method (fixed T) is not what the compiled step solves
    result = retarget_motion(motion, robot, RunOptions(robot="jvrc1", method="conventional"))
    assert result.report["compiled_steps"] == 0
