"""An MCAP writer that builds a whole chunk of fixed-layout messages at once with numpy.

``mcap.writer.Writer`` costs about 11 us per ``add_message`` in Python (measured here), which
at the run log's five messages per 10 ms record instant is more than MuJoCo's own step. The
run log's high-rate messages have one fixed size per channel (:mod:`mjbench.io.cdr`), so a
chunk of T record instants is a (T, row bytes) array: each row holds the Message records of
every fixed channel for one instant (opcode, length, channel id, sequence, log and publish
time, CDR payload), filled column by column. Occasional variable messages (the 3-D scene,
events) are spliced in after the row they follow. The chunk's MessageIndex records are
computed from the same offsets.

Everything else (header, schemas, channels, metadata, attachments, chunk records, the
summary with its chunk, attachment and metadata indexes, statistics and summary offsets, the
footer) is written with ``mcap.records``' own serializers, in the order and form
``mcap.writer.Writer`` uses, so any MCAP reader reads the file (tested with ``mcap``'s
indexed and streaming readers). Schemas and channels are written in the data section
before the first chunk that uses them, so a file cut after any chunk (SIGKILL) still
reads with a streaming reader.

Only ``mcap``'s public API is used (``mcap.records``, ``mcap.data_stream.RecordBuilder``,
``mcap.opcode``; tests/test_layering.py checks that no private ``mcap`` name is). Before
issue 11 the sink closed a chunk with ``mcap.writer.Writer``'s name-mangled
``_Writer__finalize_chunk``; ``Writer.flush()`` (mcap 1.6: finish the chunk in progress and
flush the stream) is the public way, should a sink ever use ``Writer`` again.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MCAP_MAGIC = b"\x89MCAP0\r\n"
MESSAGE_HEADER = np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                           ("log_time", "<u8"), ("publish_time", "<u8")])  # packed: 31 bytes
assert MESSAGE_HEADER.itemsize == 31


class FixedRows:
    """T record instants of C fixed-size channels, to be written as one run of rows.

    Args:
        channel_ids: (C,) the channels, in the order their messages appear in each row.
        payloads: C arrays, each (T,) of a fixed-size dtype (or (T, size) uint8): the messages.
        log_times: (T,) int64 log time of each row (ns); publish time is the same.
    """

    def __init__(self, channel_ids, payloads, log_times):
        self.channel_ids = tuple(int(c) for c in channel_ids)
        self.payloads = [np.ascontiguousarray(p).view(np.uint8).reshape(len(log_times), -1) for p in payloads]
        self.log_times = np.asarray(log_times, dtype=np.int64)
        self.sizes = [p.shape[1] for p in self.payloads]
        self.rows = int(self.log_times.shape[0])


class BlockWriter:
    """Write an MCAP file to ``stream`` (a binary file object); see the module docstring.

    Args:
        stream: where to write (``flush`` is called after every chunk).
        compression: "zstd" (default) or "" (none).
        level: zstd level.
    """

    def __init__(self, stream, *, compression: str = "zstd", level: int = 3):
        self._stream = stream
        self.compression = compression
        self._compressor = zstandard.ZstdCompressor(level=level) if compression == "zstd" else None
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        self._offset = 0
        self._finished = False

    # ------------------------------------------------------------------ records

    def _emit(self, *records) -> int:
        """Write records to the stream; return the offset of the first."""
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        data = builder.end()
        start = self._offset
        self._stream.write(data)
        self._offset += len(data)
        return start

    def start(self, profile: str = "", library: str = "mjbench") -> None:
        self._stream.write(MCAP_MAGIC)
        self._offset = len(MCAP_MAGIC)
        self._emit(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._emit(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict | None = None) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._emit(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict) -> None:
        record = Metadata(name=name, metadata=dict(data))
        builder = RecordBuilder()
        record.write(builder)
        encoded = builder.end()
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(encoded), name=name))
        self._stream.write(encoded)
        self._offset += len(encoded)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        record = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        builder = RecordBuilder()
        record.write(builder)
        encoded = builder.end()
        self._attachment_indexes.append(AttachmentIndex(offset=self._offset, length=len(encoded), create_time=create_time,
                                                        log_time=log_time, data_size=len(data), name=name,
                                                        media_type=media_type))
        self._stream.write(encoded)
        self._offset += len(encoded)

    # ------------------------------------------------------------------ chunks

    def write_chunk(self, fixed: FixedRows | None, extras=()) -> None:
        """One chunk: the rows of ``fixed`` and the ``extras`` (``(after_row, channel_id,
        log_time_ns, data)``, spliced after that row's fixed messages, -1 = before the first
        row; in the order given within a row). Written and flushed: readable after a SIGKILL."""
        extras = sorted(extras, key=lambda e: e[0])  # stable: keeps the given order within a row
        T = fixed.rows if fixed is not None else 0
        if T == 0 and not extras:
            return
        pieces: list[bytes] = []
        index: dict[int, list] = defaultdict(list)  # channel -> [(times array, offsets array)]
        extra_records = []
        for after, channel_id, log_time, data in extras:
            header = struct.pack("<BQHIQQ", Opcode.MESSAGE, 2 + 4 + 8 + 8 + len(data), channel_id, 0, log_time, log_time)
            extra_records.append((int(after), int(channel_id), int(log_time), header + bytes(data)))
        if T:
            row_bytes = sum(31 + size for size in fixed.sizes)
            rows = np.empty((T, row_bytes), dtype=np.uint8)
            header = np.zeros(T, dtype=MESSAGE_HEADER)
            header["opcode"] = Opcode.MESSAGE
            header["log_time"] = fixed.log_times
            header["publish_time"] = fixed.log_times
            within = []
            position = 0
            for channel_id, payload, size in zip(fixed.channel_ids, fixed.payloads, fixed.sizes):
                header["length"] = 2 + 4 + 8 + 8 + size
                header["channel_id"] = channel_id
                rows[:, position : position + 31] = header.view(np.uint8).reshape(T, 31)
                rows[:, position + 31 : position + 31 + size] = payload
                within.append(position)
                position += 31 + size
            # bytes of extras before each row's start: extras after row r move every later row
            shift = np.zeros(T + 1, dtype=np.int64)
            for after, _, _, record in extra_records:
                shift[max(after, -1) + 1] += len(record)
            row_start = np.arange(T, dtype=np.int64) * row_bytes + np.cumsum(shift)[:T]
            for channel_id, offset in zip(fixed.channel_ids, within):
                index[channel_id].append((fixed.log_times, row_start + offset))
            flat = rows.reshape(-1)
            cursor = 0
            extra_offset = 0
            for after, channel_id, log_time, record in extra_records:
                stop = (min(after, T - 1) + 1) * row_bytes
                if stop > cursor:
                    pieces.append(flat[cursor:stop].tobytes())
                    extra_offset += stop - cursor
                    cursor = stop
                index[channel_id].append((np.array([log_time], dtype=np.int64), np.array([extra_offset], dtype=np.int64)))
                pieces.append(record)
                extra_offset += len(record)
            if cursor < flat.size:
                pieces.append(flat[cursor:].tobytes())
        else:
            offset = 0
            for _, channel_id, log_time, record in extra_records:
                index[channel_id].append((np.array([log_time], dtype=np.int64), np.array([offset], dtype=np.int64)))
                pieces.append(record)
                offset += len(record)
        body = b"".join(pieces)
        times = [t for parts in index.values() for t, _ in parts]
        start_time = int(min(int(t.min()) for t in times))
        end_time = int(max(int(t.max()) for t in times))
        compressed = self._compressor.compress(body) if self._compressor is not None else body
        chunk = Chunk(compression=self.compression, data=compressed, message_start_time=start_time,
                      message_end_time=end_time, uncompressed_crc=zlib.crc32(body), uncompressed_size=len(body))
        chunk_start = self._offset
        self._emit(chunk)
        chunk_length = self._offset - chunk_start
        message_index_start = self._offset
        offsets = {}
        encoded = []
        position = message_index_start
        for channel_id in sorted(index):
            parts = index[channel_id]
            t = np.concatenate([p[0] for p in parts])
            o = np.concatenate([p[1] for p in parts])
            order = np.argsort(o, kind="stable")  # file order (= time order for the run log)
            pairs = np.empty((t.size, 2), dtype="<u8")
            pairs[:, 0] = t[order]
            pairs[:, 1] = o[order]
            record = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + 16 * t.size, channel_id, 16 * t.size) + pairs.tobytes()
            offsets[channel_id] = position
            position += len(record)
            encoded.append(record)
            self._counts[channel_id] += int(t.size)
            self._message_count += int(t.size)
        data = b"".join(encoded)
        self._stream.write(data)
        self._offset += len(data)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start_time, message_end_time=end_time, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=len(data),
            compression=self.compression, compressed_size=len(compressed), uncompressed_size=len(body)))
        self._start_time = start_time if self._start_time is None else min(self._start_time, start_time)
        self._end_time = max(self._end_time, end_time)
        self._stream.flush()

    # ------------------------------------------------------------------ summary

    def finish(self) -> None:
        """Write the data end, the summary and the footer (does not close the stream)."""
        if self._finished:
            return
        self._finished = True
        self._emit(DataEnd(data_section_crc=0))
        summary_start = self._offset
        builder = RecordBuilder()
        groups = []

        def group(opcode, records):
            start = builder.count
            for record in records:
                record.write(builder)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                        group_length=builder.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=len(self._attachment_indexes), channel_count=len(self._channels),
            channel_message_counts=dict(self._counts), chunk_count=len(self._chunk_indexes),
            message_count=self._message_count, message_end_time=self._end_time,
            message_start_time=self._start_time or 0, metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
        self._stream.write(summary)
        self._offset += len(summary)
        self._emit(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._stream.write(MCAP_MAGIC)
        self._stream.flush()


__all__ = ["BlockWriter", "FixedRows"]
