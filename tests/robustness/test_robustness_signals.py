"""Ctrl-C (SIGINT) and SIGTERM during ``retarget run``: no partial file, old outputs untouched.

The run is a real subprocess on the whole LAFAN1 clip (several seconds of solving, whatever the
machine's load, then a few seconds of writing). "Solving" is detected by the output directory
appearing (``run_clip`` creates it just before the IK starts), "writing" by the first temporary
``.partial`` file appearing in it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from robustness_catalogue import LAFAN1_CLIP

FRAMES = "3945"
STEM = LAFAN1_CLIP.stem
#: An earlier output of the same name that an interrupted run must leave as it was.
OLD_CSV = "time,old\n0,1\n"


def start_run(out: Path) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "retarget.cli", "run", str(LAFAN1_CLIP), "-o", str(out)]
    return subprocess.Popen(
        [*command, "--end", FRAMES, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # the Python step (3x slower than the compiled one) keeps the solve going for seconds
        env={**os.environ, "PYTHONUNBUFFERED": "1", "RETARGET_NATIVE": "0"},
    )


def wait_for(condition: Callable[[], bool], process: subprocess.Popen[str], what: str) -> None:
    deadline = time.monotonic() + 60.0
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"run ended (status {process.returncode}) before {what}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.005)


def partial_files(out: Path) -> list[Path]:
    return [p for p in out.glob(".*") if "partial" in p.name] if out.is_dir() else []


def interrupt(tmp_path: Path, signum: int, phase: str) -> tuple[int, str, Path]:
    out = tmp_path / "out"
    process = start_run(out)
    if phase == "solve":
        wait_for(out.is_dir, process, "the solve started")
        # the old output is put there only now: the directory's appearance is the solve signal
        (out / f"{STEM}.csv").write_text(OLD_CSV)
        time.sleep(1.0)
        assert not partial_files(out), "still solving: nothing may be written yet"
    else:
        out.mkdir()
        (out / f"{STEM}.csv").write_text(OLD_CSV)
        wait_for(lambda: bool(partial_files(out)), process, "the writing started")
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    return process.returncode, stderr, out


@pytest.mark.parametrize("phase", ["solve", "write"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_leaves_no_partial_file(tmp_path: Path, signum: int, phase: str) -> None:
    status, stderr, out = interrupt(tmp_path, signum, phase)
    assert status != 0
    if signum == signal.SIGINT:
        assert status == 130, stderr
        assert stderr.strip().splitlines() == ["interrupted: no partial output was left"]
    else:
        # the CLI turns SIGTERM into a clean unwind in both phases: exit 128 + 15, one line
        assert status == 128 + signal.SIGTERM, (status, stderr)
        assert "Traceback" not in stderr
        assert stderr.strip().splitlines()[-1] == "terminated: no partial output was left"
    assert sorted(p.name for p in out.iterdir()) == [f"{STEM}.csv"]
    assert (out / f"{STEM}.csv").read_text() == OLD_CSV


def test_run_interrupted_while_solving_leaves_no_empty_directory(tmp_path: Path) -> None:
    out = tmp_path / "new" / "out"  # neither exists yet: the run creates both
    process = start_run(out)
    wait_for(out.is_dir, process, "the solve started")
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert not (tmp_path / "new").exists()
