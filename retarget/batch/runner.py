"""``retarget batch``: plan the clips of a library, run them on an engine, write the summary."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from types import FrameType

from retarget import __version__
from retarget.batch.cleanup import remove_leftovers
from retarget.batch.discovery import ClipReader, LibraryClip, find_clips
from retarget.batch.fingerprint import (
    Fingerprint,
    code_sha256,
    file_sha256,
    files_sha256,
    is_up_to_date,
    options_sha256,
    read_report,
)
from retarget.batch.local import start_worker_server
from retarget.batch.outcome import ClipOutcome
from retarget.batch.summary import CSV_NAME, JSON_NAME, BatchSummary
from retarget.batch.worker import ClipTask
from retarget.errors import ConfigurationError, MappingFileError
from retarget.pipeline import RunOptions, load_run_robot
from retarget.writers.atomic import OutputSet, TerminatedError
from retarget.writers.outputs import DEFAULT_FORMATS, parse_formats

ENGINES: tuple[str, ...] = ("local", "ray")


def run_batch(
    mocap_dir: Path,
    output_dir: Path,
    options: RunOptions,
    *,
    formats: Sequence[str] = DEFAULT_FORMATS,
    jobs: int | None = None,
    engine: str = "local",
    address: str | None = None,
    readers: Mapping[str, ClipReader] | None = None,
    progress: bool | None = None,
    timeout: float | None = None,
) -> BatchSummary:
    """Retarget every clip below ``mocap_dir`` onto one robot, in parallel and resumably.

    Each clip's outputs (what ``retarget run`` writes) go to ``output_dir`` under the clip's
    relative folder. Clips whose outputs are complete and were made from the same clip bytes,
    options and robot files are skipped. A clip that fails (bad file, solver error, its worker
    process killed) is recorded with its error and the others go on. At the end
    ``output_dir/batch.json`` and ``output_dir/batch.csv`` list every clip.

    The local workers are forked from a fork server (``spawn`` where there is none,
    ``retarget.batch.local``): a script that calls this function must do so under
    ``if __name__ == "__main__":`` (as for any ``multiprocessing`` program).

    Args:
        mocap_dir: the library's root folder (searched recursively).
        output_dir: where the outputs go (created if missing).
        options: run options, the same for every clip.
        formats: output formats (``retarget.writers.outputs.parse_format``; the report is always
            written).
        jobs: local worker processes, or the CPUs of the Ray instance started when ``address``
            is None (default: every core this process may use).
        engine: ``local`` (a process pool) or ``ray``.
        address: Ray cluster address (``engine="ray"`` only; ``None`` starts a local Ray).
        readers: file suffix -> reader (default ``retarget.batch.discovery.CLIP_READERS``).
        progress: show the overall progress bar (default: when stderr is a terminal).
        timeout: per-clip limit on reading and solving [s]; a clip over it fails with a
            "timed out" error and leaves no output (None: no limit).

    Returns:
        The summary (``.text`` for the terminal, ``.all_succeeded`` for the exit status).

    Raises:
        ConfigurationError: bad jobs, engine, address or formats; no clips; Ray missing.
        RetargetError: the robot or the mapping file cannot be used (nothing is converted).
        KeyboardInterrupt, SystemExit: Ctrl-C or ``SIGTERM``; workers are stopped, no partial file
            is left, and ``batch.json``/``batch.csv`` record the clips not done as ``interrupted``.
    """
    started = time.perf_counter()
    workers = _check_arguments(formats, jobs, engine, address)
    if engine == "local":
        start_worker_server(formats)  # imports for the workers while the robot loads here
    if timeout is not None and not timeout > 0:
        raise ConfigurationError(f"--timeout must be > 0 s, got {timeout:g}")
    output_dir = Path(output_dir).resolve()
    clips = find_clips(Path(mocap_dir), readers, exclude=output_dir)
    show_progress = sys.stderr.isatty() if progress is None else progress
    options, fingerprint_of = prepare(options, show_notes=show_progress)
    OutputSet(output_dir)  # checks the folder can be made and written before any work
    tasks, outcomes = plan(
        clips, output_dir, options, tuple(formats), fingerprint_of, timeout=timeout
    )
    settings = {
        "library": str(Path(mocap_dir).resolve()),
        "robot": options.robot,
        "options": options.signature(),
        "formats": list(formats),
        "version": __version__,
        "timeout_s": timeout,
    }

    def summary() -> BatchSummary:
        rows = tuple(
            outcomes.get(c.name) or ClipOutcome(c.name, "interrupted", error="not finished")
            for c in clips
        )
        jobs_used = workers if engine == "local" else 0
        seconds = time.perf_counter() - started
        return BatchSummary(rows, output_dir, seconds, engine, jobs_used, settings)

    try:
        with _progress_bar(tasks, show_progress) as record, _sigterm_raises():

            def on_outcome(outcome: ClipOutcome) -> None:
                outcomes[outcome.clip] = outcome
                record(outcome)

            _run_engine(engine, tasks, workers, address, on_outcome)
    except (KeyboardInterrupt, SystemExit):
        remove_leftovers(tasks)
        write_summary(summary())
        raise
    remove_leftovers(tasks)
    result = summary()
    write_summary(result)
    return result


def plan(
    clips: Sequence[LibraryClip],
    output_dir: Path,
    options: RunOptions,
    formats: tuple[str, ...],
    fingerprint_of: Callable[[LibraryClip], Fingerprint],
    *,
    timeout: float | None = None,
) -> tuple[list[ClipTask], dict[str, ClipOutcome]]:
    """Split the clips into work to do and outcomes known already (up to date, or unusable).

    Args:
        clips: the library's clips.
        output_dir: the batch's output root.
        options: run options (paths resolved).
        formats: output formats.
        fingerprint_of: a clip's fingerprint.
        timeout: per-clip time limit given to the tasks [s] (None: none).

    Returns:
        The tasks to run, and clip name -> outcome for clips that need no run: ``skipped`` (with
        the figures of their existing report) or ``failed`` (unreadable, or an output name that
        another clip of the same folder already uses).
    """
    tasks: list[ClipTask] = []
    known: dict[str, ClipOutcome] = {}
    owners: dict[Path, str] = {}
    for clip in clips:
        target = clip.output_dir(output_dir)
        stem = target / clip.source.stem
        if stem in owners:
            known[clip.name] = ClipOutcome.failure(
                clip.name,
                f"{clip.source}: its outputs would overwrite those of {owners[stem]}; "
                "rename one of the two clips",
            )
            continue
        owners[stem] = clip.name
        try:
            fingerprint = fingerprint_of(clip)
        except OSError as error:
            known[clip.name] = ClipOutcome.failure(
                clip.name, f"{clip.source}: cannot read the clip ({error.strerror or error})"
            )
            continue
        report_path = target / f"{clip.source.stem}.report.json"
        if is_up_to_date(report_path, fingerprint, formats):
            report = read_report(report_path) or {}
            seconds = report.get("batch", {}).get("seconds")
            known[clip.name] = ClipOutcome.from_report(clip.name, "skipped", report, seconds)
            continue
        tasks.append(ClipTask(clip, target, options, formats, fingerprint, timeout))
    return tasks, known


def write_summary(summary: BatchSummary) -> None:
    """Write ``batch.json`` and ``batch.csv`` into the summary's output folder, atomically."""
    with OutputSet(summary.output_dir) as outputs:
        summary.write(outputs.path(JSON_NAME), outputs.path(CSV_NAME))


def default_jobs() -> int:
    """Every core this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _check_arguments(
    formats: Sequence[str], jobs: int | None, engine: str, address: str | None
) -> int:
    """Validate the batch's own arguments; returns the number of local workers."""
    if engine not in ENGINES:
        raise ConfigurationError(f"--engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if address is not None and engine != "ray":
        raise ConfigurationError("--address is for --engine ray; add --engine ray or drop it")
    parse_formats(formats)
    if jobs is not None and jobs < 1:
        raise ConfigurationError(f"-j/--jobs must be at least 1, got {jobs}")
    if engine == "ray":
        from retarget.batch.ray_engine import import_ray

        import_ray()  # fail before any work when Ray is missing
    return jobs if jobs is not None else default_jobs()


def prepare(
    options: RunOptions, *, show_notes: bool = False
) -> tuple[RunOptions, Callable[[LibraryClip], Fingerprint]]:
    """Load the robot once here (a bad robot stops the command), resolve paths, hash settings.

    Args:
        options: the run options as given.
        show_notes: print what robot detection chose to stderr.

    Returns:
        The options with absolute paths (workers may run elsewhere), and a clip's fingerprint.
    """
    notes: list[str] = []
    robot = load_run_robot(options, report=notes.append)
    if show_notes:
        for note in notes:
            print(note, file=sys.stderr)
    if Path(options.robot).exists():
        options = replace(options, robot=str(Path(options.robot).resolve()))
    mapping = options.mapping_file
    if mapping is not None:
        if not Path(mapping).is_file():
            raise MappingFileError(mapping, "no such mapping file; check --mapping")
        options = replace(options, mapping_file=Path(mapping).resolve())
    robot_hash = files_sha256([robot.urdf_path, robot.settings.source, options.mapping_file])
    options_hash = options_sha256(options.signature(), f"{__version__}+{code_sha256()}")

    def fingerprint_of(clip: LibraryClip) -> Fingerprint:
        return Fingerprint(clip=file_sha256(clip.source), options=options_hash, robot=robot_hash)

    return options, fingerprint_of


def _run_engine(
    engine: str,
    tasks: list[ClipTask],
    workers: int,
    address: str | None,
    on_outcome: Callable[[ClipOutcome], None],
) -> None:
    if not tasks:
        return
    # longest first (file size ~ frames): the last clips to finish are short ones, so no worker
    # idles long at the end (longest-processing-time-first scheduling)
    tasks = sorted(tasks, key=lambda task: task.clip.source.stat().st_size, reverse=True)
    if engine == "ray":
        from retarget.batch.ray_engine import run_ray

        run_ray(tasks, address, on_outcome, num_cpus=workers)
    else:
        from retarget.batch.local import run_local

        run_local(tasks, workers, on_outcome)


@contextmanager
def _progress_bar(
    tasks: Sequence[ClipTask], enabled: bool
) -> Iterator[Callable[[ClipOutcome], None]]:
    """One bar for the whole batch over source frames (rate, ETA), with clips done and failures.

    The total is the frames the clips' headers announce (a clip whose reader cannot tell counts
    as the mean of the others); a clip advances the bar by that count when it ends, ok or not.
    """
    if not enabled or not tasks:
        yield lambda _outcome: None
        return
    from tqdm import tqdm

    counts = {task.clip.name: task.clip.frame_count() for task in tasks}
    known = [c for c in counts.values() if c is not None]
    fallback = round(sum(known) / len(known)) if known else 1
    expected = {name: count if count is not None else fallback for name, count in counts.items()}
    bar = tqdm(
        total=sum(expected.values()),
        unit="frame",
        desc="retarget batch",
        dynamic_ncols=True,
    )
    done = 0
    failed = 0

    def record(outcome: ClipOutcome) -> None:
        nonlocal done, failed
        done += 1
        if not outcome.succeeded:
            failed += 1
            bar.write(f"failed: {outcome.clip}: {outcome.error}", file=sys.stderr)
        bar.set_postfix_str(f"{done}/{len(tasks)} clips, {failed} failed", refresh=False)
        bar.update(expected.get(outcome.clip, 0))

    try:
        yield record
    finally:
        bar.close()


@contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the batch runs, ``SIGTERM`` raises ``TerminatedError`` so it stops like Ctrl-C."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise TerminatedError(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
