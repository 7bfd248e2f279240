"""The MCAP trajectory (SPEC section 4): ROS 2 messages that Foxglove and ROS 2 tools read as is.

Topics (log time = publish time = header stamp = trajectory time, in nanoseconds):

- ``/joint_states`` (``sensor_msgs/msg/JointState``), one per grid sample: joint names, positions
  [rad], velocities [rad/s] (effort empty), on the grids of the resolution below.
- ``/tf`` (``tf2_msgs/msg/TFMessage``), one per grid sample: ``world`` -> root link (base pose).
- ``/robot_description`` (``std_msgs/msg/String``), once at the first sample, if the URDF is given.
- ``/retarget/step_duration`` and ``/retarget/step_duration_qp`` (``std_msgs/msg/Float64``), one per
  solver step at its start: the grid duration ``n T_s`` and the QP's ``T`` [s];
  ``/retarget/time_dilation``: step duration / source time covered by the step [-].
- ``/retarget/source_time`` (``std_msgs/msg/Float64``), one per grid sample: the source (performer)
  time the robot is at [s from the clip's first frame] (``Trajectory.source_times``).
- ``/retarget/task_errors`` (``std_msgs/msg/Float32MultiArray``), one per solver step at its end:
  every task's error [m or rad] (NaN where the task is inactive in the step), in the order of
  the layout's one dimension, whose label names the tasks (``left_foot.position,...``; the
  same list is the metadata record's ``task_errors``). One message a step for all tasks: as 21
  ``std_msgs/msg/Float64`` topics (one per task) the errors were 8.8 of the shipped clips' 27.4
  MB (310,485 messages, each with its 31-byte record header and a 16-byte message index entry
  that no compression reaches); as one topic of float32 arrays, ~1.2 MB.

Resolution: the positions of ``/joint_states`` and the base pose of ``/tf`` are rounded to the
nearest multiple of ``POSITION_QUANTUM`` (2^-24 ~ 6e-8 rad or m, at most 3e-8 off), the
velocities to ``VELOCITY_QUANTUM`` (2^-14 ~ 6e-5 rad/s, 1e-5 of a 6 rad/s limit): a float64 on a
binary grid ends in zero bits, which the chunks' zstd compresses. The task errors are float32 (6e-8
of their value); the source times and the step durations keep every bit.

The schemas are the ROS 2 ``.msg`` definitions, concatenated as ROS 2 bags and
``mcap-ros2-support`` expect. The messages are CDR-encoded here, vectorised over the whole clip with
numpy (the per-message pure-Python encoder of ``mcap_ros2.writer.Writer`` takes ~3.7 s for 27000
joint states); the tests check that the bytes are identical to that encoder's and decode with
``mcap_ros2.decoder.DecoderFactory``. The file is written a topic at a time by
``retarget.writers.mcap_batch.BatchMcapWriter`` (mcap's own writer spends ~6 us of Python per
message): the records of ``mcap.writer.Writer``, chunks compressed at zstd level ``ZSTD_LEVEL``,
with every index (``MESSAGE_INDEXES``).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt
from mcap.well_known import MessageEncoding, SchemaEncoding

from retarget import __version__
from retarget.trajectory import FloatArray, Trajectory
from retarget.writers.mcap_batch import BatchMcapWriter

WORLD_FRAME: Final = "world"
#: zstd level of the chunks: level 1 compresses ~2.5x faster than mcap's default 3 (0.09 s instead
#: of 0.22 s for the 48 MB of a 36,000-row clip) for a file 1 % larger.
ZSTD_LEVEL: Final = 1

#: Whether the file has message index records (16 bytes a message, uncompressed; optional in the
#: MCAP specification): yes. Without them LAFAN1 -> JVRC-1 is 12.4 MB instead of 17.1 MB, but
#: ``mcap``'s Python reader reads one second of ``/joint_states`` in 8 s instead of 0.3 s (it
#: falls back to reading the whole file; measured 2026-12-22 under load).
MESSAGE_INDEXES: Final = True

#: Grid of the written positions [rad, m, s] and velocities [rad/s, m/s] (see the module
#: docstring).
POSITION_QUANTUM: Final = 2.0**-24
VELOCITY_QUANTUM: Final = 2.0**-14
#: Topic of every task's error per step (see the module docstring).
TASK_ERRORS_TOPIC: Final = "/retarget/task_errors"

_SEPARATOR: Final = "=" * 80
_TIME_MSG: Final = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER_MSG: Final = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"


def _concatenate(*definitions: str) -> str:
    return f"\n{_SEPARATOR}\n".join(d.rstrip("\n") for d in definitions) + "\n"


#: ROS 2 message definitions (``.msg`` text with their dependencies), by type name.
MESSAGE_DEFINITIONS: Final[dict[str, str]] = {
    "sensor_msgs/msg/JointState": _concatenate(
        "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n",
        _HEADER_MSG,
        _TIME_MSG,
    ),
    "tf2_msgs/msg/TFMessage": _concatenate(
        "geometry_msgs/TransformStamped[] transforms\n",
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/Transform transform\n",
        _HEADER_MSG,
        _TIME_MSG,
        "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
        "geometry_msgs/Quaternion rotation\n",
        "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n",
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ),
    "std_msgs/msg/Float64": "float64 data\n",
    "std_msgs/msg/Float32MultiArray": _concatenate(
        "MultiArrayLayout layout\nfloat32[] data\n",
        "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\nuint32 data_offset\n",
        "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride\n",
    ),
    "std_msgs/msg/String": "string data\n",
}

_CDR_LITTLE_ENDIAN: Final = b"\x00\x01\x00\x00"


class _CdrLayout:
    """Builds one CDR (little endian) message template and records where the variable fields are.

    Offsets are in bytes from the start of the message (encapsulation header included); alignment
    is relative to the end of the 4-byte encapsulation header, as CDR requires.
    """

    def __init__(self) -> None:
        self.buffer = bytearray(_CDR_LITTLE_ENDIAN)

    def _align(self, size: int) -> None:
        padding = (-(len(self.buffer) - 4)) % size
        self.buffer.extend(b"\0" * padding)

    def uint32(self, value: int = 0) -> int:
        self._align(4)
        offset = len(self.buffer)
        self.buffer.extend(struct.pack("<I", value))
        return offset

    def string(self, value: str) -> None:
        data = value.encode("utf-8")
        self.uint32(len(data) + 1)
        self.buffer.extend(data + b"\0")

    def float64s(self, count: int) -> int:
        """Reserve ``count`` float64 values; returns their offset."""
        if count:
            self._align(8)
        offset = len(self.buffer)
        self.buffer.extend(b"\0" * (8 * count))
        return offset

    def float32s(self, count: int) -> int:
        """Reserve ``count`` float32 values; returns their offset."""
        if count:
            self._align(4)
        offset = len(self.buffer)
        self.buffer.extend(b"\0" * (4 * count))
        return offset

    def stamp(self) -> int:
        """Reserve a ``builtin_interfaces/Time``; returns its offset (int32 sec, uint32 nanosec)."""
        offset = self.uint32()
        self.uint32()
        return offset

    def template(self, count: int) -> npt.NDArray[np.uint8]:
        """(count, L) copies of the message bytes built so far."""
        row = np.frombuffer(bytes(self.buffer), dtype=np.uint8)
        return np.tile(row, (count, 1))


def _put(messages: npt.NDArray[np.uint8], offset: int, values: npt.NDArray[np.generic]) -> None:
    """Copy the bytes of per-message ``values`` (count, ...) to ``offset`` of each message row.

    Callers pass explicitly little-endian dtypes (``<f8``, ``<u4``), as CDR_LE requires.
    """
    raw = np.ascontiguousarray(values).reshape(messages.shape[0], -1)
    as_bytes = raw.view(np.uint8).reshape(messages.shape[0], -1)
    messages[:, offset : offset + as_bytes.shape[1]] = as_bytes


def _put_stamps(messages: npt.NDArray[np.uint8], offset: int, ns: npt.NDArray[np.int64]) -> None:
    """Write ``builtin_interfaces/Time`` stamps (int32 sec, uint32 nanosec) of times ``ns``."""
    stamps = np.empty((ns.shape[0], 2), dtype="<u4")
    stamps[:, 0] = (ns // 1_000_000_000).astype("<i4").view("<u4")
    stamps[:, 1] = (ns % 1_000_000_000).astype("<u4")
    _put(messages, offset, stamps)


def encode_joint_states(
    ns: npt.NDArray[np.int64],
    names: tuple[str, ...],
    positions: FloatArray,
    velocities: FloatArray,
) -> npt.NDArray[np.uint8]:
    """CDR-encoded ``sensor_msgs/msg/JointState`` messages, one row each (count, L)."""
    layout = _CdrLayout()
    stamp = layout.stamp()
    layout.string("")
    layout.uint32(len(names))
    for name in names:
        layout.string(name)
    layout.uint32(len(names))
    position = layout.float64s(len(names))
    layout.uint32(len(names))
    velocity = layout.float64s(len(names))
    layout.uint32(0)
    messages = layout.template(len(ns))
    _put_stamps(messages, stamp, ns)
    _put(messages, position, np.asarray(positions, dtype="<f8"))
    _put(messages, velocity, np.asarray(velocities, dtype="<f8"))
    return messages


def encode_transforms(
    ns: npt.NDArray[np.int64],
    parent_frame: str,
    child_frame: str,
    translations: FloatArray,
    quaternions_xyzw: FloatArray,
) -> npt.NDArray[np.uint8]:
    """CDR-encoded ``tf2_msgs/msg/TFMessage`` messages holding one transform each (count, L)."""
    layout = _CdrLayout()
    layout.uint32(1)
    stamp = layout.stamp()
    layout.string(parent_frame)
    layout.string(child_frame)
    translation = layout.float64s(3)
    rotation = layout.float64s(4)
    messages = layout.template(len(ns))
    _put_stamps(messages, stamp, ns)
    _put(messages, translation, np.asarray(translations, dtype="<f8"))
    _put(messages, rotation, np.asarray(quaternions_xyzw, dtype="<f8"))
    return messages


def encode_float64s(values: FloatArray) -> npt.NDArray[np.uint8]:
    """CDR-encoded ``std_msgs/msg/Float64`` messages (count, 12)."""
    layout = _CdrLayout()
    offset = layout.float64s(1)
    values = np.asarray(values, dtype="<f8").reshape(-1, 1)
    messages = layout.template(values.shape[0])
    _put(messages, offset, values)
    return messages


def encode_float32_arrays(label: str, values: FloatArray) -> npt.NDArray[np.uint8]:
    """CDR-encoded ``std_msgs/msg/Float32MultiArray`` messages, one per row of ``values``
    (count, n): one layout dimension named ``label`` of size and stride ``n``, no offset."""
    rows = np.asarray(values, dtype="<f4")
    rows = rows.reshape(rows.shape[0], -1)
    width = rows.shape[1]
    layout = _CdrLayout()
    layout.uint32(1)  # one dimension
    layout.string(label)
    layout.uint32(width)  # size
    layout.uint32(width)  # stride
    layout.uint32(0)  # data_offset
    layout.uint32(width)
    offset = layout.float32s(width)
    messages = layout.template(rows.shape[0])
    _put(messages, offset, rows)
    return messages


def encode_string(text: str) -> bytes:
    """CDR-encoded ``std_msgs/msg/String``."""
    layout = _CdrLayout()
    layout.string(text)
    return bytes(layout.buffer)


def quantize(values: FloatArray, quantum: float) -> FloatArray:
    """``values`` rounded to the nearest multiple of ``quantum`` (a power of two: exact)."""
    return np.rint(np.asarray(values, dtype=np.float64) / quantum) * quantum


def to_nanoseconds(times: FloatArray) -> npt.NDArray[np.int64]:
    """Times [s] as integer nanoseconds (rounded)."""
    return np.rint(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)


def task_error_label(task_names: Sequence[str]) -> str:
    """The label of ``/retarget/task_errors``' dimension: the task names in order, comma-separated."""
    return ",".join(task_names)


@dataclass
class _Topics:
    """Channels registered on a writer, by topic."""

    writer: BatchMcapWriter
    schemas: dict[str, int]
    channels: dict[str, int]

    def channel(self, topic: str, datatype: str) -> int:
        if datatype not in self.schemas:
            self.schemas[datatype] = self.writer.register_schema(
                name=datatype,
                encoding=SchemaEncoding.ROS2,
                data=MESSAGE_DEFINITIONS[datatype].encode(),
            )
        if topic not in self.channels:
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=MessageEncoding.CDR, schema_id=self.schemas[datatype]
            )
        return self.channels[topic]

    def write(
        self, topic: str, datatype: str, ns: npt.NDArray[np.int64], messages: npt.NDArray[np.uint8]
    ) -> None:
        self.writer.add_messages(self.channel(topic, datatype), ns, messages)


def _step_times(trajectory: Trajectory) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Start and end of each solver step [ns]."""
    start = np.asarray(trajectory.step_start_times, dtype=np.float64)
    end = start + np.asarray(trajectory.step_durations, dtype=np.float64)
    return to_nanoseconds(start), to_nanoseconds(end)


def time_dilation(trajectory: Trajectory) -> FloatArray:
    """Per step: the time its source frame interval took / the source time it covers [-].

    1 is real time, 2 twice slower. The sub-steps of one frame interval (a fast target split into
    pieces) share the interval's figure: each alone covers only part of a frame.
    """
    frames = np.asarray(trajectory.step_frames, dtype=np.int64)
    durations = np.asarray(trajectory.step_durations, dtype=np.float64)
    if frames.size == 0:
        return np.zeros(0)
    new = np.r_[True, frames[1:] != frames[:-1]]
    starts = np.flatnonzero(new)
    group = np.cumsum(new) - 1
    before = np.r_[frames[0] - 1, frames[starts[1:] - 1]]
    advanced = np.maximum(frames[starts] - before, 1)
    totals = np.add.reduceat(durations, starts)
    return np.asarray((totals / (advanced * trajectory.source_frame_period))[group])


def write_mcap(
    trajectory: Trajectory,
    path: Path,
    *,
    urdf_text: str | None = None,
    root_link: str = "base_link",
) -> None:
    """Write ``trajectory`` as an MCAP file of ROS 2 messages (topics in the module docstring).

    Args:
        trajectory: the motion to write.
        path: file to write (overwritten).
        urdf_text: the robot's URDF, published once on ``/robot_description`` (optional).
        root_link: name of the URDF root link, the child frame of ``world`` on ``/tf``.
    """
    ns = to_nanoseconds(trajectory.times)
    step_start, step_end = _step_times(trajectory)
    with Path(path).open("wb") as stream:
        writer = BatchMcapWriter(
            stream,
            profile="ros2",
            library=f"retarget {__version__}",
            zstd_level=ZSTD_LEVEL,
            message_indexes=MESSAGE_INDEXES,
        )
        topics = _Topics(writer, {}, {})
        if urdf_text is not None and ns.size:
            message = np.frombuffer(encode_string(urdf_text), dtype=np.uint8)[None, :]
            topics.write("/robot_description", "std_msgs/msg/String", ns[:1], message)
        topics.write(
            "/joint_states",
            "sensor_msgs/msg/JointState",
            ns,
            encode_joint_states(
                ns,
                trajectory.joint_names,
                quantize(trajectory.joint_positions, POSITION_QUANTUM),
                quantize(trajectory.joint_velocities, VELOCITY_QUANTUM),
            ),
        )
        topics.write(
            "/tf",
            "tf2_msgs/msg/TFMessage",
            ns,
            encode_transforms(
                ns,
                WORLD_FRAME,
                root_link,
                quantize(trajectory.base_positions, POSITION_QUANTUM),
                quantize(trajectory.base_quaternions, POSITION_QUANTUM),
            ),
        )
        float64 = "std_msgs/msg/Float64"
        topics.write(
            "/retarget/source_time",
            float64,
            ns,
            encode_float64s(trajectory.source_times()),
        )
        topics.write(
            "/retarget/step_duration",
            float64,
            step_start,
            encode_float64s(trajectory.step_durations),
        )
        topics.write(
            "/retarget/step_duration_qp",
            float64,
            step_start,
            encode_float64s(trajectory.step_durations_qp),
        )
        topics.write(
            "/retarget/time_dilation",
            float64,
            step_start,
            encode_float64s(time_dilation(trajectory)),
        )
        tasks = tuple(trajectory.task_errors)
        if tasks:
            errors = np.stack([trajectory.task_errors[task] for task in tasks], axis=1)
            topics.write(
                TASK_ERRORS_TOPIC,
                "std_msgs/msg/Float32MultiArray",
                step_end,
                encode_float32_arrays(task_error_label(tasks), errors),
            )
        writer.add_metadata("retarget", _metadata(trajectory, root_link))
        writer.finish()


def _metadata(trajectory: Trajectory, root_link: str) -> dict[str, str]:
    """The run's scalar facts, as MCAP metadata strings."""
    return {
        "robot_name": trajectory.robot_name,
        "method": trajectory.method,
        "root_link": root_link,
        "control_period": repr(float(trajectory.control_period)),
        "source_frame_period": repr(float(trajectory.source_frame_period)),
        "fixed_base": str(trajectory.fixed_base).lower(),
        "task_levels": json.dumps(trajectory.task_levels, sort_keys=True),
        "task_errors": json.dumps(list(trajectory.task_errors)),
        "fallback_steps": str(int(np.count_nonzero(trajectory.fallback_steps))),
        "metadata": json.dumps(trajectory.metadata, default=str, sort_keys=True),
    }
