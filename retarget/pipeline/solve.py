"""Stages 2 and 3: ``BodyTargets`` -> ``RetargetingProblem`` -> ``PathSolution``.

The problem holds the robot's tasks per foot-contact mode and loads each step's targets; the
solve settles the robot on frame 0's targets, then tracks the path step by step with the
prioritized IK (``retarget.ik``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from retarget.body import PELVIS, BodyTargets
from retarget.capsules import leg_joints, leg_pair, parted_correction, self_collision_dampers
from retarget.ik.integration import matrix_to_quaternion, quaternion_to_matrix, so3_exp
from retarget.ik.model import KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import FrameTask, SegmentDirectionTask
from retarget.ik.tracking import PathSolution
from retarget.mocap.motion import Motion
from retarget.pipeline.options import RunOptions
from retarget.problem import (
    LIFT_OFF_PEEL,
    RetargetingProblem,
    build_problem,
    mode_solvers,
    rotation_log_batch,
    solve_path,
)
from retarget.quality.segments import LIMB_SEGMENTS, SIDES, robot_points
from retarget.robot import Robot

FloatArray = npt.NDArray[np.float64]

#: Trust region of one IK step [rad] (see SolverSettings.max_joint_step).
MAX_JOINT_STEP = 0.25
#: A step whose corrected midpoint bends further than this from the straight step [rad or m] is
#: solved again as sub-steps (``retarget.ik.tracking.track_path``). Measured on H1 LAFAN1: a
#: touch-down step whose landing foot arrives 0.2 rad off its lock needs a correction of up to
#: 0.86 rad, its midpoint bends 0.52 rad, and the quadratic output rows through it left the standing
#: foot 14.7 mm below the floor (SPEC §5 penetration; 0.91 mm split). The steps of an ordinary
#: motion bend by less than 0.01; on LAFAN1 43 of 8131 steps bend more than 0.05 on H1, 0 of 7113
#: on JVRC-1, 4 of 6218 on G1. With 0.02 (91, 9, 12 steps) one G1 step of CMU 131_01 was split
#: (bend 0.028), the run took another course from there (hands 12 -> 17 mm mean), every bar met.
SPLIT_BEND = 0.05
#: Q on the joints: damping that keeps arms near singularities from large motions for tiny gains.
JOINT_REGULARIZATION = 1e-2
#: IK steps that bring the robot from its reference pose to the first frame's targets (not output).
SETTLE_STEPS = 30
#: Newton iterations that then converge on the first frame's targets.
SETTLE_ITERATIONS = 20


@dataclass(frozen=True)
class SolvedPath:
    """What the solve produced.

    Attributes:
        solvers: the IK solver of each foot-contact mode (``problem.modes`` order).
        solution: per solved step, configurations, durations, errors, fallbacks.
        compiled_steps: how many steps the compiled step solved (the others ran in Python).
        started: ``time.perf_counter()`` when the settling began [s].
    """

    solvers: list[PrioritizedIK]
    solution: PathSolution
    compiled_steps: int
    started: float

    def task_levels(self) -> dict[str, int]:
        """Task error name -> priority level (1: hard, 2: soft), over every mode."""
        return {n: lvl for solver in self.solvers for n, lvl in solver.task_levels().items()}

    def step_frames(self, problem: RetargetingProblem) -> npt.NDArray[np.int64]:
        """Per solved step, the source frame it moves towards (a split step: several, one frame)."""
        steps = self.solution.steps
        return problem.step_frames if steps is None else problem.step_frames[steps]

    def step_min_durations(self, problem: RetargetingProblem) -> FloatArray:
        """Per solved step, its ``ε`` [s]."""
        if self.solution.min_step_durations is None:
            return problem.step_min_durations
        return self.solution.min_step_durations


#: The floating base is bounded like a joint: its linear speed within
#: ``ROOT_SPEED_FACTOR`` x the performer's fastest hip speed scaled by the leg scale
#: + ``ROOT_SPEED_MARGIN``, its angular speed within ``ROOT_SPEED_FACTOR`` x the pelvis target's
#: fastest turn + ``ROOT_TURN_MARGIN``; each tangent coordinate is bounded (a box), so the linear
#: bound per coordinate is the speed over sqrt(3) and ``ROOT_BOUND_SHARE`` of it (the output rows
#: between step ends follow a quadratic through the corrected midpoint and pass faster than the
#: step's mean: on LAFAN1 -> G1 the steps stay within 2.0 m/s, the rows reach 3.55 m/s where a
#: midpoint bends 18 mm). Without it the root reached 8x the performer's scaled hip speed on
#: LAFAN1 -> G1 where the pelvis task gave way and recovered. LAFAN1 root speed / bar (2x + 0.2
#: m/s), share 0.9: JVRC-1 3.99 / 3.79, G1 3.61 / 3.15; 0.6: 3.21 / 3.79, 3.55 / 3.15 (G1 time
#: dilation 1.025 -> 1.056, pose unchanged).
ROOT_SPEED_FACTOR = 2.0
ROOT_SPEED_MARGIN = 0.2  # [m/s]
ROOT_TURN_MARGIN = 1.0  # [rad/s]
ROOT_BOUND_SHARE = 0.6


def root_velocity_bounds(motion: Motion, targets: BodyTargets) -> tuple[float, float] | None:
    """(linear [m/s], angular [rad/s]) bound of each free-flyer tangent coordinate for a clip,
    from the performer's fastest hip speed scaled by the leg scale and the pelvis target's fastest
    turn (the constants above); None: no pelvis target or fewer than 2 frames."""
    if PELVIS not in targets.rotations or targets.frame_count < 2 or motion.frame_count < 2:
        return None
    hips = motion.positions(PELVIS)
    speed = targets.leg_scale * float(
        (np.linalg.norm(np.diff(hips, axis=0), axis=1) / np.diff(motion.times)).max()
    )
    rotations = np.asarray(targets.rotations[PELVIS], dtype=float)
    turn = float(
        np.linalg.norm(
            rotation_log_batch(rotations[1:] @ np.transpose(rotations[:-1], (0, 2, 1))), axis=1
        ).max()
        / targets.frame_period
    )
    linear = ROOT_BOUND_SHARE * (ROOT_SPEED_FACTOR * speed + ROOT_SPEED_MARGIN) / math.sqrt(3.0)
    angular = ROOT_BOUND_SHARE * (ROOT_SPEED_FACTOR * turn + ROOT_TURN_MARGIN) / math.sqrt(3.0)
    return linear, angular


#: A corrective solve whose largest entry is below this [rad or m] ends the corrections unchecked
#: (``SolverSettings.corrective_converged_step``). Newton's remainder after a correction ``c`` is
#: ``≈ K c²``; the legs' ``K`` measured on LAFAN1 is ~2.5 m/rad² (Unitree H1, the left foot 0.0101
#: mm off after one correction just below 2 mrad, source frame 924; JVRC-1 0.0094 mm): 1.5 mrad
#: leaves ≤ 0.0056 mm, under the feet's 0.01 mm with room (LAFAN1: H1 0.0101 -> 0.0089 mm, the
#: rest a knee at its limit; JVRC-1 0.0094 -> 0.0047 mm), for 1.5-3 % more QPs (1e-3: 2-5 %).
CORRECTIVE_CONVERGED_STEP = 1.5e-3


def solver_settings(
    options: RunOptions,
    *,
    frame_period: float,
    output_period: float,
    root_bounds: tuple[float, float] | None = None,
) -> SolverSettings:
    """Solver parameters for retargeting a clip sampled every ``frame_period`` seconds.

    ``output_period`` [s]: the output grid (the step's ``ε`` with ``as_fast_as_possible``);
    ``root_bounds``: the floating base's (linear [m/s], angular [rad/s]) bound per tangent
    coordinate (:func:`root_velocity_bounds`; None: unbounded).
    """
    alpha = options.deviation_cost  # α/β with β = time_weight = 1
    epsilon = output_period if options.as_fast_as_possible else frame_period
    return SolverSettings(
        method=options.method,  # type: ignore[arg-type]
        qp_solver=options.qp_solver,
        min_step_duration=epsilon,
        max_step_duration=max(2.0, 100.0 * frame_period),
        fixed_step_duration=frame_period,
        time_weight=1.0,
        slack_weight=alpha,
        level1_slack_weight=1e3 * alpha,
        # offline: T stays continuous and the exact motion is sampled on the grid afterwards
        # (retarget.ik.timing.resample_to_grid), so no eq. 11 stretch can push past a limit
        control_period=None,
        corrective_solve=True,
        # 10, not 6: with a knee near its stop Newton converges slower, and H1's feet were left
        # 0.0101 mm off after 6 corrections at LAFAN1's end (source ~3830; after 10: 0.0056 mm
        # over the clip, benchmarks/quality.py); a step stops as soon as it meets the tolerance
        corrective_iterations=10,
        corrective_tolerance=1e-6,
        corrective_extends_time=True,
        # with the corrections composed on the free-flyer (PrioritizedIK._compose) Newton converges
        # quadratically: after a correction below CORRECTIVE_CONVERGED_STEP the remainder is
        # µm-level, and is not evaluated again
        corrective_converged_step=CORRECTIVE_CONVERGED_STEP,
        midpoint_correction=True,
        soft_correction=False,
        # a step that leaves level 1 > 0.1 mm off (corrections not converging) counts as a fallback
        level1_miss=1e-4,
        feedback="epsilon",
        max_joint_step=MAX_JOINT_STEP,
        regularization=JOINT_REGULARIZATION,
        position_limit_gain=0.95,
        root_velocity_limit=None if root_bounds is None else root_bounds[0],
        root_angular_velocity_limit=None if root_bounds is None else root_bounds[1],
    )


def robot_problem(robot: Robot, targets: BodyTargets) -> RetargetingProblem:
    """The robot's tasks and constraints per foot-contact mode, loaded with ``targets``."""
    model = robot.model
    dampers = self_collision_dampers(robot)
    legs = leg_joints(robot)
    return build_problem(
        model,
        robot.frames,
        targets,
        model.joint_positions(robot.reference_configuration),
        robot.settings.weights,
        sole_corners={foot: sole.corners() for foot, sole in robot.soles.items()},
        segments=robot_segments(robot),
        self_collision=[d for d in dampers if not leg_pair(robot, d, legs)],
        soft_self_collision=[d for d in dampers if leg_pair(robot, d, legs)],
    )


def robot_segments(robot: Robot) -> dict[str, tuple[str, str]]:
    """Limb segment name -> (start frame, end frame) of the robot's segment
    (``retarget.quality.segments.robot_points``: joint origins found from geometry)."""
    points = robot_points(robot)
    return {
        f"{side}_{limb}": (points[f"{side}_{upper}"].frame, points[f"{side}_{lower}"].frame)
        for limb, (upper, lower) in LIMB_SEGMENTS.items()
        for side in SIDES
        if f"{side}_{upper}" in points and f"{side}_{lower}" in points
    }


def solve_problem(
    problem: RetargetingProblem,
    robot: Robot,
    targets: BodyTargets,
    settings: SolverSettings,
    progress: Callable[[int, int], None] | None = None,
) -> SolvedPath:
    """Settle on frame 0's targets, then track every step of ``problem``.

    Args:
        problem: the tasks and their per-step targets.
        robot: the robot (its model and reference configuration).
        targets: the body targets ``problem`` was built from (frame 0's pelvis places the start).
        settings: the IK solver's settings.
        progress: ``progress(done, total)`` in solver steps.
    """
    model = robot.model
    solvers = mode_solvers(problem, model, settings)
    t1 = time.perf_counter()
    first = solvers[int(problem.step_modes[0])] if problem.step_count else solvers[3]
    q_start = settle(first, _start_configuration(robot, targets), problem)
    solution, compiled_steps = solve_path(
        problem, solvers, q_start, split_bend=SPLIT_BEND, peel=LIFT_OFF_PEEL, progress=progress
    )
    return SolvedPath(solvers, solution, compiled_steps, started=t1)


def settle(ik: PrioritizedIK, q0: FloatArray, problem: RetargetingProblem) -> FloatArray:
    """Bring the robot from its start pose onto frame 0's targets (not part of the output).

    The frames are first driven along straight paths from where they are to frame 0's targets
    (``SETTLE_STEPS`` IK steps, so every step is small and admissible), then Newton iterations of the
    corrective solve (soft tasks included) converge on the targets.
    """
    model = ik.model
    problem.set_targets(0)
    frame_tasks = [t for t in ik.level1 + ik.level2 if isinstance(t, FrameTask)]
    goals = {t.name: t.target() for t in frame_tasks}
    model.update_placements(q0)
    starts = {
        t.name: (
            _segment_direction(model, t)
            if isinstance(t, SegmentDirectionTask)
            else model.frame_pose(t.frame_id).translation.copy(),
            model.frame_pose(t.frame_id).rotation.copy(),
        )
        for t in frame_tasks
    }
    fractions = np.linspace(0.0, 1.0, SETTLE_STEPS + 1)
    paths = {}
    for t in frame_tasks:
        (p0, R0), (p1, R1) = starts[t.name], goals[t.name]
        rotvec = rotation_log_batch((R1 @ R0.T)[None])[0]
        positions = p0 + fractions[:, None] * (p1 - p0)
        rotations = so3_exp(fractions[:, None] * rotvec) @ R0
        paths[t.name] = (positions, rotations)
    q = q0.copy()
    for i in range(SETTLE_STEPS):
        for t in frame_tasks:
            positions, rotations = paths[t.name]
            pose_now = np.eye(4)
            pose_now[:3, :3], pose_now[:3, 3] = rotations[i], positions[i]
            pose_next = np.eye(4)
            pose_next[:3, :3], pose_next[:3, 3] = rotations[i + 1], positions[i + 1]
            t.set_target(pose_now, pose_next)
        q = model.integrate(q, ik.step(q).increment)
    problem.set_targets(0)
    for task in ik.level1 + ik.level2:
        task.hold()
    zero = np.zeros(model.nv)
    for _ in range(SETTLE_ITERATIONS):
        delta = ik.correct(q, zero, 1.0, include_soft=True)
        # the correction ignores the dampers (G1's hand went 95 mm into its hip on CMU 01_01)
        delta = None if delta is None else parted_correction(ik, q, delta)
        if delta is None:
            break
        # within the step's trust region: a soft target out of reach asks a weak joint for
        # radians (bare H1-2 on CMU 131_01: its wrist rolls 1.4-2.2 rad, then the base 66 m)
        delta = delta * min(1.0, MAX_JOINT_STEP / max(float(np.abs(delta).max()), 1e-12))
        q = model.integrate(q, delta)
        if float(np.abs(delta).max()) < 1e-10:
            break
    for _ in range(SETTLE_ITERATIONS):  # then level 1 alone, exactly
        delta = ik.correct(q, zero, 1.0)
        if delta is None:
            break
        q = model.integrate(q, delta)
        if float(np.abs(delta).max()) < 1e-10:
            break
    return q


def _segment_direction(model: KinematicModel, task: SegmentDirectionTask) -> FloatArray:
    """The unit direction of a segment-direction task's segment at the model's placements."""
    vector = model.frame_pose(task.end_id).translation - model.frame_pose(task.frame_id).translation
    return np.asarray(vector / max(float(np.linalg.norm(vector)), 1e-9), dtype=float)


def _start_configuration(robot: Robot, targets: BodyTargets) -> FloatArray:
    """The reference configuration moved under frame 0's pelvis target (position and yaw)."""
    q = np.array(robot.reference_configuration, dtype=float)
    if not robot.model.floating_base:
        return q
    pelvis = targets.positions.get("pelvis")
    if pelvis is None:
        return q
    R_target = targets.rotations["pelvis"][0]
    robot.model.update_placements(q)
    fid = robot.model.frame_id(robot.frames["pelvis"])
    pose = robot.model.frame_pose(fid)
    # yaw of the pelvis target relative to the reference pelvis
    R_rel = R_target @ pose.rotation.T
    yaw = math.atan2(R_rel[1, 0], R_rel[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    R_yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_base = quaternion_to_matrix(q[3:7])
    p_base = q[:3]
    offset = p_base - pose.translation
    new_pelvis = np.array([pelvis[0][0], pelvis[0][1], pose.translation[2]])
    q[:3] = new_pelvis + R_yaw @ offset
    q[3:7] = matrix_to_quaternion(R_yaw @ R_base)
    return q
