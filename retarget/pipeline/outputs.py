"""Stage 5: the ``Trajectory`` (and the report) written as files, all or nothing.

Outputs are written through :class:`~retarget.writers.atomic.OutputSet`: a failed or interrupted
run leaves no file behind. The writers see only the finished trajectory.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from retarget.pipeline.report import report_json
from retarget.pipeline.result import RetargetResult
from retarget.robot import Robot
from retarget.writers.atomic import OutputSet
from retarget.writers.csv import write_csv
from retarget.writers.mcap import write_mcap


def write_outputs(
    result: RetargetResult,
    robot: Robot,
    output_dir: Path,
    stem: str,
    formats: Sequence[str],
    *,
    outputs: OutputSet | None = None,
) -> dict[str, Path]:
    """Write the chosen formats and the report, all or nothing.

    Args:
        result: the retargeting's trajectory, targets and report.
        robot: the robot (its URDF goes into the MCAP and the recording).
        output_dir: the directory the files go in.
        stem: file name stem (``<stem>.csv``, ``.mcap``, ``.rrd``, ``.report.json``).
        formats: which of ``csv``, ``mcap``, ``rrd`` to write.
        outputs: an ``OutputSet`` already opened on ``output_dir`` (None: one is opened here).

    Returns:
        format (and ``report``) -> the file written.
    """
    written: dict[str, Path] = {}
    t0 = time.perf_counter()
    out = outputs if outputs is not None else OutputSet(output_dir)
    with out:
        if "csv" in formats:
            write_csv(result.trajectory, out.path(f"{stem}.csv"))
            written["csv"] = output_dir / f"{stem}.csv"
        if "mcap" in formats:
            write_mcap(
                result.trajectory,
                out.path(f"{stem}.mcap"),
                urdf_text=Path(robot.urdf_path).read_text(encoding="utf-8", errors="replace"),
                root_link=root_link(robot),
            )
            written["mcap"] = output_dir / f"{stem}.mcap"
        if "rrd" in formats:
            from retarget.writers.rerun import write_recording  # rerun: heavy, only when asked

            write_recording(
                result.trajectory,
                out.path(f"{stem}.rrd"),
                urdf_path=Path(robot.urdf_path),
                targets=result.targets,
                application_id="retarget",
            )
            written["rrd"] = output_dir / f"{stem}.rrd"
        result.timings["write"] = time.perf_counter() - t0
        result.report["timings_s"] = dict(result.timings)
        report_path = out.path(f"{stem}.report.json")
        report_path.write_text(report_json(result.report))
        written["report"] = output_dir / f"{stem}.report.json"
    return written


def root_link(robot: Robot) -> str:
    """The URDF link the free-flyer carries (the recordings' root), else ``base_link``."""
    model = robot.model.model
    if robot.model.floating_base and model.njoints > 1:
        # the first body frame attached to the free-flyer joint
        for frame in model.frames:
            if frame.parentJoint == 1 and str(frame.type).endswith("BODY"):
                return str(frame.name)
    return "base_link"
