"""A robot's settings file (``retarget.toml`` beside its URDF): parsing and validation.

The file is declarative; every key is explained in ``robots/README.md``. Example::

    name = "jvrc1"
    urdf = "jvrc_description/urdf/jvrc1.urdf"   # relative to this file
    control_period = 0.005                      # [s]

    [frames]              # semantic body (retarget.body) -> URDF frame
    pelvis = "PELVIS_S"
    left_foot = "l_ankle"

    [frame_offsets]       # body -> [x, y, z] point of its frame the tasks act on [m]
    left_hand = [0.26, 0.0, -0.018]

    [soles.left_foot]     # sole centre in the foot frame [m], size [m]
    offset = [0.037, 0.0, -0.108]
    length = 0.225
    width = 0.084

    [locked_joints]       # joint -> fixed position [rad]
    [reference_pose]      # joint -> angle of the standing reference [rad]
    [velocity_limits]     # joint -> operating velocity limit [rad/s], overrides the URDF
    [position_limits]     # joint -> [lower, upper] operating range [rad], within the URDF's
    [weights]             # task weights
    [self_collision]      # link pairs to check or not, beside the automatic choice
    add = [["left_hand_link", "torso_link"]]
    drop = [["left_knee_link", "right_knee_link"]]
    dampers = true        # self-collision dampers in the IK step (robots with geometry)
    influence = 0.05      # their influence distance d_i [m]
    security = 0.005      # their security distance d_s [m]

Names of frames and joints are checked against the URDF when the robot is loaded
(``retarget.robot.loading``), not here.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from retarget.body import LANDMARKS, TASK_BODIES
from retarget.errors import RobotModelError
from retarget.robot.geometry import Sole

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: Name of the settings file next to a URDF.
SETTINGS_FILE_NAME: Final = "retarget.toml"
#: Control period used when a robot's settings give none [s].
DEFAULT_CONTROL_PERIOD: Final = 0.005
#: Task weights used when a robot's settings give none.
DEFAULT_WEIGHTS: Final = {"pelvis": 1.0, "hands": 1.0, "torso": 0.3, "head": 0.3, "posture": 0.01}
#: Keys allowed in ``[weights]`` (``leg_reach``: a share in 0..1, ``retarget.mapping.segments``;
#: ``foot_inward`` [m], ``retarget.mapping.settings.robot_mapping_settings``).
WEIGHT_KEYS: Final = frozenset(
    {*TASK_BODIES, "feet", "hands", "posture", "segments", "leg_segments", "leg_reach"}
    | {"foot_inward", "foot_yaw_margin"}
)
#: Keys allowed in ``[frames]``.
FRAME_KEYS: Final = (*TASK_BODIES, *LANDMARKS)

_TOP_KEYS: Final = frozenset(
    {
        "name",
        "description",
        "urdf",
        "control_period",
        "frames",
        "frame_offsets",
        "soles",
        "locked_joints",
        "reference_pose",
        "velocity_limits",
        "position_limits",
        "weights",
        "self_collision",
    }
)
_SOLE_KEYS: Final = frozenset({"offset", "length", "width"})


@dataclass(frozen=True)
class RobotSettings:
    """What the tool needs to know of a robot beyond its URDF.

    Attributes:
        name: robot name (the settings' ``name``, else its folder's name).
        urdf: the URDF file (absolute).
        frames: semantic body or landmark (``retarget.body.TASK_BODIES``, ``LANDMARKS``) -> frame
        name.
        frame_offsets: task body -> (3,) offset [m] in its ``frames`` frame of the point its task
            acts on (a robot without a hand link: H1's forearm end on its elbow link).
        soles: foot body -> sole in the foot frame.
        locked_joints: joint -> locked position [rad or m] (removed from the model).
        reference_pose: joint -> angle of the standing reference [rad]; joints not named are at 0
            (clipped into their limits). Empty: a natural stance is found from the neutral one
            (``retarget.robot.reference``).
        control_period: default output grid period T_s [s].
        velocity_limits: joint -> operating velocity limit [rad/s], replacing the URDF's.
        position_limits: joint -> ``(lower, upper)`` operating position range [rad or m],
            replacing the URDF's (checked to lie within it when the robot is loaded).
        weights: task weights (keys from ``WEIGHT_KEYS``).
        description: one line for ``retarget robots``.
        self_collision_add: link pairs the self-collision check checks beside its automatic choice.
        self_collision_drop: link pairs it leaves out (``retarget.quality.collision_model``).
        self_collision_dampers: keep those pairs apart in the IK step (``retarget.capsules``).
        self_collision_influence: the dampers' influence distance d_i [m].
        self_collision_security: their security distance d_s [m], ``0 <= d_s < d_i``.
        source: the settings file, or ``None`` when the settings were made by detection.
    """

    name: str
    urdf: Path
    frames: dict[str, str]
    soles: dict[str, Sole]
    frame_offsets: dict[str, np.ndarray] = field(default_factory=dict)
    locked_joints: dict[str, float] = field(default_factory=dict)
    reference_pose: dict[str, float] = field(default_factory=dict)
    control_period: float = DEFAULT_CONTROL_PERIOD
    velocity_limits: dict[str, float] = field(default_factory=dict)
    position_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    description: str = ""
    source: Path | None = None
    self_collision_add: tuple[tuple[str, str], ...] = ()
    self_collision_drop: tuple[tuple[str, str], ...] = ()
    self_collision_dampers: bool = True
    self_collision_influence: float = 0.05
    self_collision_security: float = 0.005


def find_key_line(text: str, key: str, table: str | None = None) -> int | None:
    """1-based line where ``key`` is assigned or opens a table in TOML ``text`` (best effort).

    Args:
        text: the TOML text.
        key: the key.
        table: look only after the ``[table]`` header (e.g. ``frames``), when it is there.
    """
    start = 0
    if table is not None:
        header = re.search(rf"^[ \t]*\[[ \t]*{re.escape(table)}\s*\]", text, re.MULTILINE)
        start = header.end() if header else 0
    pattern = re.compile(rf'^[ \t]*(\[+[ \t]*)?("?){re.escape(key)}\2\s*(=|\]|\.)', re.MULTILINE)
    match = pattern.search(text, start)
    return text.count("\n", 0, match.start()) + 1 if match else None


class _Reader:
    """Typed access to a parsed settings table, raising one-line ``RobotModelError``s."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.text = text

    def fail(self, key: str, message: str) -> RobotModelError:
        return RobotModelError(self.path, message, line=find_key_line(self.text, key))

    def number(self, value: Any, key: str, *, positive: bool = False) -> float:
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise self.fail(key, f"'{key}' must be a finite number, got {value!r}")
        if positive and value <= 0.0:
            raise self.fail(key, f"'{key}' must be > 0, got {value!r}")
        return float(value)

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"'{key}' must be a non-empty string, got {value!r}")
        return value

    def table(self, data: dict[str, Any], key: str) -> dict[str, Any]:
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(key, f"'{key}' must be a table ([{key}])")
        return value

    def numbers(
        self, data: dict[str, Any], key: str, *, positive: bool = False
    ) -> dict[str, float]:
        return {
            name: self.number(v, name, positive=positive)
            for name, v in self.table(data, key).items()
        }

    def pairs(self, data: dict[str, Any], key: str, entry: str) -> tuple[tuple[str, str], ...]:
        """``[key] entry = [["a", "b"], ...]``: pairs of names."""
        value = self.table(data, key).get(entry, [])
        bad = f"'{entry}' in [{key}] must be a list of [name, name] pairs"
        if not isinstance(value, list):
            raise self.fail(entry, f"{bad}, got {value!r}")
        out = []
        for pair in value:
            if not isinstance(pair, list) or len(pair) != 2:
                raise self.fail(entry, f"{bad}, got {pair!r}")
            out.append((self.string(pair[0], entry), self.string(pair[1], entry)))
        return tuple(out)

    def ranges(self, data: dict[str, Any], key: str) -> dict[str, tuple[float, float]]:
        out = {}
        for name, value in self.table(data, key).items():
            if not isinstance(value, list) or len(value) != 2:
                raise self.fail(name, f"'{name}' in [{key}] must be [lower, upper], got {value!r}")
            low, high = (self.number(v, name) for v in value)
            if not low < high:
                raise self.fail(name, f"'{name}' in [{key}]: lower must be < upper, got {value!r}")
            out[name] = (low, high)
        return out


def parse_settings(path: str | Path, *, urdf: str | Path | None = None) -> RobotSettings:
    """Read and validate a ``retarget.toml``.

    Args:
        path: the settings file.
        urdf: the URDF to use instead of the file's ``urdf`` key (a URDF given on the command line
            with this file beside it). Without it, ``urdf`` is required, relative to the file.

    Raises:
        RobotModelError: the file is missing, not TOML, has an unknown key or a value of the wrong
            type
            (the message names the file and line).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise RobotModelError(path, f"cannot read robot settings: {e.strerror or e}") from e
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        match = re.search(r"line (\d+)", str(e))
        message = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
        raise RobotModelError(
            path, f"not valid TOML: {message}", line=int(match.group(1)) if match else None
        ) from e
    reader = _Reader(path, text)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise reader.fail(
            unknown[0], f"unknown key '{unknown[0]}'; allowed keys: {', '.join(sorted(_TOP_KEYS))}"
        )

    name = reader.string(data["name"], "name") if "name" in data else path.parent.name
    if urdf is not None:
        urdf_path = Path(urdf)
    elif "urdf" in data:
        urdf_path = path.parent / reader.string(data["urdf"], "urdf")
    else:
        raise RobotModelError(path, "missing key 'urdf' (the URDF path, relative to this file)")
    control_period = (
        reader.number(data["control_period"], "control_period", positive=True)
        if "control_period" in data
        else DEFAULT_CONTROL_PERIOD
    )

    frames = {k: reader.string(v, k) for k, v in reader.table(data, "frames").items()}
    bad = sorted(set(frames) - set(FRAME_KEYS))
    if bad:
        raise reader.fail(
            bad[0], f"unknown body '{bad[0]}' in [frames]; allowed: {', '.join(FRAME_KEYS)}"
        )

    frame_offsets = {}
    for body, value in reader.table(data, "frame_offsets").items():
        if body not in TASK_BODIES:
            raise reader.fail(
                body,
                f"unknown body '{body}' in [frame_offsets]; allowed: {', '.join(TASK_BODIES)}",
            )
        if not isinstance(value, list) or len(value) != 3:
            raise reader.fail(body, f"'{body}' in [frame_offsets] must be [x, y, z] in metres")
        frame_offsets[body] = np.array([reader.number(v, body) for v in value])

    soles = {}
    for foot, table in reader.table(data, "soles").items():
        if foot not in ("left_foot", "right_foot"):
            raise reader.fail(
                f"soles.{foot}", f"[soles.{foot}]: soles are for 'left_foot' and 'right_foot'"
            )
        if not isinstance(table, dict) or set(table) != _SOLE_KEYS:
            raise reader.fail(
                f"soles.{foot}", f"[soles.{foot}] needs exactly the keys offset, length, width"
            )
        offset = table["offset"]
        if not isinstance(offset, list) or len(offset) != 3:
            raise reader.fail(f"soles.{foot}", f"[soles.{foot}] offset must be [x, y, z] in metres")
        soles[foot] = Sole(
            offset=np.array([reader.number(v, "offset") for v in offset]),
            length=reader.number(table["length"], "length", positive=True),
            width=reader.number(table["width"], "width", positive=True),
        )

    weights = dict(DEFAULT_WEIGHTS)
    given_weights = reader.numbers(data, "weights")
    bad = sorted(set(given_weights) - WEIGHT_KEYS)
    if bad:
        raise reader.fail(
            bad[0], f"unknown weight '{bad[0]}'; allowed: {', '.join(sorted(WEIGHT_KEYS))}"
        )
    negative = [k for k, v in given_weights.items() if v < 0.0]
    if negative:
        raise reader.fail(negative[0], f"weight '{negative[0]}' must be >= 0")
    weights.update(given_weights)
    collision_keys = {"add", "drop", "dampers", "influence", "security"}
    collision = reader.table(data, "self_collision")
    unknown_collision = sorted(set(collision) - collision_keys)
    if unknown_collision:
        raise reader.fail(
            unknown_collision[0],
            f"unknown key '{unknown_collision[0]}' in [self_collision]; allowed: "
            + ", ".join(sorted(collision_keys)),
        )
    collision_dampers = collision.get("dampers", True)
    if not isinstance(collision_dampers, bool):
        raise reader.fail("dampers", "[self_collision] dampers must be true or false")
    influence = reader.number(collision.get("influence", 0.05), "influence", positive=True)
    security = reader.number(collision.get("security", 0.005), "security")
    if not 0.0 <= security < influence:
        raise reader.fail(
            "security",
            f"[self_collision] needs 0 <= security < influence, got {security} and {influence}",
        )

    return RobotSettings(
        name=name,
        urdf=urdf_path.resolve(),
        frames=frames,
        soles=soles,
        frame_offsets=frame_offsets,
        locked_joints=reader.numbers(data, "locked_joints"),
        reference_pose=reader.numbers(data, "reference_pose"),
        control_period=control_period,
        velocity_limits=reader.numbers(data, "velocity_limits", positive=True),
        position_limits=reader.ranges(data, "position_limits"),
        weights=weights,
        description=reader.string(data["description"], "description")
        if "description" in data
        else "",
        source=path.resolve(),
        self_collision_add=reader.pairs(data, "self_collision", "add"),
        self_collision_drop=reader.pairs(data, "self_collision", "drop"),
        self_collision_dampers=collision_dampers,
        self_collision_influence=influence,
        self_collision_security=security,
    )
