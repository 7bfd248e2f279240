"""A run's outputs: which writers run, side by side, and what one failing writer leaves.

Formats (``--format``, comma-separated): ``csv`` (rows every ``T_out``, the whole number of
control periods nearest ``1 / CSV_RATE``: 20 ms on a 5 ms grid; ``csv:HZ`` for another rate,
``csv:all`` for every control-grid sample), ``mcap`` (every control-grid sample), and ``rrd`` (the
rerun recording with the robot, performer and targets at ``DISPLAY_RATE`` Hz and the plots at
``PLOT_RATE`` Hz, each plot interval at its peak), ``rrd:HZ`` (both at ``HZ``) or ``rrd:all``
(every grid sample, step and source frame). The report (``<stem>.report.json``) is always written;
it gives the CSV's grid (``csv_period`` [s]).

The writers can run side by side in threads (``concurrent``: the MCAP's zstd compression, rerun's
chunk encoding and the file writes release the GIL); by default (``CONCURRENT``) they run one
after the other, as measured on the project's 2-core machine under load (2026-12-22, load average
4.5: 0.83 s one after the other against 0.86 s side by side for LAFAN1 -> JVRC-1,
``python benchmarks/writers_lafan.py --all-cores``). Each writer writes a temporary file of the
run's ``OutputSet``. A
writer that raises loses only its own file: the others and the report are published, the report
names the failure (``outputs``), and :class:`OutputsIncompleteError` says which output is missing
and why in one line, after the others are in place. An interruption (Ctrl-C, ``SIGTERM``) still
leaves nothing.
"""

from __future__ import annotations

import functools
import json
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from retarget.errors import ConfigurationError, OutputError, RetargetError
from retarget.writers.atomic import OutputSet

#: The formats of a run by default (what ``retarget run`` and ``retarget batch`` write).
DEFAULT_FORMATS: Final = ("csv", "mcap", "rrd")
FORMAT_NAMES: Final = ("csv", "mcap", "rrd")
#: Rate of the robot, performer and targets in the default recording [Hz]: smooth enough to judge
#: a foot's contact or a fast arm by eye when stepping through; a robot row costs ~19 bytes a
#: joint (its angle, rerun's row id and time). The shipped clips' recordings onto JVRC-1, plots at
#: 10 Hz: 25.4 MB at 25 Hz, 21.8 MB at 15 Hz (``rrd:15`` for the lighter one; kept at 25 Hz by the
#: lead: the 3.6 MB do not meet the 40 MB bar either way, and 15 Hz visibly stutters on a run).
DISPLAY_RATE: Final = 25.0
#: How far a joint of the recording's robot may lag its shown position [rad, or m for a prismatic
#: joint]: a joint's row is left out while it stays in its cell of a grid this fine (the viewer
#: shows its last row): 1 mrad moves a hand ~1 mm; 22 % fewer robot rows on the shipped clips
#: (``rrd:all`` keeps every row).
JOINT_TOLERANCE: Final = 1e-3
#: Rate of the plots in the default recording [Hz]: each 0.2 s drawn at its peak (its least
#: clearance), so a plot of a minute of motion has 300 points and hides no peak; at 10 Hz the
#: shipped clips' recordings are 1.2 MB larger.
PLOT_RATE: Final = 5.0
#: Rate of the CSV's rows by default [Hz]: the rate motion datasets for learning use; the solver
#: still runs on the control grid ``T_s`` (the MCAP has every sample of it, ``csv:all`` too). At
#: the control period (5 ms) the CSVs of the shipped clips are 27 MB, at 20 ms 6.7 MB.
CSV_RATE: Final = 50.0
#: The value of ``rrd:...`` and ``csv:...`` that keeps every sample.
FULL_RATE: Final = "all"
#: Whether the writers of a run run side by side in threads by default (see the module docstring).
CONCURRENT: Final = False


@dataclass(frozen=True)
class OutputFormat:
    """One requested output.

    Attributes:
        name: ``csv``, ``mcap`` or ``rrd`` (also the file suffix).
        rate: for ``rrd``, the display rate [Hz]; for ``csv``, the rate of the rows [Hz]; None for
            every sample; unused for ``mcap``.
        plot_rate: for ``rrd``, the rate of the plots [Hz], None for every sample.
    """

    name: str
    rate: float | None = None
    plot_rate: float | None = None

    @property
    def suffix(self) -> str:
        """File suffix of the output (without the dot)."""
        return self.name


class OutputsIncompleteError(OutputError):
    """One or more writers failed; the other outputs and the report were written.

    Attributes:
        failures: output file name -> one-line reason.
        written: the outputs that were written (kind -> final path).
    """

    def __init__(self, directory: Path, failures: dict[str, str], written: dict[str, Path]):
        self.failures = dict(failures)
        self.written = dict(written)
        missing = "; ".join(f"{name} not written: {reason}" for name, reason in failures.items())
        kept = ", ".join(path.name for path in written.values()) or "nothing"
        super().__init__(f"{directory}: {missing} (written: {kept})")


def parse_format(text: str) -> OutputFormat:
    """``csv``, ``csv:HZ``, ``csv:all``, ``mcap``, ``rrd``, ``rrd:HZ`` or ``rrd:all`` as an
    :class:`OutputFormat`.

    Raises:
        ConfigurationError: an unknown format or a bad rate.
    """
    name, _, rate_text = text.strip().lower().partition(":")
    if name not in FORMAT_NAMES:
        raise ConfigurationError(
            f"unknown output format {text.strip() or '(none)'}; choose from "
            f"{', '.join(FORMAT_NAMES)} (csv:HZ, rrd:HZ or :{FULL_RATE} for the rate)"
        )
    if not rate_text:
        if name == "rrd":
            return OutputFormat(name, DISPLAY_RATE, PLOT_RATE)
        return OutputFormat(name, CSV_RATE) if name == "csv" else OutputFormat(name)
    if name == "mcap":
        raise ConfigurationError(
            f"output format {text.strip()}: the MCAP has every sample (a rate is for csv:HZ or "
            "rrd:HZ)"
        )
    if rate_text == FULL_RATE:
        return OutputFormat(name, None)
    try:
        rate = float(rate_text)
    except ValueError:
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigurationError(
            f"output format {text.strip()}: the rate must be a positive number of Hz or {FULL_RATE}"
        )
    return OutputFormat(name, rate, rate if name == "rrd" else None)


def parse_formats(formats: Sequence[str]) -> tuple[OutputFormat, ...]:
    """Every requested format, checked (see :func:`parse_format`); one per file suffix.

    Raises:
        ConfigurationError: no format, an unknown one, or one file asked for twice.
    """
    parsed = tuple(parse_format(f) for f in formats)
    if not parsed:
        raise ConfigurationError(f"no output format; choose from {', '.join(FORMAT_NAMES)}")
    suffixes = [f.suffix for f in parsed]
    twice = sorted({s for s in suffixes if suffixes.count(s) > 1})
    if twice:
        raise ConfigurationError(f"output format {twice[0]} asked for twice")
    return parsed


def output_suffix(text: str) -> str:
    """File suffix written for format ``text`` (``rrd:50`` -> ``rrd``)."""
    return text.strip().lower().partition(":")[0]


def root_link(robot: Any) -> str:
    """The URDF link attached to the robot's free-flyer (``base_link`` otherwise)."""
    model = robot.model.model
    if robot.model.floating_base and model.njoints > 1:
        for frame in model.frames:
            if frame.parentJoint == 1 and str(frame.type).endswith("BODY"):
                return str(frame.name)
    return "base_link"


def jsonable(value: Any) -> Any:
    """``value`` with numpy arrays and scalars, paths and non-finite floats made JSON-ready."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def describe_failure(error: BaseException) -> str:
    """One line for a writer's failure: a user error as it is, anything else with its type."""
    if isinstance(error, RetargetError):
        return str(error)
    if isinstance(error, OSError) and error.strerror:
        where = f"{error.filename}: " if error.filename else ""
        return f"{where}{error.strerror}"
    return f"{type(error).__name__}: {error}"


def _writers(
    result: Any, robot: Any, formats: Sequence[OutputFormat]
) -> dict[str, Callable[[Path], None]]:
    """The writer of each format, as ``write(path)``.

    Each writer imports its format module itself, in the thread it runs in: the import of rerun
    (~0.4 s) then overlaps the CSV's formatting and the MCAP's compression.
    """
    writers: dict[str, Callable[[Path], None]] = {}
    urdf_path = Path(robot.urdf_path)
    for output in formats:
        if output.name == "csv":
            writers["csv"] = functools.partial(_write_csv, result.trajectory, output.rate)
        elif output.name == "mcap":
            writers["mcap"] = functools.partial(
                _write_mcap, result.trajectory, urdf_path, root_link(robot)
            )
        elif output.name == "rrd":
            writers["rrd"] = functools.partial(
                _write_recording,
                result.trajectory,
                result.targets,
                urdf_path,
                output.rate,
                _pose_errors(result),
                getattr(result, "self_collision", None),
                output.plot_rate,
            )
    return writers


def csv_every(trajectory: Any, rate: float | None) -> int:
    """Control-grid samples per CSV row at ``rate`` [Hz] (None: 1, every sample)."""
    from retarget.writers.csv import rows_every

    return rows_every(float(trajectory.control_period), rate)


def _write_csv(trajectory: Any, rate: float | None, path: Path) -> None:
    """The CSV (SPEC section 4), rows at ``rate`` [Hz] (None: every control-grid sample)."""
    from retarget.writers.csv import write_csv

    write_csv(trajectory, path, every=csv_every(trajectory, rate))


def _write_mcap(trajectory: Any, urdf_path: Path, link: str, path: Path) -> None:
    """The MCAP with the URDF on ``/robot_description`` and ``world -> link`` on ``/tf``."""
    from retarget.writers.mcap import write_mcap

    text = urdf_path.read_text(encoding="utf-8", errors="replace")
    write_mcap(trajectory, path, urdf_text=text, root_link=link)


def _pose_errors(result: Any) -> tuple[Any, dict[str, Any]] | None:
    """The run's pose-fidelity angles per segment, for the recording (None: not measured)."""
    pose = getattr(result, "pose", None)
    if pose is None or isinstance(pose, str):
        return None
    return pose.robot_times, {name: pose.angles[:, i] for i, name in enumerate(pose.names)}


def _write_recording(
    trajectory: Any,
    targets: Any,
    urdf_path: Path,
    rate: float | None,
    pose_errors: tuple[Any, dict[str, Any]] | None,
    self_collision: Any,
    plot_rate: float | None,
    path: Path,
) -> None:
    """The rerun recording with the robot, performer and targets at ``rate`` [Hz] (None: all),
    the plots at ``plot_rate`` [Hz] (None: all), the pose errors against the performer where
    they were measured, and the self-collision check
    (``retarget.quality.capsule_check.CapsuleContacts``, None: not checked)."""
    from retarget.writers.rerun import write_recording

    write_recording(
        trajectory,
        path,
        urdf_path=urdf_path,
        targets=targets,
        application_id="retarget",
        display_rate=rate,
        pose_errors=pose_errors,
        self_collision=self_collision,
        plot_rate=plot_rate,
        joint_tolerance=None if rate is None else JOINT_TOLERANCE,
    )


def write_outputs(
    result: Any,
    robot: Any,
    output_dir: Path,
    stem: str,
    formats: Sequence[str],
    *,
    outputs: OutputSet | None = None,
    concurrent: bool = CONCURRENT,
) -> dict[str, Path]:
    """Write the chosen formats of a retargeting and its report into ``output_dir``.

    Args:
        result: the ``retarget.pipeline.RetargetResult`` (trajectory, targets, report, timings);
            its report gets ``timings_s`` (``write``: all writers, ``write_<format>``: each
            writer's own time [s]) and ``outputs`` (format -> ``ok`` or the failure).
        robot: the ``retarget.robot.Robot`` (URDF for the MCAP and the recording).
        output_dir: the folder the files go to.
        stem: file name stem (``<stem>.csv``, ...).
        formats: see :func:`parse_format`.
        outputs: the run's ``OutputSet`` if it already made one (it checked the folder).
        concurrent: run the writers side by side in threads (False: one after the other, in this
            thread).

    Returns:
        Kind (``csv``, ``mcap``, ``rrd``, ``report``) -> final path of every written file.

    Raises:
        ConfigurationError: a bad format (nothing written).
        OutputsIncompleteError: a writer failed; the other outputs and the report are written.
        OutputError: the folder cannot be written (nothing written).
    """
    chosen = parse_formats(formats)
    writers = _writers(result, robot, chosen)
    written: dict[str, Path] = {}
    failures: dict[str, str] = {}
    started = time.perf_counter()
    out = outputs if outputs is not None else OutputSet(output_dir)
    with out:
        names = {kind: f"{stem}.{kind}" for kind in writers}
        paths = {kind: out.path(name) for kind, name in names.items()}
        seconds: dict[str, float] = {}

        def timed(kind: str) -> BaseException | None:
            begin = time.perf_counter()
            try:
                writers[kind](paths[kind])
            except Exception as error:  # one writer's failure must not lose the other outputs
                return error
            finally:
                seconds[kind] = time.perf_counter() - begin
            return None

        if concurrent and len(writers) > 1:
            with ThreadPoolExecutor(max_workers=len(writers), thread_name_prefix="writer") as pool:
                futures = {kind: pool.submit(timed, kind) for kind in writers}
                errors = {kind: future.result() for kind, future in futures.items()}
        else:
            errors = {kind: timed(kind) for kind in writers}
        for kind, error in errors.items():
            if error is None:
                written[kind] = out.final_path(names[kind])
            else:
                out.drop(names[kind])
                failures[names[kind]] = describe_failure(error)
        result.timings["write"] = time.perf_counter() - started
        result.timings.update({f"write_{kind}": value for kind, value in seconds.items()})
        result.report["timings_s"] = dict(result.timings)
        for output in chosen:
            if output.name == "csv":
                every = csv_every(result.trajectory, output.rate)
                result.report["csv_period"] = every * float(result.trajectory.control_period)
        result.report["outputs"] = {
            kind: "ok" if errors[kind] is None else f"failed: {failures[names[kind]]}"
            for kind in writers
        }
        report_name = f"{stem}.report.json"
        out.path(report_name).write_text(
            json.dumps(jsonable(result.report), indent=2) + "\n", encoding="utf-8"
        )
        written["report"] = out.final_path(report_name)
    if failures:
        raise OutputsIncompleteError(Path(output_dir), failures, written)
    return written


__all__ = [
    "DEFAULT_FORMATS",
    "CONCURRENT",
    "CSV_RATE",
    "DISPLAY_RATE",
    "JOINT_TOLERANCE",
    "PLOT_RATE",
    "FORMAT_NAMES",
    "OutputFormat",
    "OutputsIncompleteError",
    "csv_every",
    "describe_failure",
    "jsonable",
    "output_suffix",
    "parse_format",
    "parse_formats",
    "root_link",
    "write_outputs",
]
