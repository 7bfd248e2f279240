"""The paper's Scenarios 1-4 (Section VI) reproduced on the planar 4-DoF arm ``robots/planar4``.

The paper gives neither link lengths, start configuration, Bezier control points nor obstacle; the
values chosen here are the defaults of :class:`PaperSetup` (also in ``robots/planar4/README.md``):

* **Arm**: four revolute joints about ``z``, links of 0.5 m, fixed base at the origin; the arm moves
  in the ``x``-``y`` plane, ``y`` is the paper's vertical axis.
* **Start configuration** ``q0 = [1.2, -0.8, -0.7, -0.6]`` rad: joint 3 at (0.642, 0.661) m, the end
  effector at (1.430, 0.121) m.
* **Desired path**: the cubic Bezier curve from the end effector at ``q0`` through the control
  points (1.6, 0.7), (0.9, 0.6) to (1.1, 1.2) m, sampled at N = 700 uniformly spaced values of its
  parameter (1.215 m long, 1.5-2.7 mm between samples): the paper's ~700 samples.
* **Tasks**: level 1 (hard) = end-effector position ``x, y``; level 2 (soft) = joint 3's ``x``
  coordinate kept at its start value (joint 3 on a vertical line). Both with gain ``K = 10 /s``.
* **Limits**: ``q̇± = ±0.5`` rad/s (Scenarios 1, 3, 4); Scenario 2's sets ``[0.7 0.5 0.5 0.7]`` and
  ``[0.5 0.3 0.5 0.3]`` rad/s; positions ±π (URDF).
* **Weights**: ``Q = I``, ``β = ‖Q‖ = 1``, ``α = 10⁸ ‖Q‖`` ("slow down rather than deviate", SPEC
  §1). The paper's ``α = β = 10³ ‖Q‖`` were measured on this path too: there the QP buys time with
  the level-2 slack (joint 3 leaves its vertical line by 0.14 m, the motion ends in 3.6 s instead of
  4.6 s) and the free degree of freedom chatters between two velocity vertices (joint-velocity jumps
  of 1.9 × the limit between 5 ms steps), so they are kept as an option only
  (:meth:`PaperSetup.solver_settings` with ``paper_weights=True``). With ``β`` comparable to ``Q``
  the remaining redundancy is resolved smoothly (largest jump 0.08 × the limit).
* **Timing**: ``ε = T_s = 5 ms``. Scenarios 1-2 solve eq. (7) with a continuous ``T`` and the
  solver's corrective level-1 solve. Scenarios 3-4 run on the control grid ``k T_s`` (eq. 10),
  Scenario 3 without and with the modulation of eq. (11), Scenario 4 with it; both run the paper's
  algorithm exactly, without the corrective solve (which would bring back the part of ``Δq`` the
  modulation removed, and with it the velocity jumps).
* **Scenario 1 baseline**: eq. (6) with the fixed ``T = T_f / (N - 1)``, ``T_f`` the decoupled run's
  final time: the same path on a uniform time distribution, same final time, ``α₁ = 10⁴ α₂``.
* **Obstacle (Scenario 4)**: a circle of centre (1.22, 1.14) m and radius 0.08 m beside the end of
  the path; one velocity damper per link segment (level 1, with the end-effector task), influence
  distance ``d_i = 0.1`` m, security distance ``d_s = 0.03`` m, damping ``ξ = 0.05`` m/s. The arm
  enters ``d_i`` at sample 635 and passes the circle at 53 mm, the end effector closest.

Metrics, all measured on the output trajectory rows (forward kinematics of the URDF):

* ``max_tracking_error``: largest distance of the end effector to the desired path (the polyline
  through the samples) [m];
* ``max_velocity_ratio``: largest ``|Δθ / Δt| / q̇⁺`` over joints and consecutive rows [-];
* the velocity jump: largest change of a joint's velocity between consecutive row intervals, as a
  fraction of its limit [-] (on the grid a step's rows share one velocity, so this is the largest
  discontinuity between two steps, the paper's Fig. 5);
* the clearance: smallest distance between a link segment and the obstacle's surface [m].
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from retarget.ik.constraints import SegmentSphereDamper
from retarget.ik.model import JointLimits, KinematicModel
from retarget.ik.solver import PrioritizedIK, SolverSettings
from retarget.ik.tasks import PositionTask
from retarget.ik.timing import to_trajectory
from retarget.ik.tracking import PathSolution, track_path
from retarget.paths import robots_dir
from retarget.trajectory import Trajectory
from retarget.writers.atomic import OutputSet
from retarget.writers.csv import write_csv
from retarget.writers.rerun import write_recording

FloatArray = npt.NDArray[np.float64]

#: The planar 4-DoF arm shipped with the package.
PLANAR4_URDF = robots_dir() / "planar4" / "planar4.urdf"
#: Frame of the end effector (level-1 task).
END_EFFECTOR_FRAME = "end_effector"
#: Frame at joint 3's origin (level-2 task: kept on a vertical line).
VERTICAL_JOINT_FRAME = "joint3"
#: Link segments as (start frame, end frame), for the obstacle dampers and the clearance.
LINK_SEGMENTS: tuple[tuple[str, str], ...] = (
    ("joint1", "joint2"),
    ("joint2", "joint3"),
    ("joint3", "joint4"),
    ("joint4", END_EFFECTOR_FRAME),
)


@dataclass(frozen=True)
class PaperSetup:
    """Everything the paper leaves open, chosen once for all four scenarios.

    Attributes:
        urdf_path: the planar arm's URDF.
        start_configuration: (4,) joint angles at the start [rad].
        control_points: the Bezier control points after the first one (the end effector at the
            start configuration), (3, 2) ``(x, y)`` [m].
        sample_count: number of path samples N (N - 1 solver steps).
        control_period: ``T_s`` [s], also ``ε``, the smallest step duration.
        velocity_limits: ``q̇⁺`` of Scenarios 1, 3 and 4 [rad/s].
        limit_set_1, limit_set_2: Scenario 2's velocity limits [rad/s].
        gain: task gain ``K`` [1/s].
        regularization: ``Q = q I`` [1/rad²].
        time_weight: ``β`` [1/s²].
        slack_weight: ``α`` of the level-2 slack (``α₂`` of eq. 6) [1/m²].
        level1_slack_weight: ``α₁`` of eq. (6) [1/m²].
        obstacle_centre: (3,) circle centre [m] (``z = 0``, the arm's plane).
        obstacle_radius: circle radius [m].
        influence_distance: ``d_i`` [m].
        security_distance: ``d_s`` [m].
        damping: ``ξ`` [m/s], approach speed allowed at ``d = d_i``.
    """

    urdf_path: Path = PLANAR4_URDF
    start_configuration: tuple[float, ...] = (1.2, -0.8, -0.7, -0.6)
    control_points: tuple[tuple[float, float], ...] = ((1.6, 0.7), (0.9, 0.6), (1.1, 1.2))
    sample_count: int = 700
    control_period: float = 0.005
    velocity_limits: tuple[float, ...] = (0.5, 0.5, 0.5, 0.5)
    limit_set_1: tuple[float, ...] = (0.7, 0.5, 0.5, 0.7)
    limit_set_2: tuple[float, ...] = (0.5, 0.3, 0.5, 0.3)
    gain: float = 10.0
    regularization: float = 1.0
    time_weight: float = 1.0
    slack_weight: float = 1e8
    level1_slack_weight: float = 1e11
    obstacle_centre: tuple[float, float, float] = (1.22, 1.14, 0.0)
    obstacle_radius: float = 0.08
    influence_distance: float = 0.1
    security_distance: float = 0.03
    damping: float = 0.05

    def solver_settings(self, *, paper_weights: bool = False, **overrides: Any) -> SolverSettings:
        """Decoupled-method settings with this set-up's ``ε`` and weights.

        Args:
            paper_weights: use the paper's ``α = β = 10³ ‖Q‖`` (``Q = I``) instead.
            overrides: any other :class:`SolverSettings` field (method, control_period, ...).
        """
        base = SolverSettings(min_step_duration=self.control_period)
        if paper_weights:
            base = SolverSettings.paper(1.0, min_step_duration=self.control_period)
        else:
            base = replace(
                base,
                regularization=self.regularization,
                root_regularization=self.regularization,
                time_weight=self.time_weight,
                slack_weight=self.slack_weight,
                level1_slack_weight=self.level1_slack_weight,
            )
        return replace(base, **overrides)


@dataclass(frozen=True)
class CaseResult:
    """One solved case of a scenario, with its metrics.

    Attributes:
        name: case name, e.g. ``"scenario1_decoupled"`` (the output file stem).
        solution: the solver's per-step result.
        trajectory: the output trajectory.
        desired_path: (N, 3) path samples [m].
        velocity_limits: (4,) limits in force [rad/s].
        end_effector: (K, 3) end-effector positions on the trajectory rows [m].
        tracking_errors: (K,) end-effector distance to the desired path, per row [m].
        velocity_ratios: (K - 1, 4) ``|joint speed| / limit`` between consecutive rows [-].
        clearances: (K,) smallest link-obstacle clearance per row [m] (empty without obstacle).
        obstacle: (centre (3,) [m], radius [m]) of the obstacle, or None.
    """

    name: str
    solution: PathSolution
    trajectory: Trajectory
    desired_path: FloatArray
    velocity_limits: FloatArray
    end_effector: FloatArray
    tracking_errors: FloatArray
    velocity_ratios: FloatArray
    clearances: FloatArray = field(default_factory=lambda: np.zeros(0))
    obstacle: tuple[FloatArray, float] | None = None

    @property
    def final_time(self) -> float:
        """Duration of the motion [s]."""
        return float(self.trajectory.times[-1] - self.trajectory.times[0])

    @property
    def max_tracking_error(self) -> float:
        """Largest end-effector distance to the desired path [m]."""
        return float(self.tracking_errors.max())

    @property
    def max_velocity_ratio(self) -> float:
        """Largest ``|joint speed| / limit`` over joints and rows [-]."""
        return float(self.velocity_ratios.max())

    @property
    def max_velocity_jump(self) -> float:
        """Largest joint-velocity change between consecutive row intervals / the limit [-]."""
        return max_velocity_jump(self.trajectory, self.velocity_limits)

    @property
    def min_clearance(self) -> float:
        """Smallest link-obstacle clearance over the rows [m] (inf without obstacle)."""
        return float(self.clearances.min()) if self.clearances.size else float("inf")


# ---------------------------------------------------------------------------------- geometry
def bezier_curve(control_points: FloatArray, sample_count: int) -> FloatArray:
    """Points of a Bezier curve at uniformly spaced parameter values.

    Args:
        control_points: (m + 1, d) control points of a degree-m curve [m].
        sample_count: number of samples (>= 2), including both end points.

    Returns:
        (sample_count, d) points [m].
    """
    points = np.asarray(control_points, dtype=float)
    degree = points.shape[0] - 1
    u = np.linspace(0.0, 1.0, sample_count)[:, None]
    binomial = np.array([float(math.comb(degree, i)) for i in range(degree + 1)])
    i = np.arange(degree + 1)[None, :]
    basis = binomial[None, :] * u**i * (1.0 - u) ** (degree - i)
    return np.asarray(basis @ points)


def distance_to_polyline(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """Distance of each point to a polyline (the closest of its segments).

    Args:
        points: (K, d) points [m].
        polyline: (M, d) vertices, M >= 2 [m].

    Returns:
        (K,) distances [m].
    """
    p = np.asarray(points, dtype=float)
    a = np.asarray(polyline[:-1], dtype=float)
    seg = np.asarray(polyline[1:], dtype=float) - a
    length2 = np.maximum(np.einsum("md,md->m", seg, seg), 1e-300)
    out = np.empty(p.shape[0])
    chunk = max(1, 2_000_000 // max(1, a.shape[0]))
    for start in range(0, p.shape[0], chunk):
        rel = p[start : start + chunk, None, :] - a[None, :, :]
        t = np.clip(np.einsum("kmd,md->km", rel, seg) / length2, 0.0, 1.0)
        gap = rel - t[:, :, None] * seg[None, :, :]
        out[start : start + chunk] = np.sqrt(np.einsum("kmd,kmd->km", gap, gap).min(axis=1))
    return out


def segment_circle_clearance(
    starts: FloatArray, ends: FloatArray, centre: FloatArray, radius: float
) -> FloatArray:
    """Distance between segments and the surface of a circle (sphere), per segment.

    Args:
        starts, ends: (K, 3) segment end points [m].
        centre: (3,) centre [m].
        radius: radius [m].

    Returns:
        (K,) clearance [m], negative when a segment enters the circle.
    """
    c = np.asarray(centre, dtype=float)
    seg = ends - starts
    length2 = np.maximum(np.einsum("kd,kd->k", seg, seg), 1e-300)
    t = np.clip(np.einsum("kd,kd->k", c - starts, seg) / length2, 0.0, 1.0)
    closest = starts + t[:, None] * seg
    return np.asarray(np.linalg.norm(closest - c, axis=1) - radius)


def frame_positions(
    model: KinematicModel, joint_positions: FloatArray, frames: Sequence[str]
) -> FloatArray:
    """World positions of frames for each row of joint angles (fixed-base model).

    Args:
        model: the arm's model.
        joint_positions: (K, J) joint angles in ``model.joint_names`` order [rad].
        frames: frame names.

    Returns:
        (K, len(frames), 3) positions [m].
    """
    ids = [model.frame_id(name) for name in frames]
    q = np.tile(model.neutral_configuration(), (joint_positions.shape[0], 1))
    q[:, model.joint_q_index] = joint_positions
    out = np.empty((q.shape[0], len(ids), 3))
    for k, qk in enumerate(q):
        model.update_placements(qk)
        for j, fid in enumerate(ids):
            out[k, j] = model.frame_pose(fid).translation
    return out


# ---------------------------------------------------------------------------------- metrics
def velocity_ratios(trajectory: Trajectory, velocity_limits: FloatArray) -> FloatArray:
    """``|Δθ / Δt| / q̇⁺`` between consecutive trajectory rows, (K - 1, J) [-]."""
    dt = np.diff(trajectory.times)[:, None]
    speed = np.abs(np.diff(trajectory.joint_positions, axis=0)) / dt
    return np.asarray(speed / np.asarray(velocity_limits, dtype=float)[None, :])


def max_velocity_jump(trajectory: Trajectory, velocity_limits: FloatArray) -> float:
    """Largest change of a joint's velocity between consecutive row intervals, / its limit [-].

    On the control grid, a step's rows all carry the step's constant velocity, so this is the
    largest velocity discontinuity between two steps (the paper's Fig. 5).
    """
    dt = np.diff(trajectory.times)[:, None]
    velocity = np.diff(trajectory.joint_positions, axis=0) / dt
    if velocity.shape[0] < 2:
        return 0.0
    jump = np.abs(np.diff(velocity, axis=0)) / np.asarray(velocity_limits, dtype=float)[None, :]
    return float(jump.max())


# ---------------------------------------------------------------------------------- solving
def load_arm(setup: PaperSetup, velocity_limits: Sequence[float] | FloatArray) -> KinematicModel:
    """The planar arm with the given velocity limits (position limits from the URDF)."""
    model = KinematicModel.from_urdf(setup.urdf_path, floating_base=False)
    limits = JointLimits(
        lower=model.limits.lower.copy(),
        upper=model.limits.upper.copy(),
        velocity=np.asarray(velocity_limits, dtype=float),
    )
    return model.with_limits(limits)


def start_configuration(model: KinematicModel, setup: PaperSetup) -> FloatArray:
    """Pinocchio ``q`` of the start configuration."""
    q = model.neutral_configuration()
    q[model.joint_q_index] = np.asarray(setup.start_configuration, dtype=float)
    return q


def desired_path(setup: PaperSetup) -> FloatArray:
    """(N, 3) samples of the end-effector path (the Bezier curve, in the plane ``z = 0``) [m]."""
    model = load_arm(setup, setup.velocity_limits)
    model.update_placements(start_configuration(model, setup))
    start = model.frame_pose(model.frame_id(END_EFFECTOR_FRAME)).translation[:2]
    points = np.vstack([start[None, :], np.asarray(setup.control_points, dtype=float)])
    curve = bezier_curve(points, setup.sample_count)
    return np.column_stack([curve, np.zeros(curve.shape[0])])


def obstacle_dampers(model: KinematicModel, setup: PaperSetup) -> list[SegmentSphereDamper]:
    """One velocity damper per link segment against the Scenario 4 circle."""
    return [
        SegmentSphereDamper(
            f"obstacle_link{i + 1}",
            model,
            start,
            end,
            centre=np.asarray(setup.obstacle_centre, dtype=float),
            radius=setup.obstacle_radius,
            influence_distance=setup.influence_distance,
            security_distance=setup.security_distance,
            damping=setup.damping,
        )
        for i, (start, end) in enumerate(LINK_SEGMENTS)
    ]


def solve_case(
    name: str,
    setup: PaperSetup,
    settings: SolverSettings,
    *,
    velocity_limits: Sequence[float] | None = None,
    obstacle: bool = False,
) -> CaseResult:
    """Track the desired path with one solver configuration and measure the result.

    Args:
        name: case name (output file stem).
        setup: the scenario set-up.
        settings: solver settings (method, timing, modulation).
        velocity_limits: (4,) velocity limits [rad/s]; default ``setup.velocity_limits``.
        obstacle: add the Scenario 4 obstacle dampers on level 1.
    """
    limits = np.asarray(
        setup.velocity_limits if velocity_limits is None else velocity_limits, dtype=float
    )
    model = load_arm(setup, limits)
    path = desired_path(setup)
    q0 = start_configuration(model, setup)
    model.update_placements(q0)
    joint3_start = model.frame_pose(model.frame_id(VERTICAL_JOINT_FRAME)).translation.copy()
    end_effector_task = PositionTask(
        "end_effector", model, END_EFFECTOR_FRAME, mask=(True, True, False), gain=setup.gain
    )
    vertical_task = PositionTask(
        "joint3_vertical", model, VERTICAL_JOINT_FRAME, mask=(True, False, False), gain=setup.gain
    )
    dampers = obstacle_dampers(model, setup) if obstacle else []
    ik = PrioritizedIK(
        model,
        level1=[end_effector_task],
        level2=[vertical_task],
        inequalities=dampers,
        settings=settings,
    )
    vertical_task.set_target(joint3_start, joint3_start)

    def set_targets(k: int) -> None:
        end_effector_task.set_target(path[k], path[k + 1])

    solution = track_path(ik, q0, path.shape[0] - 1, set_targets)
    trajectory = to_trajectory(
        model,
        solution,
        control_period=settings.control_period,
        source_frame_period=setup.control_period,
        task_levels=ik.task_levels(),
        robot_name="planar4",
        method=settings.method,
        metadata={"case": name},
    )
    circle = (np.asarray(setup.obstacle_centre, dtype=float), setup.obstacle_radius)
    return measure_case(
        name, model, solution, trajectory, path, limits, circle if obstacle else None
    )


def measure_case(
    name: str,
    model: KinematicModel,
    solution: PathSolution,
    trajectory: Trajectory,
    path: FloatArray,
    velocity_limits: FloatArray,
    obstacle: tuple[FloatArray, float] | None,
) -> CaseResult:
    """Compute a case's metrics on its output trajectory rows (forward kinematics)."""
    frames = [seg[0] for seg in LINK_SEGMENTS] + [END_EFFECTOR_FRAME]
    points = frame_positions(model, trajectory.joint_positions, frames)
    end_effector = points[:, -1]
    clearances = np.zeros(0)
    if obstacle is not None:
        centre, radius = obstacle
        per_link = [
            segment_circle_clearance(points[:, i], points[:, i + 1], centre, radius)
            for i in range(len(LINK_SEGMENTS))
        ]
        clearances = np.min(np.stack(per_link, axis=1), axis=1)
    return CaseResult(
        name=name,
        solution=solution,
        trajectory=trajectory,
        desired_path=path,
        velocity_limits=velocity_limits,
        end_effector=end_effector,
        tracking_errors=distance_to_polyline(end_effector, path),
        velocity_ratios=velocity_ratios(trajectory, velocity_limits),
        clearances=clearances,
        obstacle=obstacle,
    )


# ---------------------------------------------------------------------------------- scenarios
def scenario1(setup: PaperSetup) -> dict[str, CaseResult]:
    """Decoupled (eq. 7, ``ε = T_s``) vs conventional (eq. 6) with the same final time."""
    decoupled = solve_case("scenario1_decoupled", setup, setup.solver_settings())
    steps = setup.sample_count - 1
    conventional = solve_case(
        "scenario1_conventional",
        setup,
        setup.solver_settings(
            method="conventional", fixed_step_duration=decoupled.final_time / steps
        ),
    )
    return {"decoupled": decoupled, "conventional": conventional}


def scenario2(setup: PaperSetup) -> dict[str, CaseResult]:
    """The decoupled method with the two other velocity-limit sets."""
    return {
        label: solve_case(
            f"scenario2_{label}", setup, setup.solver_settings(), velocity_limits=limits
        )
        for label, limits in (("set1", setup.limit_set_1), ("set2", setup.limit_set_2))
    }


def scenario3(setup: PaperSetup) -> dict[str, CaseResult]:
    """Discrete time ``T = n T_s`` (eq. 10) without and with the modulation of eq. (11)."""
    out = {}
    for label, modulation in (("unmodulated", False), ("modulated", True)):
        settings = setup.solver_settings(
            control_period=setup.control_period, modulation=modulation, corrective_solve=False
        )
        out[label] = solve_case(f"scenario3_{label}", setup, settings)
    return out


def scenario4(setup: PaperSetup) -> CaseResult:
    """Scenario 3 with modulation plus the obstacle dampers on level 1."""
    settings = setup.solver_settings(
        control_period=setup.control_period, modulation=True, corrective_solve=False
    )
    return solve_case("scenario4_obstacle", setup, settings, obstacle=True)


def scenario_figures(
    s1: dict[str, CaseResult],
    s2: dict[str, CaseResult],
    s3: dict[str, CaseResult],
    s4: CaseResult,
    setup: PaperSetup,
) -> dict[str, Any]:
    """The ``scenarios.json`` content (the issue's schema) from the solved cases."""
    step_durations = s4.solution.step_durations
    return {
        "scenario1": {
            label: {
                "final_time": case.final_time,
                "max_tracking_error": case.max_tracking_error,
                "max_velocity_ratio": case.max_velocity_ratio,
            }
            for label, case in s1.items()
        },
        "scenario2": {
            label: {"final_time": case.final_time, "max_velocity_ratio": case.max_velocity_ratio}
            for label, case in s2.items()
        },
        "scenario3": {
            label: {"max_velocity_ratio": case.max_velocity_ratio} for label, case in s3.items()
        },
        "scenario4": {
            "min_clearance": s4.min_clearance,
            "security_distance": setup.security_distance,
            "max_sampling_time": float(step_durations.max()),
            "median_sampling_time": float(np.median(step_durations)),
        },
    }


def write_case(case: CaseResult, outputs: OutputSet, urdf_path: Path) -> list[str]:
    """Write a case's CSV and rerun recording; returns the file names.

    The recording carries the desired path, the path the end effector traced, the obstacle and,
    besides the solver's task errors, the end effector's distance to the path per step
    (``end_effector.path_distance``).
    """
    trajectory = case.trajectory
    path_distance = distance_to_polyline(
        frame_positions(
            load_arm_like(trajectory, urdf_path),
            case.solution.configurations[1:, :],
            [END_EFFECTOR_FRAME],
        )[:, 0],
        case.desired_path,
    )
    errors = dict(trajectory.task_errors)
    errors["end_effector.path_distance"] = path_distance
    levels = dict(trajectory.task_levels)
    levels["end_effector.path_distance"] = 1
    shown = replace(trajectory, task_errors=errors, task_levels=levels)
    csv_name = f"{case.name}.csv"
    rrd_name = f"{case.name}.rrd"
    write_csv(trajectory, outputs.path(csv_name))
    write_recording(
        shown,
        outputs.path(rrd_name),
        urdf_path=urdf_path,
        extra_paths={"desired_path": case.desired_path, "end_effector_path": case.end_effector},
        obstacles=[case.obstacle] if case.obstacle is not None else None,
        application_id="retarget_paper",
    )
    return [csv_name, rrd_name]


def load_arm_like(trajectory: Trajectory, urdf_path: Path) -> KinematicModel:
    """The arm's model with the trajectory's velocity limits (for forward kinematics)."""
    model = KinematicModel.from_urdf(urdf_path, floating_base=False)
    return model.with_limits(
        JointLimits(
            lower=trajectory.joint_lower_limits.copy(),
            upper=trajectory.joint_upper_limits.copy(),
            velocity=trajectory.joint_velocity_limits.copy(),
        )
    )


def run_scenarios(
    output_dir: Path,
    *,
    report: Callable[[str], None] = print,
    setup: PaperSetup | None = None,
) -> dict[str, Any]:
    """Solve Scenarios 1-4 and write every case's CSV and recording plus ``scenarios.json``.

    Files (all in ``output_dir``, written together or not at all): ``scenario1_decoupled``,
    ``scenario1_conventional``, ``scenario2_set1``, ``scenario2_set2``, ``scenario3_unmodulated``,
    ``scenario3_modulated``, ``scenario4_obstacle`` (``.csv`` and ``.rrd`` each) and
    ``scenarios.json``.

    Args:
        output_dir: output directory (created if missing).
        report: receives one human-readable line per result.
        setup: the set-up; default :class:`PaperSetup()`.

    Returns:
        The ``scenarios.json`` content.

    Raises:
        OutputError: the directory cannot be written.
    """
    setup = setup or PaperSetup()
    outputs = OutputSet(Path(output_dir))
    s1 = scenario1(setup)
    s2 = scenario2(setup)
    s3 = scenario3(setup)
    s4 = scenario4(setup)
    figures = scenario_figures(s1, s2, s3, s4, setup)
    cases = [*s1.values(), *s2.values(), *s3.values(), s4]
    with outputs:
        for case in cases:
            write_case(case, outputs, setup.urdf_path)
        outputs.path("scenarios.json").write_text(
            json.dumps(figures, indent=2) + "\n", encoding="utf-8"
        )
    for line in summary_lines(figures, s3):
        report(line)
    report(f"wrote {2 * len(cases) + 1} files to {output_dir}")
    return figures


def summary_lines(figures: dict[str, Any], s3: dict[str, CaseResult]) -> list[str]:
    """One line per scenario for the console."""
    d, c = figures["scenario1"]["decoupled"], figures["scenario1"]["conventional"]
    s2 = figures["scenario2"]
    s4 = figures["scenario4"]
    return [
        f"scenario 1: decoupled T_f={d['final_time']:.3f} s, path error "
        f"{d['max_tracking_error']:.2e} m, max |q̇|/limit {d['max_velocity_ratio']:.4f}; "
        f"conventional (same T_f) path error {c['max_tracking_error']:.2e} m, "
        f"max |q̇|/limit {c['max_velocity_ratio']:.4f}",
        f"scenario 2: set 1 T_f={s2['set1']['final_time']:.3f} s, set 2 "
        f"T_f={s2['set2']['final_time']:.3f} s (max |q̇|/limit "
        f"{s2['set1']['max_velocity_ratio']:.4f}, {s2['set2']['max_velocity_ratio']:.4f})",
        f"scenario 3: max |q̇|/limit without modulation "
        f"{s3['unmodulated'].max_velocity_ratio:.4f}, "
        f"with {s3['modulated'].max_velocity_ratio:.4f}; "
        f"largest velocity jump / limit {s3['unmodulated'].max_velocity_jump:.3f} vs "
        f"{s3['modulated'].max_velocity_jump:.3f}",
        f"scenario 4: min clearance {s4['min_clearance'] * 1e3:.1f} mm (d_s "
        f"{s4['security_distance'] * 1e3:.0f} mm), T median {s4['median_sampling_time'] * 1e3:.0f} "
        f"ms, max {s4['max_sampling_time'] * 1e3:.0f} ms",
    ]
