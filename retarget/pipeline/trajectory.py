"""Stage 4: the ``PathSolution`` sampled on the output grid as a ``Trajectory``, and measured.

The solved steps have continuous durations ``T``; the exact motion is sampled every
``output_period`` (``retarget.ik.timing``), then measured against SPEC §5
(``retarget.quality``).
"""

from __future__ import annotations

from retarget.body import BodyTargets
from retarget.errors import ConfigurationError
from retarget.ik.timing import to_trajectory
from retarget.mocap.motion import Motion
from retarget.pipeline.options import RunOptions
from retarget.pipeline.solve import SolvedPath
from retarget.problem import RetargetingProblem
from retarget.quality import PoseMeasure, QualityMetrics, evaluate_trajectory, measure_pose
from retarget.robot import Robot
from retarget.trajectory import Trajectory

#: The pose-fidelity measure, or the reason it was not measured.
PoseOutcome = PoseMeasure | str


def output_period(options: RunOptions, robot: Robot) -> float:
    """The output grid ``T_s`` [s]: ``--output-period``, else the robot's control period."""
    return options.output_period or robot.settings.control_period


def sample_trajectory(
    motion: Motion,
    robot: Robot,
    targets: BodyTargets,
    problem: RetargetingProblem,
    path: SolvedPath,
    options: RunOptions,
    *,
    period: float,
) -> Trajectory:
    """The solved path on the output grid ``k · period`` [s] (rows, task errors, step frames)."""
    return to_trajectory(
        robot.model,
        path.solution,
        control_period=period,
        source_frame_period=targets.frame_period,
        task_levels=path.task_levels(),
        robot_name=robot.name,
        method=options.method,
        metadata={"clip": str(motion.source), "robot_urdf": str(robot.urdf_path)},
        step_frames=path.step_frames(problem),
        resample=True,
    )


def measure_pose_fidelity(robot: Robot, motion: Motion, trajectory: Trajectory) -> PoseOutcome:
    """Pose fidelity of the trajectory against the performer (SPEC §5), or why it cannot be
    measured (a robot without the limbs compared, e.g. a legs-only robot's arms)."""
    try:
        return measure_pose(robot, motion, trajectory)
    except ConfigurationError as error:
        return str(error)


def measure(robot: Robot, trajectory: Trajectory) -> QualityMetrics:
    """The trajectory's quality figures (SPEC §5), contacts detected from the motion itself."""
    return evaluate_trajectory(robot, trajectory, contacts=None)
