"""All-or-nothing output: a set of files that appear together, or not at all.

Every writer writes to a temporary file next to its final name (same directory, so the final
``os.replace`` is an atomic rename on the same file system). When the ``with`` block ends normally
the temporary files are flushed to disk and renamed into place; when it ends by an exception,
``KeyboardInterrupt`` or ``SIGTERM`` they are deleted. A failed or interrupted run therefore leaves
no partial file and never clobbers the previous outputs of the same name. One output can be
given up alone (:meth:`OutputSet.drop`, a writer that failed) without losing the others; an older
file of its name is then removed with the publishing, so the folder never mixes two runs.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

from retarget.errors import OutputError


class TerminatedError(SystemExit):
    """Raised inside the ``with`` block when the process receives ``SIGTERM`` (exit status 143)."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise TerminatedError(128 + signum)


class OutputSet:
    """A context manager that publishes its output files together on success.

    Example::

        with OutputSet(Path("out/clip")) as outputs:
            write_csv(trajectory, outputs.path("clip.csv"))
            write_mcap(trajectory, outputs.path("clip.mcap"))
        # both files exist now, or neither does (and the exception propagates)

    While the block runs, ``SIGTERM`` is turned into a ``TerminatedError`` (a ``SystemExit``) so the
    temporary files are removed as for ``KeyboardInterrupt`` (only when entered in the main thread).

    Args:
        directory: directory the outputs go to; created (with its parents) if missing.

    Raises:
        OutputError: the directory cannot be created or written.
    """

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self._temporary: dict[str, Path] = {}
        self._asked = 0  # temporary names handed out (unique even after a drop)
        self._dropped: list[str] = []  # given up: an older file of that name goes on publishing
        self._previous_handler: Any = None
        self._handler_installed = False
        #: directories this set created (deepest first), removed again if the set is abandoned
        self._created: list[Path] = []
        missing = self.directory
        while not missing.exists() and missing != missing.parent:
            self._created.append(missing)
            missing = missing.parent
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            reason = error.strerror or type(error).__name__
            raise OutputError(
                f"{self.directory}: cannot create the output directory ({reason}); "
                "choose another one with -o"
            ) from error
        if not os.access(self.directory, os.W_OK | os.X_OK):
            raise OutputError(
                f"{self.directory}: the output directory is not writable; "
                "choose another one with -o"
            )

    def path(self, final_name: str) -> Path:
        """Temporary path to write the output called ``final_name`` to.

        The temporary name keeps the final suffix (some writers look at it) and is hidden
        (leading dot), unique per process and per output.

        Args:
            final_name: file name (no directory part) the output gets on success.

        Returns:
            The temporary path, in ``directory``.

        Raises:
            ValueError: ``final_name`` contains a directory part or was asked for twice.
        """
        if Path(final_name).name != final_name or final_name in ("", ".", ".."):
            raise ValueError(f"output name must be a plain file name, got {final_name!r}")
        if final_name in self._temporary:
            raise ValueError(f"output {final_name!r} requested twice")
        stem, suffix = os.path.splitext(final_name)
        temporary = self.directory / f".{stem}.partial-{os.getpid()}-{self._asked}{suffix}"
        self._asked += 1
        self._temporary[final_name] = temporary
        return temporary

    def drop(self, final_name: str) -> None:
        """Give up one output (its writer failed): its temporary file is removed now and it is
        left out when the set is published; the other outputs are not affected. A file of that
        name from an earlier run is removed when the set is published (it would not match the
        new outputs), and kept if the set is abandoned.

        Raises:
            KeyError: ``final_name`` was never asked for with :meth:`path`.
        """
        temporary = self._temporary.pop(final_name)
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        self._dropped.append(final_name)

    def final_path(self, final_name: str) -> Path:
        """Where ``final_name`` will be once the set is published."""
        return self.directory / final_name

    def __enter__(self) -> OutputSet:
        if threading.current_thread() is threading.main_thread():
            self._previous_handler = signal.signal(signal.SIGTERM, _raise_terminated)
            self._handler_installed = True
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        # A SIGTERM while publishing or discarding must not cut that short: hold it until the
        # files are all in place (or all gone), then act on it.
        held: list[int] = []
        if self._handler_installed:
            signal.signal(signal.SIGTERM, lambda signum, frame: held.append(signum))
        try:
            if exc_type is None:
                try:
                    self._publish()
                except BaseException:
                    self._discard()
                    raise
            else:
                self._discard()
        finally:
            if self._handler_installed:
                signal.signal(signal.SIGTERM, self._previous_handler)
                self._handler_installed = False
        if held and exc_type is None:
            raise TerminatedError(128 + held[0])

    def _publish(self) -> None:
        """Flush every written temporary file to disk, then rename them all into place."""
        written = {name: tmp for name, tmp in self._temporary.items() if tmp.exists()}
        try:
            for temporary in written.values():
                _fsync(temporary)
            for name, temporary in written.items():
                os.replace(temporary, self.directory / name)
            for name in self._dropped:
                with contextlib.suppress(FileNotFoundError):
                    (self.directory / name).unlink()
        except OSError as error:
            self._discard()
            reason = error.strerror or type(error).__name__
            raise OutputError(
                f"{self.directory}: cannot put the outputs in place ({reason}); "
                "check the directory and free space"
            ) from error

    def _discard(self) -> None:
        """Remove every temporary file (ignoring the ones never created), then the directories
        this set created if nothing else was put in them."""
        for temporary in self._temporary.values():
            try:
                temporary.unlink()
            except FileNotFoundError:
                pass
            except IsADirectoryError:  # a writer that made a directory (none does today)
                pass
        self.abandon()

    def abandon(self) -> None:
        """Give up before (or instead of) writing: remove the directories this set created, as far
        as they are empty, so a failed or interrupted run leaves no trace."""
        for directory in self._created:
            try:
                directory.rmdir()
            except OSError:  # not empty (or gone): leave it and its parents
                break
        self._created = []


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
