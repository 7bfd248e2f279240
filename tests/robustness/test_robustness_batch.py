"""Faults during ``retarget batch`` (real subprocesses): a worker killed mid-clip, SIGTERM, resume.

A killed worker is that clip's failure and the batch finishes the others (exit 1); a batch stopped
by SIGTERM leaves no partial file; the next run of the same command skips what was finished and
converts what was lost.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from robustness_catalogue import LAFAN1_CLIP, RUN_CLIP

from retarget.batch.local import WORKER_DIED

#: Frames of the long clip: several seconds of solving, so a signal lands mid-clip.
LONG_FRAMES = 2000


def truncated(source: Path, target: Path, frames: int) -> None:
    lines = source.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.lower().startswith("frames:"))
    kept = [*lines[:header], f"Frames: {frames}", lines[header + 1]]
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(kept + lines[header + 2 : header + 2 + frames]) + "\n")


def start_batch(library: Path, out: Path) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "retarget.cli", "batch", str(library), "-o", str(out)]
    return subprocess.Popen(
        # clarabel keeps the long clip solving for a while, so the kill lands mid-clip
        [*command, "-j", "1", "--format", "csv", "--solver", "clarabel"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def workers_of(pid: int) -> list[int]:
    """Worker processes of process ``pid``: its spawn children, or its fork server's children."""
    children = _children(pid)
    found = [child for child, cmdline in children if "spawn_main" in cmdline]
    for server, cmdline in children:
        if "forkserver" in cmdline:
            found += [worker for worker, _ in _children(server)]
    return found


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of every child process of ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found.append((int(entry.name), cmdline))
    return found


def wait_until(condition, process: subprocess.Popen[str], what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + 90.0
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"batch ended ({process.returncode}) before {what}: {process.stderr}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def rows(out: Path) -> dict[str, dict[str, object]]:
    return {r["clip"]: r for r in json.loads((out / "batch.json").read_text())["clips"]}


def partials(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if "partial" in p.name]


def test_worker_killed_mid_clip_fails_that_clip_then_resume_converts_it(tmp_path: Path) -> None:
    library, out = tmp_path / "lib", tmp_path / "out"
    truncated(LAFAN1_CLIP, library / "a_long.bvh", LONG_FRAMES)
    truncated(RUN_CLIP, library / "b_short.bvh", 20)
    process = start_batch(library, out)
    workers: list[int] = []

    def worker_started() -> bool:
        workers[:] = workers_of(process.pid)
        return bool(workers)

    wait_until(worker_started, process, "a worker started")
    time.sleep(3.0)  # spawn + robot loading take ~1.5 s; then it solves the long clip
    assert not (out / "a_long.csv").exists()
    os.kill(workers[0], signal.SIGKILL)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1, stderr  # finished, with a failed clip
    assert "Traceback" not in stderr
    first = rows(out)
    assert first["a_long.bvh"]["status"] == "failed"
    assert first["a_long.bvh"]["error"] == WORKER_DIED
    assert first["b_short.bvh"]["status"] == "ok"
    assert not (out / "a_long.csv").exists() and not partials(out)
    short_csv = (out / "b_short.csv").stat().st_mtime_ns

    again = start_batch(library, out)
    _, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stderr
    second = rows(out)
    assert second["a_long.bvh"]["status"] == "ok"
    assert second["b_short.bvh"]["status"] == "skipped"
    assert (out / "b_short.csv").stat().st_mtime_ns == short_csv
    assert (out / "a_long.csv").is_file() and not partials(out)


def test_sigterm_then_the_same_command_resumes(tmp_path: Path) -> None:
    library, out = tmp_path / "lib", tmp_path / "out"
    truncated(RUN_CLIP, library / "a_short.bvh", 20)
    done = start_batch(library, out)
    assert done.wait(timeout=120) == 0
    short_csv = (out / "a_short.csv").stat().st_mtime_ns
    truncated(LAFAN1_CLIP, library / "b_long.bvh", LONG_FRAMES)  # added to the library
    process = start_batch(library, out)
    wait_until(lambda: bool(workers_of(process.pid)), process, "a worker started")
    time.sleep(3.0)  # the long clip is being solved
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "Traceback" not in stderr
    assert not partials(out) and not (out / "b_long.csv").exists()
    stopped = rows(out)
    assert stopped["b_long.bvh"]["status"] == "interrupted"
    assert stopped["a_short.bvh"]["status"] == "skipped"

    again = start_batch(library, out)
    _, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stderr
    resumed = rows(out)
    assert resumed["a_short.bvh"]["status"] == "skipped"
    assert resumed["b_long.bvh"]["status"] == "ok"
    assert (out / "a_short.csv").stat().st_mtime_ns == short_csv
    assert (out / "b_long.csv").is_file() and not partials(out)
