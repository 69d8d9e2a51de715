"""``pkm bag reindex DIR``: make a bag readable again after its recorder died (as ``ros2 bag reindex``).

A recorder killed with SIGKILL (or a full disk, a power cut) leaves an MCAP file without its
summary and footer, often cut inside a record, and no ``metadata.yaml``.  The ``rosbags``
reader needs both.  :func:`reindex` reads each MCAP file of the folder record by record,
keeps everything up to the last complete record (a chunk counts only if all of it is there
and it decompresses to its declared size and CRC), and writes it again with the
``rosbags`` writer, so the file gets its summary and footer back and ``metadata.yaml`` is
the one ``rosbags`` writes (version 9, storage ``mcap``, every topic with its type, type
hash, serialization format, offered QoS profiles and message count; start time,
duration, message count).  A file that lost anything is kept beside it as
``<name>.mcap.orig``; several files are merged into the first one's name.

The MCAP framing (https://mcap.dev/spec): after the 8-byte magic, records of
``opcode:u8 length:u64 content``; inside a Chunk (0x06: start u64, end u64,
uncompressed size u64, CRC32 u32, compression string, records bytes) the same framing
again.  Schema (0x03), Channel (0x04) and Message (0x05) records are what a bag is made of.
"""
from __future__ import annotations

import mmap
import os
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

from .folders import BagError, mcap_files

__all__ = ["MAGIC", "ReindexReport", "scan_mcap", "reindex"]

MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END, _OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02


@dataclass
class ReindexReport:
    """What :func:`reindex` found and wrote."""

    files: list[str] = field(default_factory=list)  #: MCAP files read
    messages: int = 0  #: messages written
    chunks: int = 0  #: complete chunks recovered
    complete: bool = True  #: every file ended with its footer (nothing was lost)
    lost_bytes: int = 0  #: bytes after the last complete record (incomplete chunk or record)
    kept: list[str] = field(default_factory=list)  #: originals kept as <name>.orig
    counts: dict[str, int] = field(default_factory=dict)  #: messages per topic

    def summary(self) -> str:
        state = ("complete" if self.complete else
                 f"not closed by its recorder; {self.lost_bytes} bytes after the last complete record dropped")
        kept = f"; original kept as {', '.join(self.kept)}" if self.kept else ""
        return (f"{', '.join(self.files)}: {self.messages} messages in {len(self.counts)} topics, "
                f"{self.chunks} chunks ({state}){kept}")


@dataclass
class _Scan:
    complete: bool = False  #: reached the data end / footer
    end: int = 0  #: offset after the last complete top-level record
    size: int = 0
    chunks: int = 0


def _string(buf: bytes | memoryview, i: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, i)
    i += 4
    if i + n > len(buf):
        raise BagError("string beyond its record")
    return bytes(buf[i:i + n]).decode(), i + n


def _records(buf: bytes | memoryview, start: int = 0) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, content, end offset) of each complete record of ``buf`` from ``start``."""
    mv = memoryview(buf)
    i = start
    while i + 9 <= len(mv):
        op = mv[i]
        (n,) = struct.unpack_from("<Q", mv, i + 1)
        if i + 9 + n > len(mv):
            return
        yield op, mv[i + 9:i + 9 + n], i + 9 + n
        i += 9 + n


def _chunk_records(content: memoryview) -> memoryview | None:
    """The decompressed records of a chunk, or None if it is damaged (size, CRC, compression)."""
    from rosbags.rosbag2.storage_mcap import decompress  # rosbags' own: '', lz4, zstd; checks size and CRC

    try:
        _, _, usize, crc = struct.unpack_from("<QQQI", content, 0)
        compression, i = _string(content, 28)
        (csize,) = struct.unpack_from("<Q", content, i)
        data = bytes(content[i + 8:i + 8 + csize])
        if len(data) != csize:
            return None
        return memoryview(decompress(data, compression, usize, crc))
    except Exception:  # noqa: BLE001 - whatever the decompressor says: not a complete chunk
        return None


def scan_mcap(path: Path, on_record) -> _Scan:
    """Call ``on_record(opcode, content)`` for every Schema, Channel and Message record of the
    complete part of ``path`` (inside complete chunks too), in file order."""
    with open(path, "rb") as fh:  # mapped, not read: a bag may be larger than the memory
        size = os.fstat(fh.fileno()).st_size
        data = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    if not data[:len(MAGIC)] == MAGIC:
        raise BagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    scan = _Scan(end=len(MAGIC), size=size)
    for op, content, end in _records(data, len(MAGIC)):
        if op == _OP_CHUNK:
            inner = _chunk_records(content)
            if inner is None:
                break  # a damaged chunk: what follows cannot be trusted either
            for iop, icontent, _ in _records(inner):
                if iop in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
                    on_record(iop, icontent)
            scan.chunks += 1
        elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
            on_record(op, content)
        elif op in (_OP_DATA_END, _OP_FOOTER):
            scan.end = end
            scan.complete = True
            break
        scan.end = end
    return scan


class _Rewriter:
    """Feeds the records of one or more MCAP files into a ``rosbags`` writer."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, Any] = {}  # channel id (of the file being read) -> writer connection
        self.by_key: dict[tuple, Any] = {}  # the same topic and type in several files: one connection
        self.counts: dict[str, int] = {}
        self.messages = 0

    def new_file(self) -> None:
        self.schemas, self.channels = {}, {}

    def __call__(self, op: int, c: memoryview) -> None:
        if op == _OP_SCHEMA:
            (sid,) = struct.unpack_from("<H", c, 0)
            name, i = _string(c, 2)
            enc, i = _string(c, i)
            (n,) = struct.unpack_from("<I", c, i)
            self.schemas[sid] = (name, enc, bytes(c[i + 4:i + 4 + n]).decode())
        elif op == _OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", c, 0)
            topic, i = _string(c, 4)
            enc, i = _string(c, i)
            (n,) = struct.unpack_from("<I", c, i)
            meta, j, stop = {}, i + 4, i + 4 + n
            while j < stop:
                k, j = _string(c, j)
                v, j = _string(c, j)
                meta[k] = v
            self.channels[cid] = self._connection(topic, enc, self.schemas.get(sid), meta)
        elif op == _OP_MESSAGE:
            cid, _, log_time, _ = struct.unpack_from("<HIQQ", c, 0)
            conn = self.channels.get(cid)
            if conn is None:
                raise BagError(f"message on channel {cid} before its channel record")
            self.writer.write(conn, log_time, bytes(c[22:]))
            self.counts[conn.topic] = self.counts.get(conn.topic, 0) + 1
            self.messages += 1

    def _connection(self, topic: str, encoding: str, schema: tuple[str, str, str] | None, meta: dict[str, str]) -> Any:
        from rosbags.rosbag2.metadata import parse_qos

        if schema is None:
            raise BagError(f"topic {topic}: channel without a schema (not a ROS 2 bag?)")
        msgtype, _, msgdef = schema
        key = (topic, msgtype, encoding)
        if key not in self.by_key:
            qos = parse_qos(meta["offered_qos_profiles"]) if meta.get("offered_qos_profiles") else []
            self.by_key[key] = self.writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=_rihs01(msgtype, msgdef), serialization_format=encoding,
                offered_qos_profiles=qos)
        return self.by_key[key]


def _rihs01(msgtype: str, msgdef: str) -> str:
    """The type hash of the definition stored in the bag (as ``ros2 bag`` puts it in the metadata)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    try:
        store.register(get_types_from_msg(msgdef, msgtype))
        return store.hash_rihs01(msgtype)
    except Exception:  # noqa: BLE001 - an IDL definition or a type unknown here: the bundled typestore
        from .message_types import typestore

        return typestore().hash_rihs01(msgtype)


def reindex(folder: str | Path) -> ReindexReport:
    """Rebuild the bag at ``folder`` from its MCAP file(s) (module docstring); returns what it did."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = Path(folder)
    if not folder.exists():
        raise BagError(f"{folder}: no such bag folder")
    if not folder.is_dir():
        raise BagError(f"{folder}: not a folder (a bag is a folder with metadata.yaml and its MCAP file)")
    files = mcap_files(folder)
    if not files:
        raise BagError(f"{folder}: no .mcap file in it: nothing to reindex")
    with open(files[0], "rb") as fh:
        if fh.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{files[0]}: not an MCAP file (no MCAP magic at the start)", exit_code=1)
    stem = files[0].stem
    work = folder / ".reindex"
    if work.exists():  # left by an interrupted reindex
        shutil.rmtree(work)
    work.mkdir()
    report = ReindexReport(files=[f.name for f in files])
    try:
        writer = Writer(work / stem, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        rw = _Rewriter(writer)
        for f in files:
            rw.new_file()
            scan = scan_mcap(f, rw)
            report.chunks += scan.chunks
            if not scan.complete:
                report.complete = False
                report.lost_bytes += scan.size - scan.end
        if rw.messages == 0 and not report.complete:
            raise BagError(f"{folder}: no complete chunk to recover (the first chunk holds the topic "
                           f"definitions)", exit_code=1)
        writer.close()
        report.messages, report.counts = rw.messages, dict(rw.counts)
        for f in files:  # keep what may still hold something we could not read
            if not report.complete or len(files) > 1:
                orig = f.with_name(f.name + ".orig")
                f.replace(orig)
                report.kept.append(orig.name)
        (work / stem / f"{stem}.mcap").replace(folder / f"{stem}.mcap")
        (work / stem / "metadata.yaml").replace(folder / "metadata.yaml")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return report
