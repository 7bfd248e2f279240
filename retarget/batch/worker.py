"""The work of one clip, as run inside a worker process (local pool or Ray).

A worker loads each robot once (:func:`loaded_robot` keeps it for the worker's lifetime) and then
converts clip after clip with the single-clip pipeline (``retarget_motion`` + ``write_outputs``), so
a batch writes exactly what ``retarget run`` writes. Every error of a clip becomes a failed
:class:`~retarget.batch.outcome.ClipOutcome`; it never escapes to stop the other clips.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from retarget.batch.discovery import LibraryClip
from retarget.batch.fingerprint import REPORT_KEY, Fingerprint
from retarget.batch.outcome import ClipOutcome
from retarget.errors import RetargetError

#: Robots loaded in this process: (robot, velocity scale) -> ``retarget.robot.Robot``.
_ROBOTS: dict[tuple[str, float], Any] = {}


class ClipTimeoutError(RetargetError):
    """A clip took longer than the batch's ``--timeout`` (its outputs are not written)."""


@dataclass(frozen=True)
class ClipTask:
    """Everything a worker needs to convert one clip (picklable).

    Attributes:
        clip: the clip and its reader.
        output_dir: the folder its outputs go to.
        options: ``retarget.pipeline.RunOptions``.
        formats: output formats (the report is always written).
        fingerprint: the hashes to store in the report, for resuming.
        timeout: time limit of the clip's reading and solving [s] (None: no limit).
    """

    clip: LibraryClip
    output_dir: Path
    options: Any
    formats: tuple[str, ...]
    fingerprint: Fingerprint
    timeout: float | None = None

    @property
    def stem(self) -> str:
        """Output file name stem (the clip's file name without its suffix)."""
        return self.clip.source.stem


def initialize_worker() -> None:
    """Pool initializer: leave Ctrl-C to the coordinating process.

    The coordinator stops workers with ``SIGTERM``, which the pipeline's atomic writer turns into a
    clean discard of temporary files.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def loaded_robot(options: Any) -> Any:
    """The robot of ``options``, loaded on first use in this process and kept."""
    from retarget.pipeline import load_run_robot

    key = (str(options.robot), float(options.velocity_scale))
    robot = _ROBOTS.get(key)
    if robot is None:
        robot = load_run_robot(options)
        _ROBOTS[key] = robot
    return robot


def convert_clip(task: ClipTask) -> ClipOutcome:
    """Retarget one clip and write its outputs; any error becomes a failed outcome.

    Args:
        task: the clip, options and fingerprint.

    Returns:
        ``ok`` with the report's figures, or ``failed`` with a one-line error.
    """
    from retarget.pipeline import retarget_motion, write_outputs

    started = time.perf_counter()
    try:
        robot = loaded_robot(task.options)  # once per worker: not part of the clip's time limit
        deadline = None if task.timeout is None else time.perf_counter() + task.timeout
        motion = task.clip.reader.read(task.clip.source, task.options)
        result = retarget_motion(
            motion, robot, task.options, progress=_watchdog(task, deadline) if deadline else None
        )
        result.report[REPORT_KEY] = {
            "clip": task.clip.name,
            "fingerprint": task.fingerprint.as_dict(),
            "formats": list(task.formats),  # their rates too: csv (every 20 ms) is not csv:all
            "seconds": time.perf_counter() - started,
        }
        write_outputs(result, robot, task.output_dir, task.stem, task.formats)
    except Exception as error:  # one clip's failure, whatever it is, must not stop the batch
        return ClipOutcome.failure(task.clip.name, describe_error(error), _since(started))
    return ClipOutcome.from_report(task.clip.name, "ok", result.report, _since(started))


def _watchdog(task: ClipTask, deadline: float) -> Callable[[int, int], None]:
    """A solver progress callback that stops the clip once ``deadline`` (perf_counter) passed."""

    def check(done: int, total: int) -> None:
        if done < total and time.perf_counter() > deadline:
            raise ClipTimeoutError(
                f"{task.clip.source}: timed out after {task.timeout:g} s, at IK step {done:,} of "
                f"{total:,}; allow more with --timeout"
            )

    return check


def describe_error(error: BaseException) -> str:
    """One line for the batch table: a user error as it is, anything else with its type."""
    if isinstance(error, RetargetError):
        return str(error)
    return f"internal error {type(error).__name__}: {error}"


def _since(started: float) -> float:
    return time.perf_counter() - started
