"""Pose fidelity: does the robot look like the performer? (SPEC §5, issue 16)

For each robot sample every :data:`SAMPLE_PERIOD` of robot time, the performer at the same *source*
time (``Trajectory.source_times``, the joint positions of the ``Motion`` interpolated between frames),
turned about the vertical once so both face the same way at the first sample (the heading of the
hips' left-to-right line); the angle between the world direction of each robot segment and the
performer's (thighs, shins, upper arms, forearms, trunk; :mod:`retarget.quality.segments`). A sample is
*unlike* where some limb is more than :data:`UNLIKE_LIMB` off or the trunk more than
:data:`UNLIKE_TRUNK`. Directions are scale-free, so any robot compares; a robot without arms
(fixed-joint arms: legs, pelvis and torso retargeted) is compared on its thighs and shins.

The pelvis: the root link's fastest speed between consecutive output rows against the performer's
fastest hip (skeleton root) speed between frames scaled by the leg-length ratio robot / performer
(hip to foot frame, ``body_dimensions``, over the bone chain hip to ankle, ``Motion.leg_length``);
and the path length of the hip centre (mid-hips) over the samples against the performer's over the
same source times, scaled the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from retarget import body
from retarget.errors import ConfigurationError
from retarget.mocap.motion import Motion
from retarget.quality.metrics import joint_columns
from retarget.quality.segments import (
    LIMB_SEGMENTS,
    POINTS,
    SEGMENTS,
    SIDES,
    TRUNK,
    performer_points,
    robot_points,
)
from retarget.robot.kinematics import frame_trajectories
from retarget.robot.loading import Robot, body_dimensions
from retarget.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]

#: Robot time between compared samples [s].
SAMPLE_PERIOD: Final = 0.02
#: A limb further off than this makes a sample unlike [deg].
UNLIKE_LIMB: Final = 45.0
#: A trunk further off than this makes a sample unlike [deg].
UNLIKE_TRUNK: Final = 30.0
#: Worst instants listed [-], and the least source time between two of them [s].
WORST_COUNT: Final = 5
WORST_SEPARATION: Final = 0.5


@dataclass(frozen=True)
class SegmentStatistics:
    """Angle between one robot segment and the performer's over the samples [deg].

    Attributes:
        mean: mean angle [deg].
        p95: 95th percentile [deg].
        max: largest angle [deg].
        worst_source_time: source time of the largest [s].
    """

    mean: float
    p95: float
    max: float
    worst_source_time: float


@dataclass(frozen=True)
class WorstInstant:
    """A sample where the robot looked least like the performer.

    Attributes:
        source_time: performer time [s].
        robot_time: robot time [s].
        segment: the segment furthest off.
        angle: its angle [deg].
    """

    source_time: float
    robot_time: float
    segment: str
    angle: float


@dataclass(frozen=True)
class PoseMeasure:
    """Pose fidelity of one trajectory against its performer.

    Attributes:
        sample_count: compared samples.
        segments: segment name -> statistics (``left_thigh`` ... ``right_forearm``, ``trunk``).
        mean: mean over all segments and samples [deg].
        p95: 95th percentile over the samples of the mean over the segments [deg].
        unlike_share: share of unlike samples [-].
        worst: the worst instants (largest angle of any limb or the trunk, at least
            :data:`WORST_SEPARATION` apart), worst first.
        root_speed_max: the root link's fastest speed between rows [m/s].
        performer_hip_speed_max: the performer's fastest hip speed, scaled by leg length [m/s].
        hip_path_length: the robot's hip-centre path over the samples [m].
        performer_hip_path_length: the performer's, scaled by leg length [m].
        leg_scale: robot leg length / performer leg length [-].
        angles: (samples, segments) the angles [deg], in ``names`` order.
        source_times: (samples,) the samples' source times [s].
        robot_times: (samples,) the samples' robot (output) times [s].
        names: the segments compared, in :data:`SEGMENTS` order (a robot without arms: its
            thighs and shins).
    """

    sample_count: int
    segments: dict[str, SegmentStatistics]
    mean: float
    p95: float
    unlike_share: float
    worst: tuple[WorstInstant, ...]
    root_speed_max: float
    performer_hip_speed_max: float
    hip_path_length: float
    performer_hip_path_length: float
    leg_scale: float
    angles: FloatArray
    source_times: FloatArray
    robot_times: FloatArray
    names: tuple[str, ...] = SEGMENTS

    @property
    def root_speed_ratio(self) -> float:
        """Root link's fastest speed / performer's scaled fastest hip speed [-]."""
        return _ratio(self.root_speed_max, self.performer_hip_speed_max)

    @property
    def path_ratio(self) -> float:
        """Robot hip-centre path / performer's scaled path [-]."""
        return _ratio(self.hip_path_length, self.performer_hip_path_length)

    def to_report(self) -> dict[str, object]:
        """The ``pose`` section of the report (JSON-ready)."""
        return {
            "samples": self.sample_count,
            "sample_period_s": SAMPLE_PERIOD,
            "mean_deg": self.mean,
            "p95_deg": self.p95,
            "unlike_share": self.unlike_share,
            "unlike_rule": f"some limb > {UNLIKE_LIMB:g} deg or the trunk > {UNLIKE_TRUNK:g} deg",
            "segments": {
                name: {
                    "mean_deg": s.mean,
                    "p95_deg": s.p95,
                    "max_deg": s.max,
                    "worst_source_s": s.worst_source_time,
                }
                for name, s in self.segments.items()
            },
            "worst": [
                {
                    "source_s": w.source_time,
                    "robot_s": w.robot_time,
                    "segment": w.segment,
                    "angle_deg": w.angle,
                }
                for w in self.worst
            ],
            "pelvis": {
                "root_speed_max_m_s": self.root_speed_max,
                "performer_hip_speed_max_m_s": self.performer_hip_speed_max,
                "root_speed_ratio": self.root_speed_ratio,
                "hip_path_m": self.hip_path_length,
                "performer_hip_path_m": self.performer_hip_path_length,
                "path_ratio": self.path_ratio,
                "leg_scale": self.leg_scale,
            },
        }

    def summary(self) -> str:
        """One line: mean / p95, unlike share, the worst segment, root speed and path ratios."""
        worst = max(self.segments.items(), key=lambda item: item[1].mean, default=None)
        worst_text = f", worst {worst[0]} {worst[1].mean:.1f} deg mean" if worst else ""
        return (
            f"Pose: {self.mean:.1f} deg mean, {self.p95:.1f} deg p95 off the performer, "
            f"{self.unlike_share * 100:.0f} % of samples unlike{worst_text}; root "
            f"{self.root_speed_ratio:.1f}x the performer's fastest scaled hip speed, hip path "
            f"{self.path_ratio:.2f}x."
        )


def _ratio(value: float, reference: float) -> float:
    return value / reference if reference > 0.0 else float("inf") if value > 0.0 else 1.0


@dataclass(frozen=True)
class SampledPoints:
    """The robot's and the performer's segment end points at the measure's samples."""

    #: (S,) output rows sampled (every SAMPLE_PERIOD of robot time).
    rows: npt.NDArray[np.intp]
    #: (S,) source (performer) time of each sample [s].
    source_times: FloatArray
    #: point name (``retarget.quality.segments.POINTS`` per side) -> (S, 3) robot positions [m].
    robot: dict[str, FloatArray]
    #: the same names -> (S, 3) performer positions at the same source times [m].
    performer: dict[str, FloatArray]


def sample_points(robot: Robot, motion: Motion, trajectory: Trajectory) -> SampledPoints:
    """The points :func:`measure_pose` compares, every SAMPLE_PERIOD of robot time: the robot's by
    forward kinematics of the output rows, the performer's interpolated at the same source times
    (not yet turned to face the robot's way).

    Raises:
        ConfigurationError: the trajectory has no rows, its joints are not the robot's, or the
            robot's limbs or the performer's legs lack the joints compared.
    """
    if trajectory.sample_count == 0:
        raise ConfigurationError("pose fidelity: the trajectory has no rows")
    theta = joint_columns(robot, trajectory)
    stride = max(1, int(round(SAMPLE_PERIOD / trajectory.control_period)))
    stride = stride if trajectory.control_period > 0 else 1
    rows = np.arange(0, trajectory.sample_count, stride)
    source = trajectory.source_times()[rows]

    points = robot_points(robot)
    missing = sorted({f"{side}_{p}" for side in SIDES for p in POINTS} - set(points), key=str)
    if missing and (robot.hands or any(p in m for m in missing for p in ("hip", "knee", "ankle"))):
        lacking = "arms" if any("shoulder" in m for m in missing) else "legs"
        raise ConfigurationError(
            f"{robot.name}: a robot without {lacking} (no {', '.join(missing[:3])}...): its "
            "segments cannot all be compared with the performer's"
        )
    frames = sorted({p.frame for p in points.values()})
    poses = frame_trajectories(
        robot.model,
        trajectory.base_positions[rows],
        trajectory.base_quaternions[rows],
        theta[rows],
        frames,
    )
    robot_at = {name: poses[p.frame].positions for name, p in points.items()}
    performer_index = performer_points(motion)
    performer_all = interpolate(motion, source)
    performer_at = {name: performer_all[:, j] for name, j in performer_index.items()}

    return SampledPoints(rows=rows, source_times=source, robot=robot_at, performer=performer_at)


def measure_pose(robot: Robot, motion: Motion, trajectory: Trajectory) -> PoseMeasure:
    """Pose fidelity of ``trajectory`` (made for ``robot``) against ``motion`` (module docstring).

    Args:
        robot: the robot the trajectory was made for.
        motion: the performer's motion the trajectory was retargeted from (frame 0 = the
            trajectory's source time 0).
        trajectory: the output trajectory.

    Raises:
        ConfigurationError: the trajectory has no rows, its joints are not the robot's, or the
            robot's limbs or the performer's legs lack the joints compared.
    """
    sampled = sample_points(robot, motion, trajectory)
    rows, source = sampled.rows, sampled.source_times
    robot_at, performer_at = sampled.robot, sampled.performer

    turn = heading(robot_at)[0] - heading(performer_at)[0]
    c, s = np.cos(turn), np.sin(turn)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    robot_dirs = _directions(robot_at)
    performer_dirs = {n: d @ yaw.T for n, d in _directions(performer_at).items()}
    names = tuple(name for name in SEGMENTS if name in robot_dirs)
    angles = np.stack([_angle(robot_dirs[name], performer_dirs[name]) for name in names], axis=1)
    limbs = [i for i, name in enumerate(names) if name != TRUNK]
    unlike = (angles[:, limbs] > UNLIKE_LIMB).any(axis=1)
    if TRUNK in names:
        unlike |= angles[:, names.index(TRUNK)] > UNLIKE_TRUNK

    leg_scale = body_dimensions(robot).leg_length / motion.leg_length()
    root_speed = _fastest(trajectory.base_positions, trajectory.times)
    hip_speed = _fastest(motion.positions(body.PELVIS), motion.times) * leg_scale
    robot_path = _path_length(_mid(robot_at, "hip"))
    performer_path = _path_length(_mid(performer_at, "hip")) * leg_scale

    stats = {}
    for i, name in enumerate(names):
        a = angles[:, i]
        worst_row = int(np.argmax(a))
        stats[name] = SegmentStatistics(
            mean=float(a.mean()),
            p95=float(np.percentile(a, 95)),
            max=float(a[worst_row]),
            worst_source_time=float(source[worst_row]),
        )
    return PoseMeasure(
        sample_count=int(rows.size),
        segments=stats,
        mean=float(angles.mean()),
        p95=float(np.percentile(angles.mean(axis=1), 95)),
        unlike_share=float(unlike.mean()),
        worst=_worst_instants(angles, source, trajectory.times[rows], names),
        root_speed_max=root_speed,
        performer_hip_speed_max=hip_speed,
        hip_path_length=robot_path,
        performer_hip_path_length=performer_path,
        leg_scale=float(leg_scale),
        angles=angles,
        source_times=source,
        robot_times=np.asarray(trajectory.times, dtype=float)[rows],
        names=names,
    )


def interpolate(motion: Motion, source_times: FloatArray) -> FloatArray:
    """(samples, J, 3) the performer's joint positions at the source times, linear in time."""
    frame = np.clip(source_times / motion.frame_period, 0.0, motion.frame_count - 1)
    low = np.minimum(np.floor(frame).astype(np.int64), motion.frame_count - 1)
    high = np.minimum(low + 1, motion.frame_count - 1)
    w = (frame - low)[:, None, None]
    positions = motion.world_positions
    result: FloatArray = positions[low] * (1.0 - w) + positions[high] * w
    return result


def _mid(points: dict[str, FloatArray], point: str) -> FloatArray:
    mid: FloatArray = 0.5 * (points[f"left_{point}"] + points[f"right_{point}"])
    return mid


def heading(points: dict[str, FloatArray]) -> FloatArray:
    """(samples,) facing angle about +Z [rad]: the hips' right-to-left line turned -90 deg."""
    left = points["left_hip"] - points["right_hip"]
    return np.asarray(np.arctan2(-left[:, 0], left[:, 1]), dtype=float)


def _directions(points: dict[str, FloatArray]) -> dict[str, FloatArray]:
    """Segment name -> (samples, 3) unit directions (zero where the segment has no length), for
    the segments whose end points ``points`` has."""
    vectors = {}
    for side in SIDES:
        for limb, (upper, lower) in LIMB_SEGMENTS.items():
            if f"{side}_{lower}" in points and f"{side}_{upper}" in points:
                vectors[f"{side}_{limb}"] = points[f"{side}_{lower}"] - points[f"{side}_{upper}"]
    if all(f"{side}_shoulder" in points for side in SIDES):
        vectors[TRUNK] = _mid(points, "shoulder") - _mid(points, "hip")
    result = {}
    for name, v in vectors.items():
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        result[name] = np.divide(v, norm, out=np.zeros_like(v), where=norm > 0.0)
    return result


def _angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """(samples,) angle between unit directions [deg] (atan2: exact near 0 and 180 deg)."""
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    dot = np.einsum("ij,ij->i", a, b)
    return np.asarray(np.degrees(np.arctan2(cross, dot)), dtype=float)


def _fastest(positions: FloatArray, times: FloatArray) -> float:
    """Largest speed between consecutive samples [m/s] (0 for fewer than two)."""
    p = np.asarray(positions, dtype=float)
    if p.shape[0] < 2:
        return 0.0
    dt = np.diff(np.asarray(times, dtype=float))
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.where(dt > 0.0, dt, np.inf)
    return float(speed.max())


def _path_length(positions: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())


def _worst_instants(
    angles: FloatArray,
    source: FloatArray,
    robot_times: FloatArray,
    names: tuple[str, ...],
) -> tuple[WorstInstant, ...]:
    """The samples with the largest angle, at least ``WORST_SEPARATION`` of source time apart."""
    per_sample = angles.max(axis=1)
    chosen: list[WorstInstant] = []
    for row in np.argsort(-per_sample, kind="stable"):
        if len(chosen) == WORST_COUNT:
            break
        t = float(source[row])
        if any(abs(t - w.source_time) < WORST_SEPARATION for w in chosen):
            continue
        segment = int(np.argmax(angles[row]))
        chosen.append(
            WorstInstant(t, float(robot_times[row]), names[segment], float(angles[row, segment]))
        )
    return tuple(chosen)
