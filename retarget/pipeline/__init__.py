"""One clip end to end, one module per stage:

BVH -> ``Motion`` (``retarget.mocap``) -> ``BodyTargets`` (:mod:`.targets`) ->
``RetargetingProblem`` -> ``PathSolution`` (:mod:`.solve`) -> ``Trajectory`` and
``QualityMetrics`` (:mod:`.trajectory`) -> files (:mod:`.outputs`).

:mod:`.options` holds the run options, :mod:`.report` the report, :mod:`.run` the stages in
order. Data flows one way; the writers see only the finished :class:`~retarget.trajectory.Trajectory`.
"""

from retarget.pipeline.hard_tasks import HardTaskCheck, HardTaskFailure, check_hard_tasks
from retarget.pipeline.inputs import load_run_motion, load_run_robot
from retarget.pipeline.options import RunOptions
from retarget.pipeline.outputs import root_link, write_outputs
from retarget.pipeline.report import build_report, format_summary, jsonable, report_json
from retarget.pipeline.result import RetargetResult
from retarget.pipeline.run import retarget_motion, retarget_targets, run_clip
from retarget.pipeline.solve import SolvedPath, settle, solve_problem, solver_settings
from retarget.pipeline.targets import (
    body_targets,
    single_joint_axis,
    upper_body_within_joints,
    whole_clip,
)

__all__ = [
    "HardTaskCheck",
    "HardTaskFailure",
    "RetargetResult",
    "RunOptions",
    "SolvedPath",
    "body_targets",
    "build_report",
    "check_hard_tasks",
    "format_summary",
    "jsonable",
    "load_run_motion",
    "load_run_robot",
    "report_json",
    "retarget_motion",
    "retarget_targets",
    "root_link",
    "run_clip",
    "settle",
    "single_joint_axis",
    "solve_problem",
    "solver_settings",
    "upper_body_within_joints",
    "whole_clip",
    "write_outputs",
]
