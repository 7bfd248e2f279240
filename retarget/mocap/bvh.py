"""BVH parsing: the HIERARCHY block into a skeleton, the MOTION block into one numpy array.

Handles any channel order, 3 or 6 (or any subset of the six) channels per joint, ``End Site``
blocks, CRLF line ends, tabs and blank lines. The hierarchy (a few hundred lines) is read token by
token so errors carry line numbers; the motion block is converted in one numpy call, and only when
that fails is it scanned line by line to find the offending line.

Every problem with the file raises ``retarget.errors.BVHError(path, message, line=...)``.

Hostile files are bounded before they cost memory or time: a file larger than ``HEAD_BYTES`` has its
header checked before the rest is read (declared ``frames x channels`` at most
``MAX_MOTION_VALUES``, and no far longer data than declared); every value (offsets, channels) is
finite and at most ``MAX_ABS_VALUE`` in magnitude; the hierarchy is at most ``MAX_DEPTH`` deep.
"""

from __future__ import annotations

import codecs
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from retarget.errors import BVHError

FloatArray = npt.NDArray[np.float64]

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {name.lower(): name for name in POSITION_CHANNELS + ROTATION_CHANNELS}

#: Name given to an ``End Site`` child of joint ``P``: ``f"{P}{END_SITE_SUFFIX}"``.
END_SITE_SUFFIX = "_EndSite"
#: Most values (frames x channels) a clip may declare: 2e7 float64 = 160 MB, about 30 min of a
#: 96-channel skeleton at 120 Hz. Longer clips must be split.
MAX_MOTION_VALUES = 20_000_000
#: Largest magnitude of an OFFSET or channel value [file units or degrees]; beyond it the value is
#: not a measurement (and squares of it overflow float64 downstream).
MAX_ABS_VALUE = 1e7
#: Deepest joint nesting accepted (real skeletons are under 100 deep).
MAX_DEPTH = 500
#: Bytes read first from a file: its hierarchy and header must fit in them when the file is larger.
HEAD_BYTES = 4 << 20
#: Most bytes one data value may take in the file (digits, sign, exponent, whitespace).
_MAX_BYTES_PER_VALUE = 64


@dataclass(frozen=True)
class BVHJoint:
    """One joint of the BVH hierarchy (or an ``End Site``, which has no channels).

    Attributes:
        name: joint name as written in the file (End Sites: parent name + ``END_SITE_SUFFIX``).
        parent: index of the parent joint, -1 for the root.
        offset: (3,) offset from the parent joint in the parent's frame [file units].
        channels: channel names in file order (e.g. ``("Zrotation", "Xrotation", "Yrotation")``).
        first_channel: column of this joint's first channel in the motion array.
        is_end_site: True for an ``End Site``.
        line: 1-based line of the joint's declaration in the file.
    """

    name: str
    parent: int
    offset: FloatArray
    channels: tuple[str, ...]
    first_channel: int
    is_end_site: bool = False
    line: int = 0


@dataclass(frozen=True)
class BVHClip:
    """The raw content of a BVH file, in file units and file axes.

    Attributes:
        path: the file.
        joints: joints in file order (parents before children), End Sites included.
        frame_period: time between frames [s].
        channel_values: (N, C) channel values, one row per frame, columns in file order
            (positions in file units, rotations in degrees).
    """

    path: Path
    joints: tuple[BVHJoint, ...]
    frame_period: float
    channel_values: FloatArray

    @property
    def frame_count(self) -> int:
        """Number of frames N."""
        return int(self.channel_values.shape[0])

    @property
    def channel_count(self) -> int:
        """Number of channels C per frame."""
        return int(self.channel_values.shape[1])

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of all joints, End Sites included, in file order."""
        return tuple(j.name for j in self.joints)


@dataclass
class _Token:
    text: str
    line: int


def _shown(text: str, limit: int = 40) -> str:
    """``text`` cut to ``limit`` characters, non-printable ones as ``?`` (binary files)."""
    return "".join(c if c.isprintable() else "?" for c in text[:limit])


def _tokenize(text: str) -> list[_Token]:
    tokens = []
    for line_number, line in enumerate(text.splitlines(), start=1):
        for word in line.split():
            tokens.append(_Token(word, line_number))
    return tokens


class _HierarchyParser:
    """Recursive-descent parser of the HIERARCHY block."""

    def __init__(self, path: Path, tokens: list[_Token]) -> None:
        self.path = path
        self.tokens = tokens
        self.position = 0
        self.joints: list[BVHJoint] = []
        self.names: set[str] = set()
        self.channel_count = 0

    def error(self, message: str, line: int | None = None) -> BVHError:
        if line is None:
            line = self.tokens[min(self.position, len(self.tokens) - 1)].line if self.tokens else 1
        return BVHError(self.path, message, line=line)

    def next(self, what: str) -> _Token:
        if self.position >= len(self.tokens):
            last = self.tokens[-1].line if self.tokens else 1
            raise BVHError(
                self.path, f"file ends inside the HIERARCHY block, expected {what}", line=last
            )
        token = self.tokens[self.position]
        self.position += 1
        return token

    def expect(self, word: str) -> _Token:
        token = self.next(f"'{word}'")
        if token.text.upper() != word.upper():
            raise self.error(f"expected '{word}', found '{_shown(token.text)}'", token.line)
        return token

    def number(self, what: str) -> float:
        token = self.next(what)
        try:
            value = float(token.text)
        except ValueError:
            raise self.error(f"expected {what}, found '{_shown(token.text)}'", token.line) from None
        if not math.isfinite(value):
            raise self.error(f"{what} is not finite ('{token.text}')", token.line)
        if abs(value) > MAX_ABS_VALUE:
            raise self.error(
                f"{what} {token.text} is beyond +-{MAX_ABS_VALUE:g}, not a measurement", token.line
            )
        return value

    def parse(self) -> tuple[BVHJoint, ...]:
        first = self.next("'HIERARCHY'")
        if first.text.upper() != "HIERARCHY":
            raise self.error(
                f"not a BVH file: expected 'HIERARCHY' at the start, found '{_shown(first.text)}'",
                first.line,
            )
        keyword = self.next("'ROOT'")
        if keyword.text.upper() != "ROOT":
            raise self.error(f"expected 'ROOT', found '{_shown(keyword.text)}'", keyword.line)
        self.joint(parent=-1, keyword=keyword, depth=0)
        following = self.next("'MOTION'")
        if following.text.upper() == "ROOT":
            raise self.error("several ROOT joints are not supported; keep one skeleton per file")
        if following.text.upper() != "MOTION":
            raise self.error(f"expected 'MOTION', found '{_shown(following.text)}'", following.line)
        return tuple(self.joints)

    def joint(self, parent: int, keyword: _Token, depth: int) -> None:
        if depth > MAX_DEPTH:
            raise self.error(f"joints nested deeper than {MAX_DEPTH} levels", keyword.line)
        name_token = self.next("a joint name")
        name = name_token.text
        if name == "{":
            raise self.error(f"'{keyword.text}' has no name", name_token.line)
        # Joint names may contain spaces in some exporters: join words up to the brace.
        while self.position < len(self.tokens) and self.tokens[self.position].text != "{":
            name += " " + self.next("'{'").text
        if name in self.names:
            raise self.error(f"joint name '{_shown(name)}' appears twice", name_token.line)
        self.names.add(name)
        self.expect("{")
        self.expect("OFFSET")
        offset = np.array([self.number("an OFFSET value") for _ in range(3)])
        self.expect("CHANNELS")
        count_token = self.next("the channel count")
        try:
            count = int(count_token.text)
        except ValueError:
            raise self.error(
                f"expected the channel count, found '{_shown(count_token.text)}'",
                count_token.line,
            ) from None
        if not 0 <= count <= 6:
            raise self.error(f"channel count must be 0..6, found {count}", count_token.line)
        channels = []
        for _ in range(count):
            token = self.next("a channel name")
            canonical = _CHANNEL_LOOKUP.get(token.text.lower())
            if canonical is None:
                raise self.error(
                    f"unknown channel '{_shown(token.text)}'; expected one of "
                    f"{', '.join(POSITION_CHANNELS + ROTATION_CHANNELS)}",
                    token.line,
                )
            if canonical in channels:
                raise self.error(f"channel '{canonical}' repeated", token.line)
            channels.append(canonical)
        index = len(self.joints)
        self.joints.append(
            BVHJoint(
                name=name,
                parent=parent,
                offset=offset,
                channels=tuple(channels),
                first_channel=self.channel_count,
                line=keyword.line,
            )
        )
        self.channel_count += count
        has_child = False
        while True:
            token = self.next("'JOINT', 'End Site' or '}'")
            word = token.text.upper()
            if word == "}":
                if not has_child:
                    raise self.error(
                        f"joint '{_shown(name)}' has no child joint and no End Site; add "
                        "'End Site { OFFSET 0 0 0 }' before its closing brace",
                        keyword.line,
                    )
                return
            has_child = True
            if word == "JOINT":
                self.joint(parent=index, keyword=token, depth=depth + 1)
            elif word == "END":
                self.end_site(parent=index, keyword=token)
            else:
                raise self.error(
                    f"expected 'JOINT', 'End Site' or '}}', found '{_shown(token.text)}'",
                    token.line,
                )

    def end_site(self, parent: int, keyword: _Token) -> None:
        self.expect("Site")
        self.expect("{")
        self.expect("OFFSET")
        offset = np.array([self.number("an OFFSET value") for _ in range(3)])
        self.expect("}")
        self.joints.append(
            BVHJoint(
                name=self.joints[parent].name + END_SITE_SUFFIX,
                parent=parent,
                offset=offset,
                channels=(),
                first_channel=self.channel_count,
                is_end_site=True,
                line=keyword.line,
            )
        )


_MOTION_RE = re.compile(r"^[ \t]*MOTION[ \t]*$", re.MULTILINE | re.IGNORECASE)


def _line_of_offset(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def _header_value(line_text: str, key: str, path: Path, line: int) -> str:
    head, sep, value = line_text.partition(":")
    if not sep or head.strip().lower() != key.lower():
        raise BVHError(
            path, f"expected '{key}: <value>', found '{_shown(line_text.strip())}'", line
        )
    return value.strip()


def _decode(raw: bytes) -> str:
    """Text of a BVH file: UTF-8 (BOM or not), UTF-16 with a BOM, else Latin-1 (never fails)."""
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError:
            pass
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def read_bvh(path: str | Path) -> BVHClip:
    """Read a BVH file.

    A file larger than ``HEAD_BYTES`` has its header checked before the rest is read, so a clip
    declaring more than ``MAX_MOTION_VALUES`` values, or carrying far more data than it declares,
    is refused without reading it.

    Args:
        path: the file.

    Returns:
        The parsed clip (file units, file axes, rotations in degrees).

    Raises:
        BVHError: the file is missing, a directory, unreadable, malformed, or too large.
    """
    path = Path(path)
    if path.is_dir():
        raise BVHError(path, "is a directory, not a BVH file; give the path of a .bvh file")
    if not path.exists():
        raise BVHError(path, "no such file; check the path")
    try:
        with path.open("rb") as stream:
            head = stream.read(HEAD_BYTES)
            if len(head) == HEAD_BYTES:
                _check_large_file(path, _decode(head), path.stat().st_size)
            raw = head + stream.read()
    except OSError as error:
        raise BVHError(path, f"cannot be read ({error.strerror or error})") from error
    return parse_bvh(_decode(raw), path)


def _check_large_file(path: Path, head: str, size: int) -> None:
    """Check the header in the first ``HEAD_BYTES`` of a ``size``-byte file before reading on."""
    head = head.replace("\r\n", "\n").replace("\r", "\n")
    match = _MOTION_RE.search(head)
    parser = _HierarchyParser(path, _tokenize(head if match is None else head[: match.end()]))
    try:
        parser.parse()
    except BVHError as error:
        if match is None and error.message.startswith("file ends"):
            raise BVHError(
                path,
                f"no 'MOTION' line in the first {HEAD_BYTES >> 20} MiB: the hierarchy is "
                "implausibly long, or this is not a BVH file",
                error.line,
            ) from None
        raise
    assert match is not None  # parse() raised otherwise
    motion_line = _line_of_offset(head, match.start())
    header = _parse_header(path, head[match.end() :].split("\n"), motion_line, complete=False)
    if header is None:  # header lines not all in the head: the full parse checks them
        return
    _check_declared_size(path, header.frame_count, parser.channel_count, header.frames_line)
    data_offset = match.end() + sum(len(line) + 1 for line in header.lines_before_data)
    data_bytes = size - len(head[:data_offset].encode("utf-8", errors="replace"))
    most = header.frame_count * max(parser.channel_count, 1) * _MAX_BYTES_PER_VALUE + (1 << 20)
    if data_bytes > most:
        raise BVHError(
            path,
            f"the motion data ({data_bytes / 1e6:.0f} MB) is far longer than the "
            f"{header.frame_count} frames of {parser.channel_count} channels the header declares; "
            "fix the 'Frames:' line",
            header.frames_line,
        )


def _check_declared_size(path: Path, frame_count: int, channel_count: int, line: int) -> None:
    values = frame_count * channel_count
    if values > MAX_MOTION_VALUES:
        raise BVHError(
            path,
            f"the header declares {frame_count:,} frames of {channel_count} channels "
            f"({values:,} values), more than the {MAX_MOTION_VALUES:,} read at once "
            f"({MAX_MOTION_VALUES * 8 / 1e6:.0f} MB); split the clip into shorter files",
            line,
        )


def parse_bvh(text: str, path: str | Path = "<string>") -> BVHClip:
    """Parse the text of a BVH file.

    Args:
        text: the whole file content.
        path: the file name, used in error messages.

    Returns:
        The parsed clip.

    Raises:
        BVHError: the text is not a valid BVH file.
    """
    path = Path(path)
    if not text.strip():
        raise BVHError(path, "file is empty; expected a BVH file starting with 'HIERARCHY'", 1)
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    match = _MOTION_RE.search(text)
    hierarchy_text = text if match is None else text[: match.end()]
    parser = _HierarchyParser(path, _tokenize(hierarchy_text))
    joints = parser.parse()
    if match is None:  # parse() found a MOTION token that is not alone on its line
        raise parser.error("'MOTION' must be alone on its line, followed by 'Frames: N'")
    motion_line = _line_of_offset(text, match.start())
    frame_count, frame_period, values = _parse_motion(
        path, text[match.end() :], motion_line, parser.channel_count
    )
    del frame_count
    return BVHClip(path=path, joints=joints, frame_period=frame_period, channel_values=values)


@dataclass(frozen=True)
class _Header:
    frame_count: int
    frame_period: float
    frames_line: int
    lines_before_data: list[str]


def _parse_header(
    path: Path, lines: list[str], motion_line: int, *, complete: bool = True
) -> _Header | None:
    """Parse ``Frames: N`` and ``Frame Time: T`` from the lines after ``MOTION``.

    ``lines[0]`` is the rest of the MOTION line; the file line of ``lines[i]`` is
    ``motion_line + i``. With ``complete=False`` (a file's head only) missing lines return None.
    """
    header: list[tuple[int, str]] = []
    index = 1
    while index < len(lines) and len(header) < 2:
        if lines[index].strip():
            header.append((motion_line + index, lines[index]))
        index += 1
    if not complete and (len(header) < 2 or index >= len(lines)):
        return None
    if len(header) < 1:
        raise BVHError(path, "file ends after MOTION; expected 'Frames: N'", motion_line)
    frames_line, frames_text = header[0]
    frames_value = _header_value(frames_text, "Frames", path, frames_line)
    try:
        frame_count = int(frames_value)
    except ValueError:
        raise BVHError(
            path, f"frame count must be an integer, found '{_shown(frames_value)}'", frames_line
        ) from None
    if frame_count < 1:
        raise BVHError(path, f"frame count must be at least 1, found {frame_count}", frames_line)
    if len(header) < 2:
        raise BVHError(path, "file ends before 'Frame Time: T'", frames_line)
    period_line, period_text = header[1]
    period_value = _header_value(period_text, "Frame Time", path, period_line)
    try:
        frame_period = float(period_value)
    except ValueError:
        raise BVHError(
            path,
            f"frame time must be a number of seconds, found '{_shown(period_value)}'",
            period_line,
        ) from None
    if not math.isfinite(frame_period) or frame_period <= 0.0:
        raise BVHError(
            path,
            f"frame time must be a positive number of seconds, found {_shown(period_value)}",
            period_line,
        )
    return _Header(frame_count, frame_period, frames_line, lines[:index])


def _parse_values(data_text: str) -> FloatArray | None:
    """All whitespace-separated numbers of ``data_text`` (None if one is not a number).

    ``np.fromstring`` in text mode reads them without a Python object per value (it would read a
    whitespace-only text as ``[-1.0]``, hence the first test).
    """
    if not data_text.strip():
        return np.zeros(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        try:
            return np.fromstring(data_text, dtype=np.float64, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


def _is_number(word: str) -> bool:
    values = _parse_values(word)
    return values is not None and values.size == 1


def _parse_motion(
    path: Path, body: str, motion_line: int, channel_count: int
) -> tuple[int, float, FloatArray]:
    """Parse what follows the ``MOTION`` keyword: Frames, Frame Time, then the data rows."""
    lines = body.split("\n")
    header = _parse_header(path, lines, motion_line)
    assert header is not None
    frame_count, frame_period = header.frame_count, header.frame_period
    _check_declared_size(path, frame_count, channel_count, header.frames_line)
    index = len(header.lines_before_data)
    data_first_line = motion_line + index
    data_text = "\n".join(lines[index:])
    expected = frame_count * channel_count
    values: FloatArray | None = None
    if channel_count > 0:
        values = _parse_values(data_text)
    if (
        values is None
        or values.size != expected
        or not np.all(np.isfinite(values))
        or np.abs(values).max() > MAX_ABS_VALUE
    ):
        _locate_data_error(path, lines[index:], data_first_line, frame_count, channel_count)
        if values is None:  # pragma: no cover - _locate_data_error always raises here
            raise BVHError(path, "motion data cannot be read", data_first_line)
    if channel_count == 0:
        values = np.zeros((frame_count, 0))
    assert values is not None
    return frame_count, frame_period, values.reshape(frame_count, channel_count)


def _locate_data_error(
    path: Path, lines: list[str], first_line: int, frame_count: int, channel_count: int
) -> None:
    """Scan the data rows one by one and raise a BVHError naming the first bad line."""
    rows = 0
    last_line = first_line - 1  # the 'Frame Time' line, while no row is read
    for offset, line_text in enumerate(lines):
        words = line_text.split()
        if not words:
            continue
        line = first_line + offset
        last_line = line
        rows += 1
        if rows > frame_count:
            raise BVHError(
                path,
                f"more data rows than the {frame_count} frames the header declares; "
                "fix the 'Frames:' line or remove the extra rows",
                line,
            )
        if len(words) != channel_count:
            truncated = rows == frame_count or offset == len(lines) - 1
            hint = " (file truncated?)" if truncated and len(words) < channel_count else ""
            raise BVHError(
                path,
                f"frame {rows - 1} has {len(words)} values, the hierarchy declares "
                f"{channel_count} channels{hint}",
                line,
            )
        row = _parse_values(line_text)
        if row is None or row.size != len(words):
            word = next((w for w in words if not _is_number(w)), line_text.strip())
            raise BVHError(path, f"frame {rows - 1}: '{_shown(word, 20)}' is not a number", line)
        if not np.all(np.isfinite(row)):
            word = words[int(np.flatnonzero(~np.isfinite(row))[0])]
            raise BVHError(
                path, f"frame {rows - 1}: value '{_shown(word, 20)}' is not finite", line
            )
        if np.abs(row).max() > MAX_ABS_VALUE:
            word = words[int(np.argmax(np.abs(row)))]
            raise BVHError(
                path,
                f"frame {rows - 1}: value {_shown(word, 20)} is beyond +-{MAX_ABS_VALUE:g}, "
                "not a measurement",
                line,
            )
    if rows < frame_count:
        raise BVHError(
            path,
            f"the header declares {frame_count} frames but the data has {rows} rows "
            "(file truncated?); fix the 'Frames:' line",
            last_line,
        )
    raise BVHError(path, "motion data cannot be read", first_line)
