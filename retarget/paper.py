"""The paper's Scenarios 1-4 (Section VI) reproduced on the planar 4-DoF arm ``robots/planar4``.

The paper gives neither link lengths, start configuration, Bezier control points nor obstacle; the
values chosen here are the defaults of :class:`PaperSetup` (also in ``robots/planar4/README.md``):

* **Arm**: four revolute joints about ``z``, links of 0.5 m, fixed base at the origin; the arm moves
  in the ``x``-``y`` plane, ``y`` is the paper's vertical axis.
* **Start configuration** ``q0 = [1.2, -0.8, -0.7, -0.6]`` rad: joint 3 at (0.642, 0.661) m, the end
  effector at (1.430, 0.121) m.
* **Desired path**: the cubic Bezier curve from the end effector at ``q0`` through the control points
  (1.6, 0.7), (0.9, 0.6) to (1.1, 1.2) m, sampled at 700 uniformly spaced values of its parameter
  (1.215 m long, 1.5-2.7 mm between samples) — about the paper's ~700 samples.
* **Tasks**: level 1 (hard) = end-effector position ``x, y``; level 2 (soft) = joint 3's ``x``
  coordinate kept at its start value (joint 3 on a vertical line). Both with gain ``K``.
* **Limits**: ``q̇± = ±0.5`` rad/s (Scenarios 1, 3, 4); Scenario 2's sets ``[0.7 0.5 0.5 0.7]`` and
  ``[0.5 0.3 0.5 0.3]`` rad/s; positions ±π (URDF).
* **Timing**: ``ε = T_s = 5 ms``. Scenarios 1-2 solve eq. (7) with a continuous ``T``; Scenarios 3-4
  run on the control grid ``k T_s`` (eq. 10), Scenario 3 without and with the modulation of eq. (11),
  Scenario 4 with it.
* **Scenario 1 baseline**: eq. (6) with the fixed ``T = T_f / (N - 1)``, ``T_f`` the decoupled run's
  final time: the same path on a uniform time distribution, same final time.
* **Obstacle (Scenario 4)**: a circle of centre (1.2, 1.1) m and radius 0.08 m beside the end of the
  path (the path passes it at 44 mm clearance); velocity dampers on the four link segments with
  influence distance ``d_i = 0.1`` m, security distance ``d_s = 0.03`` m and damping ``ξ``
  (:attr:`PaperSetup.damping`), on level 1 with the end-effector task.

Metrics, all measured on the output trajectory rows (forward kinematics of the URDF):

* ``max_tracking_error``: largest distance of the end effector to the desired path (the polyline
  through the samples) [m];
* ``max_velocity_ratio``: largest ``|Δθ / Δt| / q̇⁺`` over joints and consecutive rows [-];
* the velocity jump: largest change of joint velocity between consecutive grid intervals, as a
  fraction of the limit [-];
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
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]

#: The planar 4-DoF arm shipped with the package.
PLANAR4_URDF = Path(__file__).resolve().parents[1] / "robots" / "planar4" / "planar4.urdf"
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
    obstacle_centre: tuple[float, float, float] = (1.2, 1.1, 0.0)
    obstacle_radius: float = 0.08
    influence_distance: float = 0.1
    security_distance: float = 0.03
    damping: float = 0.05


@dataclass(frozen=True)
class CaseResult:
    """One solved case of a scenario.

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
        """Largest change of a joint's velocity between consecutive row intervals / its limit [-]."""
        return max_velocity_jump(self.trajectory, self.velocity_limits)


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
def load_arm(setup: PaperSetup, velocity_limits: Sequence[float]) -> KinematicModel:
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
        inequalities=list(dampers),
        settings=settings,
    )

    def set_targets(k: int) -> None:
        end_effector_task.set_target(path[k], path[k + 1])
        vertical_task.set_target(joint3_start, joint3_start)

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
    return measure_case(name, setup, model, solution, trajectory, path, limits, obstacle)


def measure_case(
    name: str,
    setup: PaperSetup,
    model: KinematicModel,
    solution: PathSolution,
    trajectory: Trajectory,
    path: FloatArray,
    velocity_limits: FloatArray,
    obstacle: bool,
) -> CaseResult:
    """Compute a case's metrics on its output trajectory rows."""
    frames = [seg[0] for seg in LINK_SEGMENTS] + [END_EFFECTOR_FRAME]
    points = frame_positions(model, trajectory.joint_positions, frames)
    end_effector = points[:, -1]
    clearances = np.zeros(0)
    if obstacle:
        per_link = np.stack(
            [
                segment_circle_clearance(
                    points[:, i], points[:, i + 1], np.asarray(setup.obstacle_centre), setup.obstacle_radius
                )
                for i in range(len(LINK_SEGMENTS))
            ],
            axis=1,
        )
        clearances = per_link.min(axis=1)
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
    )
