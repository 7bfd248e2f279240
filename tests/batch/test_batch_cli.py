"""``retarget batch`` exit status: 0 all converted, 1 some clips failed, 2 the command was wrong."""

from __future__ import annotations

from pathlib import Path

import pytest
from batch_library import GENO, truncated_copy
from click.testing import CliRunner

from retarget.cli import main


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("cli_library")
    truncated_copy(GENO, root / "a" / "geno.bvh", 2)
    truncated_copy(GENO, root / "b" / "geno.bvh", 2)
    return root


def _batch(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, ["batch", *args])
    return result.exit_code, result.stdout, result.stderr


def test_all_converted_exits_0_and_prints_the_table(library: Path, tmp_path: Path) -> None:
    code, out, _ = _batch(str(library), "--robot", "g1", "-o", str(tmp_path), "--format", "csv")
    assert code == 0
    assert "a/geno.bvh" in out and "b/geno.bvh" in out
    assert "2 clips: 2 ok" in out
    assert (tmp_path / "a" / "geno.csv").is_file() and (tmp_path / "b" / "geno.csv").is_file()


def test_some_failed_exits_1(library: Path, tmp_path: Path) -> None:
    broken = tmp_path / "lib"
    truncated_copy(GENO, broken / "good.bvh", 2)
    (broken / "bad.bvh").write_text("not a bvh\n")
    code, out, _ = _batch(str(broken), "--robot", "g1", "-o", str(tmp_path / "out"), "-j", "1")
    assert code == 1
    assert "1 ok, 1 failed" in out and "bad.bvh:1:" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-j", "0"], "-j/--jobs must be at least 1"),
        (["--address", "auto"], "--address is for --engine ray"),
        (["--robot", "no_such_robot"], "no_such_robot"),
        (["--velocity-scale", "2"], "--velocity-scale must be in (0, 1]"),
    ],
)
def test_a_wrong_command_exits_2_before_any_work(
    library: Path, tmp_path: Path, args: list[str], message: str
) -> None:
    code, _, err = _batch(str(library), "-o", str(tmp_path / "out"), *args)
    assert code == 2
    assert message in err
    assert not (tmp_path / "out" / "a").exists()


def test_a_missing_library_exits_2(tmp_path: Path) -> None:
    code, _, err = _batch(str(tmp_path / "missing"), "-o", str(tmp_path / "out"))
    assert code == 2 and "no such folder" in err
