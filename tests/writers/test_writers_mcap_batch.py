"""BatchMcapWriter writes the very file of mcap's own Writer fed one message at a time."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from retarget.writers.mcap_batch import BatchMcapWriter

Batch = tuple[str, np.ndarray, np.ndarray]  # topic, log times [ns], payloads (count, L)


def _batches(seed: int) -> list[Batch]:
    """Topics of different message sizes: chunks closed inside and across topics, one empty."""
    rng = np.random.default_rng(seed)
    batches: list[Batch] = []
    for topic, count, size in (
        ("/big", 3000, 1500),  # ~4.5 MiB: several chunks
        ("/empty", 0, 8),
        ("/small_a", 20000, 12),
        ("/small_b", 7, 40),
        ("/medium", 900, 333),
    ):
        times = np.sort(rng.integers(0, 10**11, count))
        payloads = rng.integers(0, 256, (count, size), dtype=np.uint8)
        payloads[:, : size // 2] = 7  # compressible halves
        batches.append((topic, times, payloads))
    return batches


def _reference(batches: list[Batch], chunk_size: int, message_indexes: bool = True) -> bytes:
    stream = io.BytesIO()
    indexes = IndexType.ALL if message_indexes else IndexType.ALL & ~IndexType.MESSAGE
    writer = McapWriter(
        stream, chunk_size=chunk_size, compression=CompressionType.ZSTD, index_types=indexes
    )
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("pkg/msg/Raw", "ros2msg", b"uint8[] data\n")
    for topic, times, payloads in batches:
        channel = writer.register_channel(topic, "cdr", schema)
        for sequence, (stamp, payload) in enumerate(zip(times.tolist(), payloads, strict=True)):
            writer.add_message(channel, stamp, payload.tobytes(), stamp, sequence)
    writer.add_metadata("run", {"a": "1", "b": "two"})
    writer.finish()
    return stream.getvalue()


def _batched(batches: list[Batch], chunk_size: int, message_indexes: bool = True) -> bytes:
    stream = io.BytesIO()
    writer = BatchMcapWriter(
        stream,
        profile="ros2",
        library="test",
        chunk_size=chunk_size,
        message_indexes=message_indexes,
    )
    schema = writer.register_schema("pkg/msg/Raw", "ros2msg", b"uint8[] data\n")
    for topic, times, payloads in batches:
        writer.add_messages(writer.register_channel(topic, "cdr", schema), times, payloads)
    writer.add_metadata("run", {"a": "1", "b": "two"})
    writer.finish()
    return stream.getvalue()


@pytest.mark.parametrize("message_indexes", [True, False])
@pytest.mark.parametrize("chunk_size", [1024 * 1024, 4096, 10])
def test_file_is_byte_identical_to_the_mcap_writer(chunk_size: int, message_indexes: bool) -> None:
    batches = _batches(seed=chunk_size)
    ours = _batched(batches, chunk_size, message_indexes)
    assert ours == _reference(batches, chunk_size, message_indexes)
    if not message_indexes:
        assert len(ours) < len(_batched(batches, chunk_size)) - 16 * 20000
    reader = make_reader(io.BytesIO(ours))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == sum(len(t) for _, t, _ in batches)
    if chunk_size == 1024 * 1024:
        assert summary.statistics.chunk_count > 4  # chunks closed inside /big and across topics
    big = [m for _, c, m in reader.iter_messages(topics=["/big"])]
    np.testing.assert_array_equal([m.log_time for m in big], batches[0][1])
    assert [m.sequence for m in big] == list(range(len(batches[0][1])))
    assert big[5].data == batches[0][2][5].tobytes()


def test_a_file_without_messages_matches_too() -> None:
    assert _batched([], 1024) == _reference([], 1024)
    empty = [("/none", np.zeros(0, dtype=np.int64), np.zeros((0, 4), dtype=np.uint8))]
    assert _batched(empty, 1024) == _reference(empty, 1024)


def test_negative_times_and_mismatched_rows_are_refused() -> None:
    writer = BatchMcapWriter(io.BytesIO(), profile="ros2", library="test")
    channel = writer.register_channel("/a", "cdr", 0)
    with pytest.raises(ValueError, match=">= 0"):
        writer.add_messages(channel, np.array([-1]), np.zeros((1, 4), dtype=np.uint8))
    with pytest.raises(ValueError, match="2 log times"):
        writer.add_messages(channel, np.array([0, 1]), np.zeros((3, 4), dtype=np.uint8))
