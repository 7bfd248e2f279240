"""Finding the clips of a mocap library, and the reader that loads each one.

Readers are chosen by file extension from a small registry (:data:`CLIP_READERS`): BVH today; a
new format plugs in with :func:`register_reader` (or a ``readers`` mapping passed to
:func:`find_clips`) without touching the batch machinery. A reader is a plain module-level function,
so it travels to worker processes by reference (pickle) and the workers import it themselves.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from retarget.errors import ConfigurationError

#: ``read(path, options) -> Motion``: load one clip with the run options (units, axes, bounds).
ReadMotion = Callable[[Path, Any], Any]


def read_bvh_motion(path: Path, options: Any) -> Any:
    """Load a BVH clip into a ``retarget.mocap.motion.Motion`` with the run options' overrides.

    Args:
        path: the BVH file.
        options: the ``retarget.pipeline.RunOptions`` (units, up axis, mapping file, bounds).

    Returns:
        The normalised motion.

    Raises:
        RetargetError: the file cannot be read or its skeleton is not recognised.
    """
    from retarget.pipeline import load_run_motion

    return load_run_motion(path, options)


def count_bvh_frames(path: Path) -> int | None:
    """The ``Frames:`` count of a BVH file's MOTION section, without parsing the motion.

    Returns:
        The frame count, or None when the file cannot be read or has no such line.
    """
    try:
        with Path(path).open("rb") as stream:
            for line in stream:
                if line.lstrip().lower().startswith(b"frames:"):
                    return int(line.split(b":", 1)[1])
    except (OSError, ValueError):
        return None
    return None


@dataclass(frozen=True)
class ClipReader:
    """How to load one mocap format.

    Attributes:
        name: the format's name, for messages (e.g. ``"BVH"``).
        read: ``read(path, options) -> Motion``; a module-level function (picklable by reference).
        count_frames: ``count_frames(path) -> frames or None``, cheap (for progress and ETA);
            None when the format cannot tell before reading.
    """

    name: str
    read: ReadMotion
    count_frames: Callable[[Path], int | None] | None = None


#: File suffix (lower case, with the dot) -> reader. Extend with :func:`register_reader`.
CLIP_READERS: dict[str, ClipReader] = {".bvh": ClipReader("BVH", read_bvh_motion, count_bvh_frames)}


def register_reader(suffix: str, reader: ClipReader) -> None:
    """Make :func:`find_clips` pick up files ending in ``suffix`` and load them with ``reader``.

    Args:
        suffix: file extension with its dot, e.g. ``".npz"`` (case-insensitive).
        reader: the reader; its ``read`` must be importable by worker processes.
    """
    CLIP_READERS[_normal_suffix(suffix)] = reader


@dataclass(frozen=True)
class LibraryClip:
    """One clip of a library, located relative to the library's root.

    Attributes:
        source: the clip file (absolute).
        relative: its path below the library root (the output layout mirrors it).
        reader: the reader for its format.
    """

    source: Path
    relative: Path
    reader: ClipReader

    @property
    def name(self) -> str:
        """The relative path with forward slashes, the clip's key in batch tables."""
        return self.relative.as_posix()

    def frame_count(self) -> int | None:
        """Frames in the clip as its header says (None: the reader cannot tell cheaply)."""
        if self.reader.count_frames is None:
            return None
        return self.reader.count_frames(self.source)

    def output_dir(self, output_root: Path) -> Path:
        """Directory of this clip's outputs: the clip's folder mirrored under ``output_root``."""
        return output_root / self.relative.parent


def find_clips(
    library: Path,
    readers: Mapping[str, ClipReader] | None = None,
    *,
    exclude: Path | None = None,
) -> list[LibraryClip]:
    """Every clip below ``library`` (recursively) that some reader can load, in path order.

    Hidden files and folders (name starting with ``.``) are ignored, so are files no reader knows.

    Args:
        library: the mocap library's root folder (or a single clip file).
        readers: suffix -> reader (default :data:`CLIP_READERS`).
        exclude: a folder to leave out (the batch's output folder, when it lies inside the library).

    Returns:
        The clips, sorted by relative path.

    Raises:
        ConfigurationError: ``library`` does not exist, or holds no clip of a known format.
    """
    chosen = {_normal_suffix(k): v for k, v in (readers or CLIP_READERS).items()}
    library = Path(library)
    if library.is_file():
        reader = chosen.get(library.suffix.lower())
        if reader is None:
            raise ConfigurationError(
                f"{library}: not a clip format batch can read ({_known(chosen)}); "
                "give a folder of clips"
            )
        return [LibraryClip(library.resolve(), Path(library.name), reader)]
    if not library.is_dir():
        raise ConfigurationError(f"{library}: no such folder; give the folder holding the clips")
    root = library.resolve()
    skip = exclude.resolve() if exclude is not None else None
    clips = []
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root)
        if any(part.startswith(".") for part in relative.parts):
            continue
        if skip is not None and (path == skip or skip in path.parents):
            continue
        reader = chosen.get(path.suffix.lower())
        if reader is not None and path.is_file():
            clips.append(LibraryClip(path, relative, reader))
    if not clips:
        raise ConfigurationError(
            f"{library}: no clips found ({_known(chosen)}, searched recursively); check the folder"
        )
    return clips


def _normal_suffix(suffix: str) -> str:
    suffix = suffix.lower()
    return suffix if suffix.startswith(".") else f".{suffix}"


def _known(readers: Mapping[str, ClipReader]) -> str:
    return ", ".join(f"{r.name} *{s}" for s, r in sorted(readers.items()))
