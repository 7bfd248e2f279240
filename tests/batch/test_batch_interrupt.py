"""Ctrl-C and SIGTERM stop a batch cleanly: no partial file; the summary says what was done."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_library import GENO, LAFAN, truncated_copy

#: Limit of each wait of the test [s] (start-up, then the shut-down after the signal).
LOADED_MACHINE_TIMEOUT = 300.0


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_batch_without_partial_files(
    tmp_path: Path, signum: int, status: int
) -> None:
    library, out = tmp_path / "lib", tmp_path / "out"
    truncated_copy(LAFAN, library / "long" / "lafan.bvh", 3945)  # several seconds of work
    truncated_copy(GENO, library / "geno.bvh", 2)  # done within a second or two
    command = [sys.executable, "-m", "retarget.cli", "batch", str(library), "--robot", "g1"]
    command += ["-o", str(out), "-j", "2", "--format", "csv,mcap"]
    # the Python step (3x slower than the compiled one) keeps the long clip busy for seconds
    env = {**os.environ, "RETARGET_NATIVE": "0"}
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    # generous limits: on a loaded machine (load ~10 on 2 cores) the start-up alone took ~60 s
    deadline = time.monotonic() + LOADED_MACHINE_TIMEOUT
    while not (out / "geno.report.json").exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the short clip never finished"
        time.sleep(0.05)
    # the report is published before the worker hands the clip's outcome to the coordinator: give
    # that hand-over time (a loaded machine took longer than the 50 ms poll), the long clip has
    # many seconds of work left (~10 s idle with the Python step)
    time.sleep(2.0)
    process.send_signal(signum)
    _, err = process.communicate(timeout=LOADED_MACHINE_TIMEOUT)
    assert process.returncode == status, err
    assert not [p for p in out.rglob("*") if ".partial-" in p.name]
    assert not (out / "long").exists() or not any((out / "long").iterdir())
    rows = {row["clip"]: row for row in json.loads((out / "batch.json").read_text())["clips"]}
    assert rows["geno.bvh"]["status"] == "ok"
    assert rows["long/lafan.bvh"]["status"] == "interrupted"
    assert (out / "geno.csv").is_file() and (out / "geno.mcap").is_file()
