"""Finding clips: recursion, readers by extension, hidden files, the output folder, errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from batch_library import DATA, raise_internal_error

from retarget.batch import CLIP_READERS, ClipReader, find_clips
from retarget.errors import ConfigurationError


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("x")
    return path


def test_shipped_data_is_found_recursively_in_path_order() -> None:
    clips = find_clips(DATA)
    names = [c.name for c in clips]
    assert len(names) == 19
    assert names == sorted(names)
    assert "cmu/fairmotion/01_01.bvh" in names
    assert all(c.reader is CLIP_READERS[".bvh"] for c in clips)
    assert all(c.source.is_absolute() and c.source.is_file() for c in clips)


def test_layout_is_mirrored_and_unknown_hidden_and_output_files_are_left_out(
    tmp_path: Path,
) -> None:
    library = tmp_path / "lib"
    _touch(library / "a" / "b" / "walk.BVH")
    _touch(library / "top.bvh")
    _touch(library / "notes.txt")
    _touch(library / ".cache" / "hidden.bvh")
    _touch(library / ".hidden.bvh")
    _touch(library / "out" / "old.bvh")  # the batch's own output folder inside the library
    clips = find_clips(library, exclude=library / "out")
    assert [c.name for c in clips] == ["a/b/walk.BVH", "top.bvh"]
    assert clips[0].output_dir(tmp_path / "OUT") == tmp_path / "OUT" / "a" / "b"
    assert clips[1].output_dir(tmp_path / "OUT") == tmp_path / "OUT"


def test_a_plugged_in_reader_is_chosen_by_extension(tmp_path: Path) -> None:
    _touch(tmp_path / "one.bvh")
    _touch(tmp_path / "two.fake")
    fake = ClipReader("fake", raise_internal_error)
    clips = find_clips(tmp_path, {**CLIP_READERS, "fake": fake})
    assert [(c.name, c.reader.name) for c in clips] == [("one.bvh", "BVH"), ("two.fake", "fake")]


def test_a_single_clip_file_is_a_library_of_one(tmp_path: Path) -> None:
    clip = _touch(tmp_path / "solo.bvh")
    (found,) = find_clips(clip)
    assert found.name == "solo.bvh"
    assert found.output_dir(tmp_path / "OUT") == tmp_path / "OUT"


def test_missing_folder_and_empty_library_are_command_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="no such folder"):
        find_clips(tmp_path / "missing")
    _touch(tmp_path / "readme.txt")
    with pytest.raises(ConfigurationError, match=r"no clips found \(BVH \*\.bvh"):
        find_clips(tmp_path)
    with pytest.raises(ConfigurationError, match="not a clip format"):
        find_clips(tmp_path / "readme.txt")
