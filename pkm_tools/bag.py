"""rosbag2 bags (MCAP storage, metadata version 9) written with ``rosbags`` from raw CDR.

The :class:`Recorder` node subscribes with ``raw=True`` (the serialized CDR bytes are
written as received; nothing is deserialized on the way), on the fast path of
:mod:`pkm_ros.common`.  The bag's typestore is the ROS 2 one of ``rosbags`` plus
the pkm_msgs definitions registered from their ``.msg`` text, so the bag carries the
definitions of every type it holds (MCAP schemas) and reads back anywhere.

Timestamps: sim time (the latest ``/clock`` the recorder has seen, in ns), like
``ros2 bag record --use-sim-time``; before the first clock, 0.
"""
from __future__ import annotations

import importlib
import struct
import sys
import threading
from pathlib import Path
from typing import Any, Iterable, Sequence

__all__ = ["pkm_msgs_definitions", "typestore", "Recorder", "bag_info", "read_bag", "import_type"]


def import_type(type_name: str) -> Any:
    """'pkg/msg/Type' (or 'pkg/Type') -> the Python message class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _msg_dirs() -> list[Path]:
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("pkm_msgs")) / "msg")
    except Exception:  # noqa: BLE001 - not in an ament index: fall back below
        pass
    dirs.append(Path(sys.prefix) / "share" / "pkm_msgs" / "msg")
    dirs.append(Path(__file__).resolve().parents[1] / "msgs" / "msg")
    return [d for d in dirs if d.is_dir()]


def pkm_msgs_definitions() -> dict[str, str]:
    """'pkm_msgs/msg/Name' -> .msg text, from the installed package (or the source tree)."""
    for d in _msg_dirs():
        files = sorted(d.glob("*.msg"))
        if files:
            return {f"pkm_msgs/msg/{f.stem}": f.read_text() for f in files}
    raise FileNotFoundError("pkm_msgs .msg files not found (looked in the ament index, <prefix>/share and msgs/msg)")


def typestore() -> Any:
    """The rosbags typestore: ROS 2 (Kilted if known, else Jazzy) plus pkm_msgs."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(getattr(Stores, "ROS2_KILTED", Stores.ROS2_JAZZY))
    types: dict[str, Any] = {}
    for name, text in pkm_msgs_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


class Recorder:
    """Record topics (raw CDR) into a new rosbag2 MCAP bag at ``path`` while spun.

    ``topics``: {topic name: 'pkg/msg/Type'}.  Call :meth:`attach` with a node (a
    :class:`~pkm_ros.common.HotNode` for the fast path) before spinning it, and
    :meth:`close` at the end.  :attr:`counts` holds the messages written per topic.
    """

    def __init__(self, path: str | Path | None, topics: dict[str, str], depth: int = 10000) -> None:
        self.path = None if path is None else Path(path)
        self.topics = dict(topics)
        self.depth = depth
        self.counts: dict[str, int] = {t: 0 for t in topics}
        self.clock_ns = 0
        self.last_stamp: dict[str, int] = {}
        self.subscriptions: list[Any] = []
        self._writer = None
        self._conns: dict[str, Any] = {}
        self._lock = threading.Lock()
        if self.path is not None:
            from rosbags.rosbag2 import StoragePlugin, Writer

            store = typestore()
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
            for topic, tname in self.topics.items():
                self._conns[topic] = self._writer.add_connection(topic, tname, typestore=store)

    def attach(self, node: Any) -> None:
        from pkm_ros.common import control_qos

        for topic, tname in self.topics.items():
            cls = import_type(tname)
            cb = self._make_callback(topic)
            if hasattr(node, "hot_subscription"):
                sub = node.hot_subscription(cls, topic, cb, control_qos(self.depth), raw=True)
            else:
                sub = node.create_subscription(cls, topic, cb, control_qos(self.depth), raw=True)
            self.subscriptions.append(sub)

    def _make_callback(self, topic: str):
        is_clock = topic.rstrip("/").endswith("clock")
        conn = self._conns.get(topic)
        writer = self._writer
        counts = self.counts

        def cb(data: bytes) -> None:
            if is_clock and len(data) >= 12:
                sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                ns = sec * 1_000_000_000 + nsec
                if ns > self.clock_ns:
                    self.clock_ns = ns
                self.last_stamp[topic] = ns
            with self._lock:
                if writer is not None and conn is not None:
                    writer.write(conn, self.clock_ns, data)
                counts[topic] += 1
        return cb

    def matched(self) -> dict[str, int]:
        """Publishers matched per topic (recording starts losslessly once they are all > 0)."""
        return {s.topic_name: s.get_publisher_count() for s in self.subscriptions}

    def close(self) -> None:
        with self._lock:
            if self._writer is not None:
                self._writer.close()
                self._writer = None


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the bag, deserialized: topic -> [(timestamp ns, message)], in bag order."""
    from rosbags.rosbag2 import Reader

    store = typestore()
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in set(topics)]
        for conn, ts, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append((ts, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def bag_info(path: str | Path) -> str:
    """A summary like ``ros2 bag info``: storage, duration, counts and types per topic."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        dur = reader.duration * 1e-9 if reader.message_count else 0.0
        import yaml

        meta = yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = [Path(path) / f for f in meta.get("relative_file_paths", [])]
        lines = [
            f"Files:             {', '.join(f.name for f in files)}",
            f"Bag size:          {sum(f.stat().st_size for f in files if f.exists()) / 1e6:.2f} MB",
            f"Storage id:        {meta.get('storage_identifier', '?')}",
            f"Version:           {meta.get('version', '?')}",
            f"Duration:          {dur:.6f} s (sim time)",
            f"Start:             {reader.start_time * 1e-9 if reader.message_count else 0.0:.6f} s",
            f"End:               {reader.end_time * 1e-9 if reader.message_count else 0.0:.6f} s",
            f"Messages:          {reader.message_count}",
            "Topic information:",
        ]
        for c in sorted(reader.connections, key=lambda c: c.topic):
            lines.append(f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | "
                         f"Serialization Format: {c.ext.serialization_format}")
    return "\n".join(lines)


def topic_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic in a bag."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def default_topics(names: Sequence[str] | None = None, namespace: str = "") -> dict[str, str]:
    """{resolved topic: type} of the node set's topics (all of them, or the keys ``names``), as
    the nodes of a set in ``namespace`` name them (:func:`pkm_ros.names.resolve_topic`)."""
    from pkm_ros.names import resolve_topic
    from pkm_ros.common import TOPICS, topic_types

    types = topic_types()
    out = {}
    for key, topic in TOPICS.items():
        if names is not None and key not in names and topic not in names:
            continue
        out[resolve_topic(topic, namespace)] = types[key]
    return out
