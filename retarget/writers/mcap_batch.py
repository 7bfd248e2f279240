"""An MCAP writer that takes a whole topic at once: the file ``mcap.writer.Writer`` would write.

``mcap.writer.Writer.add_message`` costs ~6 us of Python per message (a record builder, struct packs,
a message-index tuple), ~1 s for the ~185,000 messages of a 36,000-row clip. Here the messages of
one channel arrive as a (count, L) byte matrix (all messages of a topic share one CDR layout, see
``retarget.writers.mcap``); their record headers and message indexes are built with numpy and each
chunk is compressed from contiguous rows.

At its default zstd level the output is byte for byte the file of ``mcap.writer.Writer(stream)``
with its defaults (chunks of
1 MiB, zstd, every index, schemas and channels repeated in the summary, statistics, summary offsets,
summary CRC, no data-section CRC) fed the same calls, one ``add_message`` per row: the same chunk
boundaries (a chunk is closed after the message that takes it past ``chunk_size``), the same
records in the same order; with ``message_indexes=False`` the file of
``mcap.writer.Writer(stream, index_types=IndexType.ALL & ~IndexType.MESSAGE)``: no message index
records (16 bytes a message, uncompressed, after each chunk: 28 % of LAFAN1 -> JVRC-1's file),
which the MCAP specification makes optional (readers then find the messages through the chunk
indexes and the chunks' own records, ``mcap``'s Python reader far slower).
``tests/writers/test_writers_mcap_batch.py`` checks both on clips of a few chunks, so an ``mcap``
upgrade that changes its layout shows up there.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from typing import BinaryIO, Final

import numpy as np
import numpy.typing as npt
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

#: Uncompressed chunk size after which a chunk is closed [bytes] (``mcap.writer.Writer``'s default).
CHUNK_SIZE: Final = 1024 * 1024
#: zstd level of ``mcap.writer.Writer`` (``zstandard.compress``'s default).
MCAP_ZSTD_LEVEL: Final = 3

#: Message record header: opcode, record length, channel id, sequence, log time, publish time [ns].
_MESSAGE_HEADER: Final = np.dtype(
    [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel_id", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)
_MESSAGE_HEADER_SIZE: Final = _MESSAGE_HEADER.itemsize  # 31
_RECORD_PREFIX_SIZE: Final = 9  # opcode (1) + record length (8)


def _record_bytes(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


class _PendingChunk:
    """The records of the chunk being filled, as byte pieces, and its per-channel message index."""

    def __init__(self) -> None:
        self.pieces: list[bytes | memoryview] = []
        self.size = 0  # [bytes]
        self.message_count = 0
        self.start_time = 0  # [ns]
        self.end_time = 0  # [ns]
        #: channel id -> pieces of the (log time [ns], offset in the chunk [bytes]) index
        self.indexes: dict[int, list[npt.NDArray[np.uint64]]] = {}

    def add_record(self, data: bytes) -> None:
        self.pieces.append(data)
        self.size += len(data)


class BatchMcapWriter:
    """Writes an MCAP file, one channel's messages per call (see the module docstring).

    Args:
        stream: binary stream to write to, at the start of the file (not closed here).
        profile: the MCAP profile (``"ros2"``).
        library: the writing library's name and version, stored in the header.
        chunk_size: uncompressed size after which a chunk is closed [bytes].
        zstd_level: zstd compression level of the chunks; at ``MCAP_ZSTD_LEVEL`` the file is the
            one ``mcap.writer.Writer`` writes, at other levels only the compressed chunk bytes (and
            the offsets after them) differ.
        message_indexes: write a message index record per channel after each chunk (False: the
            chunk indexes only, see the module docstring).
    """

    def __init__(
        self,
        stream: BinaryIO,
        *,
        profile: str,
        library: str,
        chunk_size: int = CHUNK_SIZE,
        zstd_level: int = MCAP_ZSTD_LEVEL,
        message_indexes: bool = True,
    ) -> None:
        self._stream = stream
        self._message_indexes = message_indexes
        self._compressor = zstandard.ZstdCompressor(level=zstd_level)
        self._position = stream.tell()  # [bytes]
        self._chunk_size = chunk_size
        self._chunk = _PendingChunk()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._message_counts: dict[int, int] = {}
        self._message_count = 0
        self._start_time = 0  # [ns]
        self._end_time = 0  # [ns]
        self._chunk_count = 0
        self._write(MCAP0_MAGIC)
        self._write(_record_bytes(Header(profile=profile, library=library)))

    def _write(self, data: bytes | memoryview) -> None:
        self._stream.write(data)
        self._position += len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema (to the chunk being filled); returns its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        return self._add_definition(schema)

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Add a channel (to the chunk being filled); returns its id (1, 2, ...)."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self._channels.append(channel)
        return self._add_definition(channel)

    def add_messages(
        self,
        channel_id: int,
        log_times: npt.NDArray[np.int64],
        payloads: npt.NDArray[np.uint8],
    ) -> None:
        """Add one message per row of ``payloads`` on ``channel_id``, in row order.

        As ``mcap.writer.Writer.add_message(channel_id, log_time, data, publish_time, sequence)``
        per row with ``publish_time = log_time`` and ``sequence`` the row index.

        Args:
            channel_id: a registered channel.
            log_times: (count,) log (and publish) times [ns], non-negative.
            payloads: (count, L) message bytes, one message per row.

        Raises:
            ValueError: a negative time, or times and payloads of different lengths.
        """
        times = np.asarray(log_times, dtype=np.int64)
        count = times.shape[0]
        if payloads.ndim != 2 or payloads.shape[0] != count:
            raise ValueError(f"{count} log times but payloads of shape {payloads.shape}")
        if count == 0:
            return
        if int(times.min()) < 0:
            raise ValueError("MCAP log times must be >= 0 ns")
        record_size = _MESSAGE_HEADER_SIZE + payloads.shape[1]
        records = np.empty((count, record_size), dtype=np.uint8)
        header = np.empty(count, dtype=_MESSAGE_HEADER)
        header["opcode"] = Opcode.MESSAGE
        header["length"] = record_size - _RECORD_PREFIX_SIZE
        header["channel_id"] = channel_id
        header["sequence"] = np.arange(count, dtype=np.uint32)
        header["log_time"] = times
        header["publish_time"] = times
        records[:, :_MESSAGE_HEADER_SIZE] = header.view(np.uint8).reshape(count, -1)
        records[:, _MESSAGE_HEADER_SIZE:] = payloads
        unsigned_times = times.astype(np.uint64)
        self._message_counts[channel_id] = self._message_counts.get(channel_id, 0) + count
        if self._message_count == 0:
            self._start_time = int(times[0])
        self._start_time = min(self._start_time, int(times.min()))
        self._end_time = max(self._end_time, int(times.max()))
        self._message_count += count
        first = 0
        while first < count:
            chunk = self._chunk
            # the writer closes the chunk after the first message that takes it past chunk_size
            room = max((self._chunk_size - chunk.size) // record_size + 1, 1)
            last = min(first + room, count)
            taken = last - first
            index = np.empty((taken, 2), dtype=np.uint64)
            index[:, 0] = unsigned_times[first:last]
            index[:, 1] = chunk.size + record_size * np.arange(taken, dtype=np.uint64)
            chunk.indexes.setdefault(channel_id, []).append(index)
            chunk.pieces.append(records[first:last].data.cast("B"))
            if chunk.message_count == 0:
                chunk.start_time = int(times[first])
            chunk.start_time = min(chunk.start_time, int(times[first:last].min()))
            chunk.end_time = max(chunk.end_time, int(times[first:last].max()))
            chunk.message_count += taken
            chunk.size += taken * record_size
            first = last
            self._close_chunk_if_full()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record (outside chunks, where the writer is now)."""
        record = _record_bytes(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(
            MetadataIndex(offset=self._position, length=len(record), name=name)
        )
        self._write(record)

    def _add_definition(self, record: Schema | Channel) -> int:
        """Add a schema or channel record to the chunk being filled (closed when full); its id."""
        self._chunk.add_record(_record_bytes(record))
        self._close_chunk_if_full()
        return record.id

    def _close_chunk_if_full(self) -> None:
        if self._chunk.size > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Write the pending chunk (if it holds a message) and its message indexes."""
        chunk = self._chunk
        if chunk.message_count == 0:
            return
        self._chunk_count += 1
        data: bytes | memoryview = (
            chunk.pieces[0] if len(chunk.pieces) == 1 else b"".join(chunk.pieces)
        )
        compressed = self._compressor.compress(data)
        record = _record_bytes(
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=chunk.start_time,
                message_end_time=chunk.end_time,
                uncompressed_crc=zlib.crc32(data),
                uncompressed_size=chunk.size,
            )
        )
        chunk_start = self._position
        self._write(record)
        index_start = self._position
        offsets: dict[int, int] = {}
        index_records = []
        index_length = 0
        for channel_id, pieces in chunk.indexes.items() if self._message_indexes else ():
            entries = pieces[0] if len(pieces) == 1 else np.concatenate(pieces)
            body = entries.astype("<u8").tobytes()
            offsets[channel_id] = index_start + index_length
            index_record = (
                struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), channel_id, len(body))
                + body
            )
            index_records.append(index_record)
            index_length += len(index_record)
        self._write(b"".join(index_records))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.start_time,
                message_end_time=chunk.end_time,
                chunk_start_offset=chunk_start,
                chunk_length=len(record),
                message_index_offsets=offsets,
                message_index_length=index_length,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=chunk.size,
            )
        )
        self._chunk = _PendingChunk()

    def finish(self) -> None:
        """Write the last chunk, the summary (as ``mcap.writer.Writer.finish``) and the footer."""
        self._close_chunk()
        self._write(_record_bytes(DataEnd(data_section_crc=0)))
        summary_start = self._position
        summary = RecordBuilder()
        offsets: list[SummaryOffset] = []
        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=self._message_counts,
            chunk_count=self._chunk_count,
            message_count=self._message_count,
            message_end_time=self._end_time,
            message_start_time=self._start_time,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        groups: list[tuple[Opcode, list[McapRecord]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.ATTACHMENT_INDEX, []),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + group_start,
                    group_length=summary.count - group_start,
                )
            )
        summary_offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        summary_data = summary.end()
        summary_crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start),
            zlib.crc32(summary_data),
        )
        self._write(summary_data)
        footer = Footer(
            summary_start=summary_start,
            summary_offset_start=summary_offset_start,
            summary_crc=summary_crc,
        )
        self._write(_record_bytes(footer))
        self._write(MCAP0_MAGIC)
