"""MCAP: every message decodes as ROS 2 (mcap reader + mcap_ros2 decoder) and matches the CSV."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from writers_trajectories import URDFS

from retarget.trajectory import Trajectory
from retarget.writers.csv import read_csv, write_csv
from retarget.writers.mcap import (
    MESSAGE_DEFINITIONS,
    POSITION_QUANTUM,
    TASK_ERRORS_TOPIC,
    VELOCITY_QUANTUM,
    encode_float32_arrays,
    encode_float64s,
    encode_joint_states,
    encode_transforms,
    task_error_label,
    to_nanoseconds,
    write_mcap,
)


@pytest.fixture(scope="module")
def decoded(
    jvrc1_trajectory: Trajectory, tmp_path_factory: pytest.TempPathFactory
) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, str], tuple[list[str], np.ndarray]]:
    """Messages by topic (log time, decoded message), schema names by topic, and the CSV."""
    folder = tmp_path_factory.mktemp("mcap")
    write_mcap(
        jvrc1_trajectory,
        folder / "clip.mcap",
        urdf_text=URDFS["jvrc1"].read_text(),
        root_link="base_link",
    )
    write_csv(jvrc1_trajectory, folder / "clip.csv")
    topics: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    schemas: dict[str, str] = {}
    with (folder / "clip.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, ros_message in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr"
            topics[channel.topic].append((message.log_time, ros_message))
            assert schema is not None
            schemas[channel.topic] = schema.name
    return topics, schemas, read_csv(folder / "clip.csv")


def _assert_on_grid(written: np.ndarray, exact: np.ndarray, quantum: float) -> None:
    """``written`` is ``exact`` rounded to the nearest multiple of ``quantum``."""
    assert np.all(np.abs(written - exact) <= 0.5 * quantum)
    np.testing.assert_array_equal(written / quantum, np.rint(written / quantum))
    assert np.max(np.abs(written - exact)) > 0.01 * quantum  # rounded, not copied


def test_joint_states_match_the_csv(decoded: Any, jvrc1_trajectory: Trajectory) -> None:
    topics, schemas, (header, table) = decoded
    assert schemas["/joint_states"] == "sensor_msgs/msg/JointState"
    states = topics["/joint_states"]
    assert len(states) == table.shape[0] == jvrc1_trajectory.sample_count
    log_times = np.array([t for t, _ in states])
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in states])
    np.testing.assert_array_equal(log_times, stamps)
    assert np.max(np.abs(log_times * 1e-9 - table[:, 0])) < 1e-9
    assert all(list(m.name) == header[8:] for _, m in states)
    positions = np.array([m.position for _, m in states])
    # within half a quantum of the trajectory, on the binary grid; the CSV 1e-7 beside it
    _assert_on_grid(positions, jvrc1_trajectory.joint_positions, POSITION_QUANTUM)
    np.testing.assert_allclose(positions, table[:, 8:], rtol=0, atol=1e-7)
    velocities = np.array([m.velocity for _, m in states])
    _assert_on_grid(velocities, jvrc1_trajectory.joint_velocities, VELOCITY_QUANTUM)
    assert all(len(m.effort) == 0 for _, m in states)


def test_tf_carries_the_base_pose_of_the_csv(decoded: Any) -> None:
    topics, schemas, (_, table) = decoded
    assert schemas["/tf"] == "tf2_msgs/msg/TFMessage"
    messages = topics["/tf"]
    assert len(messages) == table.shape[0]
    transforms = [m.transforms[0] for _, m in messages]
    assert {(t.header.frame_id, t.child_frame_id) for t in transforms} == {("world", "base_link")}
    translation = np.array(
        [
            [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
            for t in transforms
        ]
    )
    rotation = np.array(
        [
            [
                t.transform.rotation.x,
                t.transform.rotation.y,
                t.transform.rotation.z,
                t.transform.rotation.w,
            ]
            for t in transforms
        ]
    )
    np.testing.assert_allclose(translation, table[:, 1:4], rtol=0, atol=1e-7)
    np.testing.assert_allclose(rotation, table[:, 4:8], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(
        translation / POSITION_QUANTUM, np.rint(translation / POSITION_QUANTUM)
    )


def test_step_topics_and_robot_description(decoded: Any, jvrc1_trajectory: Trajectory) -> None:
    topics, schemas, _ = decoded
    ((time0, description),) = topics["/robot_description"]
    assert time0 == 0 and description.data == URDFS["jvrc1"].read_text()
    durations = topics["/retarget/step_duration"]
    assert schemas["/retarget/step_duration"] == "std_msgs/msg/Float64"
    np.testing.assert_array_equal([m.data for _, m in durations], jvrc1_trajectory.step_durations)
    np.testing.assert_array_equal(
        [t for t, _ in durations], to_nanoseconds(jvrc1_trajectory.step_start_times)
    )
    qp = [m.data for _, m in topics["/retarget/step_duration_qp"]]
    np.testing.assert_array_equal(qp, jvrc1_trajectory.step_durations_qp)
    dilation = np.array([m.data for _, m in topics["/retarget/time_dilation"]])
    np.testing.assert_allclose(
        dilation, jvrc1_trajectory.step_durations / jvrc1_trajectory.source_frame_period
    )
    assert dilation.max() > 2.0  # the synthetic clip slows down 3x in its middle
    assert schemas[TASK_ERRORS_TOPIC] == "std_msgs/msg/Float32MultiArray"
    messages = topics[TASK_ERRORS_TOPIC]
    tasks = list(jvrc1_trajectory.task_errors)
    assert "left_foot.position" in tasks
    step_ends = jvrc1_trajectory.step_start_times + jvrc1_trajectory.step_durations
    np.testing.assert_array_equal([t for t, _ in messages], to_nanoseconds(step_ends))
    for _, message in messages:
        (dimension,) = message.layout.dim
        assert dimension.label.split(",") == tasks
        assert dimension.size == dimension.stride == len(tasks) == len(message.data)
    written = np.array([m.data for _, m in messages])
    for column, task in enumerate(tasks):  # every step's error, as float32 (NaN: inactive)
        exact = np.asarray(jvrc1_trajectory.task_errors[task], dtype=np.float32)
        np.testing.assert_array_equal(written[:, column].astype(np.float32), exact)


def test_source_time_is_the_performer_time_of_every_sample(
    decoded: Any, jvrc1_trajectory: Trajectory
) -> None:
    topics, schemas, (_, table) = decoded
    assert schemas["/retarget/source_time"] == "std_msgs/msg/Float64"
    messages = topics["/retarget/source_time"]
    assert len(messages) == table.shape[0]
    np.testing.assert_array_equal([t for t, _ in messages], to_nanoseconds(table[:, 0]))
    source = np.array([m.data for _, m in messages])
    np.testing.assert_array_equal(source, jvrc1_trajectory.source_times())
    assert np.all(np.diff(source) >= 0)
    # the synthetic clip slows down in its middle: the robot's time runs ahead of the source's
    assert table[-1, 0] - table[0, 0] > 1.3 * (source[-1] - source[0]) > 0


def _reference_bytes(datatype: str, message: dict[str, Any]) -> bytes:
    return serialize_dynamic(datatype, MESSAGE_DEFINITIONS[datatype])[datatype](message)


def test_vectorised_cdr_is_byte_identical_to_mcap_ros2(jvrc1_trajectory: Trajectory) -> None:
    trajectory = jvrc1_trajectory
    rows = [0, 1, trajectory.sample_count - 1]
    ns = to_nanoseconds(trajectory.times)[rows] + np.array([0, 3 * 10**9 + 7, 0])
    ours = encode_joint_states(
        ns,
        trajectory.joint_names,
        trajectory.joint_positions[rows],
        trajectory.joint_velocities[rows],
    )
    ours_tf = encode_transforms(
        ns, "world", "base_link", trajectory.base_positions[rows], trajectory.base_quaternions[rows]
    )
    for i, row in enumerate(rows):
        stamp = {"sec": int(ns[i] // 10**9), "nanosec": int(ns[i] % 10**9)}
        joint_state = {
            "header": {"stamp": stamp, "frame_id": ""},
            "name": list(trajectory.joint_names),
            "position": trajectory.joint_positions[row].tolist(),
            "velocity": trajectory.joint_velocities[row].tolist(),
            "effort": [],
        }
        assert ours[i].tobytes() == _reference_bytes("sensor_msgs/msg/JointState", joint_state)
        x, y, z = trajectory.base_positions[row].tolist()
        qx, qy, qz, qw = trajectory.base_quaternions[row].tolist()
        tf = {
            "transforms": [
                {
                    "header": {"stamp": stamp, "frame_id": "world"},
                    "child_frame_id": "base_link",
                    "transform": {
                        "translation": {"x": x, "y": y, "z": z},
                        "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
                    },
                }
            ]
        }
        assert ours_tf[i].tobytes() == _reference_bytes("tf2_msgs/msg/TFMessage", tf)
    value = encode_float64s(np.array([0.125]))[0].tobytes()
    assert value == _reference_bytes("std_msgs/msg/Float64", {"data": 0.125})
    errors = np.array([[0.5, -1.25, np.nan], [3e-9, 0.0, 2.0]])
    arrays = encode_float32_arrays("a.position,b,c", errors)
    for row, message in zip(errors, arrays, strict=True):
        layout = {"dim": [{"label": "a.position,b,c", "size": 3, "stride": 3}], "data_offset": 0}
        reference = _reference_bytes(
            "std_msgs/msg/Float32MultiArray", {"layout": layout, "data": row.tolist()}
        )
        assert message.tobytes() == reference


def test_the_task_errors_label_names_the_tasks_in_order() -> None:
    assert task_error_label(["left_foot.position", "posture"]) == "left_foot.position,posture"


def test_without_urdf_there_is_no_robot_description(
    tmp_path: Path, jvrc1_trajectory: Trajectory
) -> None:
    write_mcap(jvrc1_trajectory, tmp_path / "a.mcap")
    with (tmp_path / "a.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    topics = {channel.topic for channel in summary.channels.values()}
    assert "/robot_description" not in topics and "/joint_states" in topics
    assert summary.statistics is not None
    assert summary.statistics.message_end_time == to_nanoseconds(jvrc1_trajectory.times)[-1]


def test_sub_steps_of_one_frame_share_its_time_dilation() -> None:
    from dataclasses import replace

    from writers_trajectories import make_trajectory

    from retarget.writers.mcap import time_dilation

    base = make_trajectory("jvrc1", steps=6)
    period = base.source_frame_period
    # frames 1, 2 (split in 3 sub-steps), 3 (twice slower), then 5 (two frames in one step)
    trajectory = replace(
        base,
        step_frames=np.array([1, 2, 2, 2, 3, 5]),
        step_durations=np.array([1.0, 0.2, 0.3, 0.5, 2.0, 2.0]) * period,
    )
    np.testing.assert_allclose(time_dilation(trajectory), [1.0, 1.0, 1.0, 1.0, 2.0, 1.0])
