"""Local engine: clips converted by a pool of worker processes on this machine.

The workers are forked from a ``forkserver`` (Linux, macOS; ``spawn`` elsewhere): a clean
single-threaded process, started by :func:`start_worker_server` as early as the command allows,
that imports the pipeline and the writers of the chosen formats once (``PRELOAD``), while the
coordinator loads the robot and plans the clips. A worker then starts in milliseconds instead of
importing for ~1.5 s, and exits without tearing an interpreter down (``spawn`` workers took
~1.3 s to exit, measured 2026-12-22). Nothing is forked from the coordinator itself.

At most one clip per worker is in flight, so when a worker process dies (killed, out of memory, a
crash in native code) the clips that were lost are exactly the ones in flight: the pool is
restarted and those clips are retried one at a time, alone, so that only the clip that kills its
worker on its own is recorded as failed and every other clip goes on.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from retarget.batch.outcome import ClipOutcome
from retarget.batch.worker import ClipTask, convert_clip, describe_error, initialize_worker
from retarget.writers.outputs import output_suffix

#: Start method of the worker processes: ``forkserver`` where the platform has it.
START_METHOD = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
#: Modules the fork server imports once for every worker: the stages, and each format's writer.
PRELOAD = ("retarget.batch.worker", "retarget.pipeline")
FORMAT_MODULES = {
    "csv": "retarget.writers.csv",
    "mcap": "retarget.writers.mcap",
    "rrd": "retarget.writers.rerun",
}
#: How often the coordinator wakes up while waiting for clips [s] (keeps Ctrl-C responsive).
POLL_INTERVAL = 0.5
WORKER_DIED = (
    "the worker process died while converting this clip (killed by a signal, out of memory or "
    "a crash in native code); it died again when retried alone"
)


def start_worker_server(formats: Sequence[str]) -> None:
    """Start the fork server the workers are forked from, importing what they need (no-op with
    ``spawn``, or when it runs already).

    It returns at once: the server imports in the background, beside the coordinator's own work.

    Args:
        formats: the batch's output formats (``rrd:30`` counts as ``rrd``): their writers are
            imported in the server too.
    """
    if START_METHOD != "forkserver":
        return
    from multiprocessing import forkserver

    modules = [*PRELOAD]
    modules += [FORMAT_MODULES[s] for s in map(output_suffix, formats) if s in FORMAT_MODULES]
    context = multiprocessing.get_context(START_METHOD)
    if not isinstance(context, multiprocessing.context.ForkServerContext):
        return
    context.set_forkserver_preload(modules)
    forkserver.ensure_running()


def run_local(
    tasks: Iterable[ClipTask], jobs: int, on_outcome: Callable[[ClipOutcome], None]
) -> None:
    """Convert ``tasks`` with ``jobs`` worker processes, reporting each clip's outcome as it ends.

    Args:
        tasks: the clips to convert.
        jobs: number of worker processes (>= 1).
        on_outcome: called in this process with every clip's outcome, in completion order.

    Raises:
        KeyboardInterrupt, SystemExit: after the workers were stopped (no partial files remain).
    """
    queue = deque(tasks)
    while queue:
        lost = _drain(queue, jobs, on_outcome)
        if len(lost) == 1:
            on_outcome(ClipOutcome.failure(lost[0].clip.name, WORKER_DIED))
            continue
        suspects = deque(lost)
        while suspects:  # alone, a clip that still kills its worker is the culprit
            for culprit in _drain(suspects, 1, on_outcome):
                on_outcome(ClipOutcome.failure(culprit.clip.name, WORKER_DIED))


def _drain(
    queue: deque[ClipTask], workers: int, on_outcome: Callable[[ClipOutcome], None]
) -> list[ClipTask]:
    """Run clips from ``queue`` on a fresh pool until it is empty or the pool breaks.

    Returns:
        The clips in flight when a worker died (empty when the queue was drained).
    """
    context = multiprocessing.get_context(START_METHOD)
    pool = ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(queue))),
        mp_context=context,
        initializer=initialize_worker,
    )
    in_flight: dict[Future[ClipOutcome], ClipTask] = {}
    try:
        while queue or in_flight:
            while queue and len(in_flight) < workers:
                task = queue.popleft()
                in_flight[pool.submit(convert_clip, task)] = task
            done, _ = wait(in_flight, timeout=POLL_INTERVAL, return_when=FIRST_COMPLETED)
            for future in done:
                try:
                    outcome = future.result()
                except BrokenProcessPool:
                    return list(in_flight.values())
                except Exception as error:  # the task could not be sent or its result returned
                    outcome = ClipOutcome.failure(
                        in_flight[future].clip.name, describe_error(error)
                    )
                del in_flight[future]
                on_outcome(outcome)
        return []
    except BaseException:
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Send ``SIGTERM`` to every worker: they discard their temporary files and exit."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        if process.is_alive():
            process.terminate()
