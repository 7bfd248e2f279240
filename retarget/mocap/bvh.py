"""BVH parsing: the HIERARCHY block into a skeleton, the MOTION block into one numpy array.

Handles any channel order, 3 or 6 (or any subset of the six) channels per joint, ``End Site``
blocks, CRLF line ends, tabs and blank lines. The hierarchy (a few hundred lines) is read token by
token so errors carry line numbers; the motion block is converted in one numpy call, and only when
that fails is it scanned line by line to find the offending line.

Every problem with the file raises ``retarget.errors.BVHError(path, message, line=...)``.
"""

from __future__ import annotations

import math
import re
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
            raise self.error(f"expected '{word}', found '{token.text}'", token.line)
        return token

    def number(self, what: str) -> float:
        token = self.next(what)
        try:
            value = float(token.text)
        except ValueError:
            raise self.error(f"expected {what}, found '{token.text}'", token.line) from None
        if not math.isfinite(value):
            raise self.error(f"{what} is not finite ('{token.text}')", token.line)
        return value

    def parse(self) -> tuple[BVHJoint, ...]:
        first = self.next("'HIERARCHY'")
        if first.text.upper() != "HIERARCHY":
            raise self.error(
                f"not a BVH file: expected 'HIERARCHY' at the start, found '{first.text[:40]}'",
                first.line,
            )
        keyword = self.next("'ROOT'")
        if keyword.text.upper() != "ROOT":
            raise self.error(f"expected 'ROOT', found '{keyword.text}'", keyword.line)
        self.joint(parent=-1, keyword=keyword)
        following = self.next("'MOTION'")
        if following.text.upper() == "ROOT":
            raise self.error("several ROOT joints are not supported; keep one skeleton per file")
        if following.text.upper() != "MOTION":
            raise self.error(f"expected 'MOTION', found '{following.text}'", following.line)
        return tuple(self.joints)

    def joint(self, parent: int, keyword: _Token) -> None:
        name_token = self.next("a joint name")
        name = name_token.text
        if name == "{":
            raise self.error(f"'{keyword.text}' has no name", name_token.line)
        # Joint names may contain spaces in some exporters: join words up to the brace.
        while self.position < len(self.tokens) and self.tokens[self.position].text != "{":
            name += " " + self.next("'{'").text
        if any(j.name == name for j in self.joints):
            raise self.error(f"joint name '{name}' appears twice", name_token.line)
        self.expect("{")
        self.expect("OFFSET")
        offset = np.array([self.number("an OFFSET value") for _ in range(3)])
        self.expect("CHANNELS")
        count_token = self.next("the channel count")
        try:
            count = int(count_token.text)
        except ValueError:
            raise self.error(
                f"expected the channel count, found '{count_token.text}'", count_token.line
            ) from None
        if not 0 <= count <= 6:
            raise self.error(f"channel count must be 0..6, found {count}", count_token.line)
        channels = []
        for _ in range(count):
            token = self.next("a channel name")
            canonical = _CHANNEL_LOOKUP.get(token.text.lower())
            if canonical is None:
                raise self.error(f"unknown channel '{token.text}'", token.line)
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
        while True:
            token = self.next("'JOINT', 'End Site' or '}'")
            word = token.text.upper()
            if word == "}":
                return
            if word == "JOINT":
                self.joint(parent=index, keyword=token)
            elif word == "END":
                self.end_site(parent=index, keyword=token)
            else:
                raise self.error(
                    f"expected 'JOINT', 'End Site' or '}}', found '{token.text}'", token.line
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
        raise BVHError(path, f"expected '{key}: <value>', found '{line_text.strip()[:40]}'", line)
    return value.strip()


def read_bvh(path: str | Path) -> BVHClip:
    """Read a BVH file.

    Args:
        path: the file.

    Returns:
        The parsed clip (file units, file axes, rotations in degrees).

    Raises:
        BVHError: the file is missing, a directory, unreadable, or malformed.
    """
    path = Path(path)
    if path.is_dir():
        raise BVHError(path, "is a directory, not a BVH file; give the path of a .bvh file")
    if not path.exists():
        raise BVHError(path, "no such file; check the path")
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise BVHError(path, f"cannot be read ({error.strerror})") from error
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_bvh(text, path)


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
    assert match is not None  # parse() raises when MOTION is missing
    motion_line = _line_of_offset(text, match.start())
    frame_count, frame_period, values = _parse_motion(
        path, text[match.end() :], motion_line, parser.channel_count
    )
    del frame_count
    return BVHClip(path=path, joints=joints, frame_period=frame_period, channel_values=values)


def _parse_motion(
    path: Path, body: str, motion_line: int, channel_count: int
) -> tuple[int, float, FloatArray]:
    """Parse what follows the ``MOTION`` keyword: Frames, Frame Time, then the data rows."""
    lines = body.split("\n")
    # lines[0] is the rest of the MOTION line (empty); file line of lines[i] is motion_line + i.
    header: list[tuple[int, str]] = []
    index = 1
    while index < len(lines) and len(header) < 2:
        if lines[index].strip():
            header.append((motion_line + index, lines[index]))
        index += 1
    if len(header) < 1:
        raise BVHError(path, "file ends after MOTION; expected 'Frames: N'", motion_line)
    frames_line, frames_text = header[0]
    frames_value = _header_value(frames_text, "Frames", path, frames_line)
    try:
        frame_count = int(frames_value)
    except ValueError:
        raise BVHError(
            path, f"frame count must be an integer, found '{frames_value}'", frames_line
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
            path, f"frame time must be a number of seconds, found '{period_value}'", period_line
        ) from None
    if not math.isfinite(frame_period) or frame_period <= 0.0:
        raise BVHError(
            path,
            f"frame time must be a positive number of seconds, found {period_value}",
            period_line,
        )
    data_first_line = motion_line + index
    data_text = "\n".join(lines[index:])
    expected = frame_count * channel_count
    values: FloatArray | None = None
    if channel_count > 0:
        try:
            values = np.array(data_text.split(), dtype=np.float64)
        except ValueError:
            values = None
    if values is None or values.size != expected or not np.all(np.isfinite(values)):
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
    last_line = first_line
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
        for word in words:
            try:
                value = float(word)
            except ValueError:
                raise BVHError(
                    path, f"frame {rows - 1}: '{word[:20]}' is not a number", line
                ) from None
            if not math.isfinite(value):
                raise BVHError(path, f"frame {rows - 1}: value '{word}' is not finite", line)
    if rows < frame_count:
        raise BVHError(
            path,
            f"the header declares {frame_count} frames but the data has {rows} rows "
            "(file truncated?); fix the 'Frames:' line",
            last_line,
        )
    raise BVHError(path, "motion data cannot be read", first_line)
