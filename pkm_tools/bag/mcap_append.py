"""Batched writing into the open chunk of ``rosbags``' MCAP storage: what the recorder writes
once per wake of its loop."""
from __future__ import annotations

import struct
from typing import Any, Sequence

__all__ = ["McapAppender"]

#: An MCAP Message record's head: opcode 0x05, record length, channel id, sequence, log time, publish time.
MCAP_MESSAGE = struct.Struct("<BQHIQQ")
MCAP_CHUNK_BYTES = 2**20  #: rosbags closes a chunk once it holds more than this (McapWriter.write)


class McapAppender:
    """Appends a batch of messages to the open chunk of rosbags' MCAP storage in one pass.

    ``Writer.write`` builds each record field by field in a BytesIO and checks the connection
    linearly; this does the same bookkeeping (chunk index, times, counts, the chunk closed past
    1 MiB) with one ``struct.pack`` per message, so the file holds the same bytes
    (tests/processes/test_bag_mcap.py and tests/tools/test_bag_append.py compare the two).  It relies on rosbags'
    MCAP writer layout (the pinned rosbags); where that is not found, :meth:`usable` is False
    and the recorder calls ``Writer.write``.
    """

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.storage = writer.storage

    @staticmethod
    def usable(writer: Any) -> bool:
        from rosbags.rosbag2.enums import CompressionMode

        st = getattr(writer, "storage", None)
        chunk = getattr(st, "chunk", None)
        return (type(st).__name__ == "McapWriter" and writer.compression_mode == CompressionMode.NONE
                and all(hasattr(chunk, a) for a in ("bio", "msgs", "message_start_time", "message_end_time"))
                and all(hasattr(st, a) for a in ("channel_stats", "message_start_time", "message_end_time",
                                                 "close_chunk"))
                and all(hasattr(writer, a) for a in ("counts", "min_timestamp", "max_timestamp")))

    def write(self, items: Sequence[tuple[int, int, bytes]]) -> None:
        """``items``: (connection id, timestamp ns, CDR bytes), in bag order."""
        if not items:
            return
        st, w, pack = self.storage, self.writer, MCAP_MESSAGE.pack
        lo, hi = min(t for _, t, _ in items), max(t for _, t, _ in items)
        st.message_start_time = min(lo, st.message_start_time)
        st.message_end_time = max(hi, st.message_end_time)
        w.min_timestamp = min(lo, w.min_timestamp)
        w.max_timestamp = max(hi, w.max_timestamp)
        chunk = st.chunk
        bio, index = chunk.bio, chunk.msgs
        c_lo, c_hi = chunk.message_start_time, chunk.message_end_time
        stats, counts = st.channel_stats, w.counts
        for cid, ts, data in items:
            if ts < c_lo:
                c_lo = ts
            if ts > c_hi:
                c_hi = ts
            index[cid].append((ts, bio.tell()))
            bio.write(pack(5, 22 + len(data), cid, 0, ts, ts))
            bio.write(data)
            stats[cid] += 1
            counts[cid] += 1
            if bio.tell() > MCAP_CHUNK_BYTES:
                chunk.message_start_time, chunk.message_end_time = c_lo, c_hi
                st.close_chunk()
                chunk = st.chunk
                bio, index = chunk.bio, chunk.msgs
                c_lo, c_hi = chunk.message_start_time, chunk.message_end_time
        chunk.message_start_time, chunk.message_end_time = c_lo, c_hi
