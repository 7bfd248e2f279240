"""Ray engine: the same clip work as the local pool, as Ray tasks on a local or remote cluster.

Every clip is one task (one CPU). Ray keeps its worker processes between tasks, so each worker
loads a robot once (``retarget.batch.worker.loaded_robot``). Tasks are not retried: a worker that
dies makes its clip fail, the others go on. On a multi-node cluster, ``retarget`` must be installed
on every node and the library and output folders must be on a file system every node sees.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from typing import Any

from retarget.batch.outcome import ClipOutcome
from retarget.batch.worker import ClipTask, convert_clip
from retarget.errors import ConfigurationError

_ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")
#: How often the coordinator wakes up while waiting for clips [s].
POLL_INTERVAL = 0.5


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        ConfigurationError: Ray is not installed (with the command that installs it).
    """
    try:
        import ray
    except ImportError as error:
        raise ConfigurationError(
            "--engine ray needs Ray, which is not installed; run pip install 'retarget[ray]' "
            "or use --engine local"
        ) from error
    return ray


def run_ray(
    tasks: Iterable[ClipTask],
    address: str | None,
    on_outcome: Callable[[ClipOutcome], None],
    *,
    num_cpus: int | None = None,
) -> None:
    """Convert ``tasks`` as Ray tasks, reporting each clip's outcome as it ends.

    Uses the Ray instance this process is already connected to; otherwise connects to ``address``
    (e.g. ``"auto"`` or ``"ray://head:10001"``) or, when it is ``None``, starts a local instance,
    and disconnects at the end.

    Args:
        tasks: the clips to convert.
        address: Ray cluster address, or ``None``.
        on_outcome: called in this process with every clip's outcome, in completion order.
        num_cpus: CPUs of a local instance started here (``-j``; None: every core); unused when
            connecting to a running cluster.

    Raises:
        ConfigurationError: Ray is not installed or the cluster cannot be reached.
        KeyboardInterrupt, SystemExit: after the remaining tasks were cancelled.
    """
    ray = import_ray()
    connected_here = not ray.is_initialized()
    if connected_here:
        try:
            ray.init(
                address=address,
                num_cpus=num_cpus if address is None else None,
                include_dashboard=False,
                log_to_driver=False,
            )
        except (ConnectionError, RuntimeError, ValueError) as error:
            raise ConfigurationError(
                f"cannot connect to the Ray cluster at {address!r} ({error}); "
                "check --address or start the cluster with `ray start --head`"
            ) from error
    remote_convert = ray.remote(num_cpus=1, max_retries=0)(convert_clip)
    pending: dict[Any, ClipTask] = {}
    try:
        for task in tasks:
            pending[remote_convert.remote(task)] = task
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_INTERVAL)
            for ref in done:
                task = pending.pop(ref)
                on_outcome(_outcome(ray, ref, task))
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if connected_here:
            ray.shutdown()


def _outcome(ray: Any, ref: Any, task: ClipTask) -> ClipOutcome:
    """The task's outcome; a Ray failure (worker died, task cancelled) is the clip's failure."""
    try:
        outcome: ClipOutcome = ray.get(ref)
    except ray.exceptions.RayError as error:
        first_line = _ANSI_ESCAPE.sub("", str(error)).strip().splitlines()[:1]
        return ClipOutcome.failure(
            task.clip.name, f"Ray: {type(error).__name__}: {''.join(first_line)}"
        )
    return outcome
