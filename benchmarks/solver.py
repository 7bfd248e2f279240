"""Time per solver step, per method and QP backend, on the planar arm and on JVRC-1.

    python benchmarks/solver.py            # writes benchmarks/results/solver.md

Humanoid problem: JVRC-1 with a free-flyer root (32 actuated joints, fingers locked), level 1 = both
feet (6-D), level 2 = pelvis (6-D) + both hands (3-D) + posture; the right hand follows a 0.94 m/s
circle, velocity limits derated to 20 %. Planar problem: the paper's Scenario 1 arm (planar4), end
effector on a straight segment, joint 3 on a vertical line. Each figure is the median over the steps of
the wall time of ``PrioritizedIK.step`` (everything in Python included), best of 3 runs.
"""

from __future__ import annotations

import platform
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from retarget.ik import qp
from retarget.ik.model import JointLimits, KinematicModel
from retarget.ik.solver import METHODS, PrioritizedIK, SolverSettings
from retarget.ik.tasks import FrameTask, PositionTask, PostureTask
from retarget.paths import robots_dir

RESULTS = Path(__file__).resolve().parent / "results" / "solver.md"
FRAME_PERIOD = 1 / 30


def humanoid_problem():
    """(ik factory, q0, set_targets, steps) for JVRC-1."""
    fingers = [
        f"{s}_{f}"
        for s in "LR"
        for f in ("UINDEX", "LINDEX", "ULITTLE", "LLITTLE", "UTHUMB", "LTHUMB")
    ]
    model = KinematicModel.from_urdf(
        robots_dir() / "jvrc1" / "jvrc_description" / "urdf" / "jvrc1.urdf",
        locked_joints={n: 0.0 for n in fingers},
    )
    lim = model.limits
    model.with_limits(JointLimits(lim.lower, lim.upper, lim.velocity * 0.2))
    q0 = model.neutral_configuration()
    for name, value in (
        ("R_KNEE", 0.6),
        ("L_KNEE", 0.6),
        ("R_HIP_P", -0.3),
        ("L_HIP_P", -0.3),
        ("R_ANKLE_P", -0.3),
        ("L_ANKLE_P", -0.3),
    ):
        q0[model.joint_q_index[model.joint_index(name)]] = value
    q0[2] = 1.0
    model.update(q0)
    feet = [FrameTask(n, model, n) for n in ("l_ankle", "r_ankle")]
    pelvis = FrameTask("pelvis", model, "PELVIS_S")
    hands = [PositionTask(n, model, n) for n in ("l_wrist", "r_wrist")]
    posture = PostureTask("posture", model, model.joint_positions(q0), weight=1e-5)
    fixed = {t.name: model.frame_pose(t.frame_id).homogeneous.copy() for t in feet + [pelvis]}
    left = model.frame_pose(hands[0].frame_id).translation.copy()
    start = model.frame_pose(hands[1].frame_id).translation.copy()
    angles = np.linspace(0.0, 8 * np.pi, 121)
    path = start + 0.15 * np.stack([0 * angles, np.cos(angles) - 1, np.sin(angles)], axis=1)

    def set_targets(k: int) -> None:
        for t in feet + [pelvis]:
            t.set_target(fixed[t.name], fixed[t.name])
        hands[0].set_target(left, left)
        hands[1].set_target(path[k], path[k + 1])

    def make(settings: SolverSettings) -> PrioritizedIK:
        return PrioritizedIK(model, feet, [pelvis, *hands, posture], settings=settings)

    return make, q0, set_targets, len(path) - 1


def planar_problem():
    """(ik factory, q0, set_targets, steps) for the planar 4-DoF arm."""
    model = KinematicModel.from_urdf(robots_dir() / "planar4" / "planar4.urdf", floating_base=False)
    q0 = np.array([1.2, -0.8, -0.7, -0.6])
    model.update(q0)
    tip = PositionTask("end_effector", model, "end_effector", mask=(True, True, False))
    joint3 = PositionTask("joint3", model, "joint3", mask=(True, False, False))
    start = model.frame_pose(tip.frame_id).translation.copy()
    j3 = model.frame_pose(joint3.frame_id).translation.copy()
    path = start + np.linspace(0, 1, 201)[:, None] * np.array([-0.3, 0.5, 0.0])

    def set_targets(k: int) -> None:
        tip.set_target(path[k], path[k + 1])
        joint3.set_target(j3, j3)

    def make(settings: SolverSettings) -> PrioritizedIK:
        return PrioritizedIK(model, [tip], [joint3], settings=settings)

    return make, q0, set_targets, len(path) - 1


def time_steps(make, q0, set_targets, steps: int, settings: SolverSettings) -> float:
    """Median wall time of one step [s], best of 3 passes."""
    best = []
    for _ in range(3):
        ik = make(settings)
        q = q0.copy()
        times = []
        for k in range(steps):
            set_targets(k)
            t0 = time.perf_counter()
            res = ik.step(q)
            times.append(time.perf_counter() - t0)
            q = ik.model.integrate(q, res.increment)
        best.append(statistics.median(times))
    return min(best)


def main() -> None:
    """Run every method x backend on both problems and write the table."""
    backends = qp.available_qp_solvers()
    rows = []
    for label, factory in (
        ("planar4 (4 DoF)", planar_problem),
        ("JVRC-1 (free-flyer, 38 DoF)", humanoid_problem),
    ):
        make, q0, set_targets, steps = factory()
        for method in METHODS:
            for backend in backends if method != "pseudoinverse" else ["(none)"]:
                settings = SolverSettings(
                    method=method,  # type: ignore[arg-type]
                    qp_solver=backend if backend != "(none)" else "daqp",
                    min_step_duration=FRAME_PERIOD,
                    fixed_step_duration=FRAME_PERIOD,
                )
                if method == "decoupled":
                    for corrective in (True, False):
                        s = replace(settings, corrective_solve=corrective)
                        t = time_steps(make, q0, set_targets, steps, s)
                        name = "decoupled" + ("" if corrective else " (no corrective)")
                        rows.append((label, name, backend, t))
                else:
                    rows.append(
                        (label, method, backend, time_steps(make, q0, set_targets, steps, settings))
                    )
    lines = [
        "# Solver step time",
        "",
        f"Command: `python benchmarks/solver.py` — {time.strftime('%Y-%m-%d')}, "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"one process (the machine has 2 cores; other work may have been running).",
        "",
        "| problem | method | QP backend | median step [ms] |",
        "|---|---|---|---|",
    ]
    lines += [f"| {p} | {m} | {b} | {t * 1e3:.3f} |" for p, m, b, t in rows]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
