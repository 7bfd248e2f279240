"""The local engine's worker processes: forked from a fork server that imported the stages and
the writers of the chosen formats once, so a worker starts without importing them again."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from retarget.batch import local

ROOT = Path(__file__).resolve().parents[2]

#: Run in a fresh interpreter: a process has one fork server, started with its first preload.
SCRIPT = """
import json, multiprocessing, sys
from concurrent.futures import ProcessPoolExecutor
from retarget.batch import local

def imported(names):
    return {name: name in sys.modules for name in names}

if __name__ == "__main__":
    local.start_worker_server(sys.argv[1].split(","))
    wanted = sys.argv[2].split(",")
    context = multiprocessing.get_context(local.START_METHOD)
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        print(json.dumps(pool.submit(imported, wanted).result(timeout=120)))
"""


@pytest.mark.skipif(local.START_METHOD != "forkserver", reason="no fork server on this platform")
@pytest.mark.parametrize(
    ("formats", "imported"),
    [
        (
            "csv,rrd:10",
            {"retarget.pipeline": True, "retarget.writers.rerun": True, "rerun": True},
        ),
        ("csv", {"retarget.pipeline": True, "retarget.writers.csv": True, "rerun": False}),
    ],
)
def test_workers_start_with_the_stages_and_only_the_chosen_writers_imported(
    tmp_path: Path, formats: str, imported: dict[str, bool]
) -> None:
    script = tmp_path / "workers.py"
    script.write_text(SCRIPT)
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, str(script), formats, ",".join(imported)],
        capture_output=True,
        text=True,
        env=environment,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout) == imported
