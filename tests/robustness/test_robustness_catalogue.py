"""Every bad input of the catalogue through ``retarget run``: one line, exit 2, no output files."""

from __future__ import annotations

import re
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from robustness_catalogue import (
    RUN_CLIP,
    BadInput,
    catalogue,
    source_text,
    write_million_zero_frames,
)

from retarget.cli import EXIT_USAGE, main
from retarget.mocap.bvh import read_bvh

CATALOGUE = catalogue()
#: Peak Python/numpy memory allowed while refusing a 138 MB file of 10^6 frames [bytes].
MEMORY_BOUND = 64 * 2**20


def files_under(directory: Path) -> set[Path]:
    return {p for p in directory.rglob("*") if p.is_file()}


def run_cli(args: list[str], out: Path) -> tuple[int, str, BaseException | None]:
    if "-o" not in args:
        args = [*args, "-o", str(out)]
    result = CliRunner().invoke(main, ["run", *args, "--quiet"])
    return result.exit_code, result.stderr, result.exception


@pytest.mark.parametrize("bad", CATALOGUE, ids=[b.name for b in CATALOGUE])
def test_bad_input_is_one_line_exit_2_no_output(bad: BadInput, tmp_path: Path) -> None:
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    args, expected = bad.build(inputs)
    before = files_under(tmp_path)
    out = tmp_path / "out"
    status, stderr, exception = run_cli(args, out)
    try:
        assert status == EXIT_USAGE, stderr
        assert isinstance(exception, SystemExit), repr(exception)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1, stderr
        message = lines[0]
        assert message.startswith("error: "), message
        assert "Traceback" not in stderr
        assert str(expected.path) in message
        if expected.line is not None:
            assert re.search(rf"{re.escape(str(expected.path))}:{expected.line}\b", message), (
                f"expected line {expected.line}: {message}"
            )
        for word in expected.words:
            assert word in message.lower(), message
        assert message.isprintable()
        assert files_under(tmp_path) == before  # no output, no partial file
        assert not out.exists() or not any(out.iterdir())
    finally:
        for path in inputs.glob("million*"):  # 138 MB each; pytest keeps old tmp dirs
            path.unlink()


def test_million_frames_refused_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "million.bvh"
    line = write_million_zero_frames(path)
    size = path.stat().st_size
    tracemalloc.start()
    try:
        status, stderr, _ = run_cli([str(path)], tmp_path / "out")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
        path.unlink()
    assert status == EXIT_USAGE
    assert f"million.bvh:{line}:" in stderr and "1,000,000 frames" in stderr
    assert size > 100e6
    assert peak < MEMORY_BOUND, f"peak {peak / 2**20:.0f} MiB reading a {size / 1e6:.0f} MB file"


def test_utf16_clip_with_bom_reads_like_the_utf8_one(tmp_path: Path) -> None:
    path = tmp_path / "utf16.bvh"
    path.write_bytes(source_text().encode("utf-16"))
    clip, reference = read_bvh(path), read_bvh(RUN_CLIP)
    assert clip.joint_names == reference.joint_names
    np.testing.assert_array_equal(clip.channel_values, reference.channel_values)


def test_latin1_joint_name_is_kept(tmp_path: Path) -> None:
    text = source_text().replace("JOINT Spine", "JOINT Spïne", 1)
    path = tmp_path / "latin1.bvh"
    path.write_bytes(text.encode("latin-1"))
    assert "Spïne" in read_bvh(path).joint_names


def test_every_shipped_clip_still_reads() -> None:
    data = RUN_CLIP.parents[2]
    clips = sorted(data.rglob("*.bvh"))
    assert len(clips) >= 8
    for clip in clips:
        assert read_bvh(clip).frame_count >= 1


def test_urdf_parser_complaints_become_our_one_line(tmp_path: Path, capfd) -> None:  # type: ignore[no-untyped-def]
    """urdfdom writes some errors straight to file descriptor 2: they must not reach the user."""
    (bad,) = [b for b in catalogue() if b.name == "urdf-mass-not-a-number"]
    args, expected = bad.build(tmp_path)
    status, stderr, _ = run_cli(args, tmp_path / "out")
    assert status == EXIT_USAGE
    assert "mass [heavy] is not a float" in stderr and str(expected.path) in stderr
    native = capfd.readouterr().err
    assert "link.cpp" not in native and "Error:" not in native, native
