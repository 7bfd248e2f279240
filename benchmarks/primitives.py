"""The floor under one IK step: what its numerical kernels cost on their own, one core.

    python benchmarks/primitives.py

Times the calls one `retarget run` step is made of on the real JVRC-1 model (pinocchio's kinematics
and Jacobians, an SO(3) log, one daqp solve of a QP captured from the LAFAN1 run, through the
compiled step's QP backend hook, so that run's step times include the Python wrapper) and prints
them with the step's measured mean. Appends the table to ``benchmarks/results/primitives.md``.
"""

from __future__ import annotations

import os
import platform
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LAFAN = ROOT / "data" / "lafan1" / "lafan1_clip_3945f__bvhtools_test2.bvh"
RESULTS = Path(__file__).resolve().parent / "results" / "primitives.md"


def _per_call(statement: str, namespace: dict[str, object], number: int = 20000) -> float:
    """Best of 3 repeats, per call [µs]."""
    return min(timeit.repeat(statement, number=number, repeat=3, globals=namespace)) / number * 1e6


def main() -> None:
    """Measure, print and append to the results file."""
    import daqp
    import pinocchio as pin

    import retarget.ik.native_step as native_step
    import retarget.ik.qp as qp
    from retarget.mocap.motion import load_motion
    from retarget.pipeline import RunOptions, retarget_motion
    from retarget.robot import load_robot

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    robot = load_robot("jvrc1")
    kinematics = robot.model
    model, data = kinematics.model, kinematics.data
    q = robot.reference_configuration
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = kinematics.frame_id(robot.frames["left_foot"])
    rotation = data.oMf[frame].rotation.copy()
    # the QPs of 600 LAFAN1 frames, as the run builds them
    captured: list[qp.QPProblem] = []
    use_backend = native_step._use_backend

    def capturing(native: object, name: str) -> None:
        """The compiled step's QPs through retarget.ik.qp (daqp), kept."""

        def solve(*arrays: np.ndarray) -> np.ndarray | None:
            problem = qp.QPProblem(*(np.array(a) for a in arrays))
            captured.append(problem)
            sol = qp.solve(problem, "daqp")
            return sol.x if sol.found else None

        native.set_qp_backend(solve)  # type: ignore[attr-defined]

    native_step._use_backend = capturing  # type: ignore[assignment]
    try:
        start = time.perf_counter()
        result = retarget_motion(load_motion(LAFAN, end=600), robot, RunOptions(robot="jvrc1"))
        run_seconds = time.perf_counter() - start
    finally:
        native_step._use_backend = use_backend  # type: ignore[assignment]
    steps = result.report["steps"]
    step_us = result.report["timings_s"]["solve"] / max(steps, 1) * 1e6
    setup = solve = 0.0
    for problem in captured:
        n = problem.size
        upper = np.concatenate([problem.x_upper, problem.row_upper]).clip(-1e30, 1e30)
        lower = np.concatenate([problem.x_lower, problem.row_lower]).clip(-1e30, 1e30)
        sense = np.zeros(upper.size, dtype=np.intc)
        sense[n:][problem.row_lower == problem.row_upper] = 5
        _, _, _, info = daqp.solve(problem.H, problem.f, problem.C, upper, lower, sense)
        setup += info["setup_time"]
        solve += info["solve_time"]
    count = max(len(captured), 1)
    t0 = time.perf_counter()
    for problem in captured:
        qp.solve(problem, "daqp")
    wrapped = (time.perf_counter() - t0) / count * 1e6
    namespace = {
        "pin": pin,
        "model": model,
        "data": data,
        "q": q,
        "frame": frame,
        "R": rotation,
        "LWA": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        "np": np,
    }
    rows = [
        (
            "FK + joint Jacobians + frame placements",
            _per_call(
                "pin.computeJointJacobians(model, data, q); pin.updateFramePlacements(model, data)",
                namespace,
            ),
        ),
        (
            "one frame Jacobian (LOCAL_WORLD_ALIGNED)",
            _per_call("pin.getFrameJacobian(model, data, frame, LWA)", namespace),
        ),
        ("one frame placement (oMf[i])", _per_call("data.oMf[frame]", namespace)),
        ("SO(3) log of R_d Rᵀ", _per_call("pin.log3(R @ R.T)", namespace)),
        (
            "q ⊕ Δq (pin.integrate)",
            _per_call("pin.integrate(model, q, np.zeros(model.nv))", namespace),
        ),
    ]
    lines = [
        f"## JVRC-1, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        f"Command: `python benchmarks/primitives.py`; {platform.machine()}, Python "
        f"{platform.python_version()}, pinned to one core. nv = {model.nv}.",
        "",
        "| call | µs |",
        "|---|---|",
        *[f"| {name} | {value:.2f} |" for name, value in rows],
        f"| daqp, C set-up (of {count} QPs from LAFAN1 frames 0-600, n ≈ "
        f"{np.mean([p.size for p in captured]):.0f}, m ≈ "
        f"{np.mean([p.C.shape[0] for p in captured]):.0f}) | {setup / count * 1e6:.1f} |",
        f"| daqp, C solve | {solve / count * 1e6:.1f} |",
        f"| daqp through `retarget.ik.qp.solve` (Python wrapper included) | {wrapped:.1f} |",
        f"| **one IK step of that run, mean** ({steps} steps, {run_seconds:.1f} s run) "
        f"| **{step_us:.0f}** |",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with RESULTS.open("a", encoding="utf-8") as f:
        f.write(text + "\n")


if __name__ == "__main__":
    main()
