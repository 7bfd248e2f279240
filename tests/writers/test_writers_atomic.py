"""OutputSet: all outputs appear on success, none on an exception, Ctrl-C or SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from retarget.errors import OutputError
from retarget.writers.atomic import OutputSet


def _files(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_outputs_appear_together_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out" / "clip"
    with OutputSet(target) as outputs:
        csv_path = outputs.path("clip.csv")
        mcap_path = outputs.path("clip.mcap")
        csv_path.write_text("a")
        mcap_path.write_bytes(b"b")
        assert _files(target) == sorted([csv_path.name, mcap_path.name])
    assert _files(target) == ["clip.csv", "clip.mcap"]
    assert (target / "clip.csv").read_text() == "a"


def test_a_dropped_output_is_removed_and_the_others_published(tmp_path: Path) -> None:
    (tmp_path / "clip.rrd").write_text("previous recording")
    with OutputSet(tmp_path) as outputs:
        csv_path = outputs.path("clip.csv")
        rrd_path = outputs.path("clip.rrd")
        csv_path.write_text("a")
        rrd_path.write_text("half a recording")
        outputs.drop("clip.rrd")
        assert not rrd_path.exists()
        report_path = outputs.path("clip.report.json")  # a fresh temporary name after a drop
        assert report_path not in (csv_path, rrd_path)
        report_path.write_text("{}")
        with pytest.raises(KeyError):
            outputs.drop("never-asked.mcap")
    # the previous run's recording would not match the new CSV: gone with the publishing
    assert _files(tmp_path) == ["clip.csv", "clip.report.json"]


def test_an_abandoned_set_keeps_the_previous_file_of_a_dropped_output(tmp_path: Path) -> None:
    (tmp_path / "clip.rrd").write_text("previous recording")
    with pytest.raises(KeyboardInterrupt), OutputSet(tmp_path) as outputs:
        outputs.path("clip.rrd").write_text("half")
        outputs.drop("clip.rrd")
        raise KeyboardInterrupt
    assert _files(tmp_path) == ["clip.rrd"]
    assert (tmp_path / "clip.rrd").read_text() == "previous recording"


@pytest.mark.parametrize("interruption", [RuntimeError, KeyboardInterrupt])
def test_nothing_is_left_and_old_outputs_survive_an_interruption(
    tmp_path: Path, interruption: type[BaseException]
) -> None:
    (tmp_path / "clip.csv").write_text("previous run")
    with pytest.raises(interruption), OutputSet(tmp_path) as outputs:
        outputs.path("clip.csv").write_text("half writ")
        outputs.path("clip.rrd").write_text("half")
        raise interruption()
    assert _files(tmp_path) == ["clip.csv"]
    assert (tmp_path / "clip.csv").read_text() == "previous run"


def test_sigterm_removes_the_partial_files(tmp_path: Path) -> None:
    script = textwrap.dedent(
        f"""
        import time
        from pathlib import Path
        from retarget.writers.atomic import OutputSet
        with OutputSet(Path({str(tmp_path)!r})) as outputs:
            outputs.path("clip.csv").write_text("partial")
            print("ready", flush=True)
            time.sleep(30)
        """
    )
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "ready"
    assert len(_files(tmp_path)) == 1  # the temporary file exists while writing
    process.send_signal(signal.SIGTERM)
    started = time.monotonic()
    status = process.wait(timeout=10)
    assert time.monotonic() - started < 5
    assert status == 128 + signal.SIGTERM
    assert _files(tmp_path) == []


def test_an_unwritable_directory_is_one_line_output_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(OutputError) as error:
        OutputSet(blocker / "clip")
    message = str(error.value)
    assert "\n" not in message
    assert str(blocker / "clip") in message
    assert "-o" in message


def test_temporary_names_are_hidden_keep_the_suffix_and_are_unique(tmp_path: Path) -> None:
    outputs = OutputSet(tmp_path)
    csv_path = outputs.path("clip.csv")
    rrd_path = outputs.path("clip.rrd")
    assert csv_path.parent == tmp_path and csv_path.name.startswith(".")
    assert csv_path.suffix == ".csv" and rrd_path.suffix == ".rrd"
    assert str(os.getpid()) in csv_path.name
    with pytest.raises(ValueError):
        outputs.path("clip.csv")
    with pytest.raises(ValueError):
        outputs.path("sub/clip.csv")
