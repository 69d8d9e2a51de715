"""rosbag2 bags (MCAP storage, metadata version 9) written with ``rosbags`` from raw CDR.

The :class:`Recorder` node subscribes with ``raw=True`` (the serialized CDR bytes are
written as received; nothing is deserialized on the way), on the fast path of
:mod:`pkm_ros.common`.  The bag's typestore is the ROS 2 one of ``rosbags`` plus
the pkm_msgs definitions registered from their ``.msg`` text, so the bag carries the
definitions of every type it holds (MCAP schemas) and reads back anywhere.

Timestamps: sim time (the latest ``/clock`` the recorder has seen, in ns), like
``ros2 bag record --use-sim-time``; before the first clock, 0.

QoS: each topic's entry in ``metadata.yaml`` carries ``offered_qos_profiles``, the QoS of
its publishers as the ROS graph reports them when the topic's first message arrives (as
``ros2 bag record`` does), so ``ros2 bag play`` offers the same again (``tf_static``
transient local).  ``tf_static`` is subscribed transient local: the recorder gets the
static frames even when it starts after the simulator.
"""
from __future__ import annotations

import importlib
import struct
import threading
from pathlib import Path
from typing import Any, Iterable, Sequence

from .bag_types import pkm_msgs_definitions, typestore  # noqa: F401  (part of this module's API)

__all__ = ["pkm_msgs_definitions", "typestore", "Recorder", "bag_info", "read_bag", "import_type"]


def import_type(type_name: str) -> Any:
    """'pkg/msg/Type' (or 'pkg/Type') -> the Python message class."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def bag_qos(profile: Any) -> Any:
    """An rclpy QoSProfile as a rosbags ``Qos`` (what ``offered_qos_profiles`` holds)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def t(d: Any) -> QosTime:
        return QosTime(*divmod(int(d.nanoseconds), 1_000_000_000))

    return Qos(QosHistory[profile.history.name], int(profile.depth), QosReliability[profile.reliability.name],
               QosDurability[profile.durability.name], t(profile.deadline), t(profile.lifespan),
               QosLiveliness[profile.liveliness.name], t(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def _latched(topic: str) -> bool:
    """Topics published once, transient local (subscribed likewise, to get what came before)."""
    return topic.rstrip("/").rsplit("/", 1)[-1] == "tf_static"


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
        self._conns: dict[str, Any] = {}  # added at a topic's first message (then its publishers are known)
        self._node: Any = None
        self._store: Any = None
        self._lock = threading.Lock()
        if self.path is not None:
            from rosbags.rosbag2 import StoragePlugin, Writer

            self._store = typestore()
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()

    def attach(self, node: Any) -> None:
        from rclpy.qos import DurabilityPolicy

        from pkm_ros.common import control_qos

        self._node = node
        for topic, tname in self.topics.items():
            cls = import_type(tname)
            cb = self._make_callback(topic)
            qos = control_qos(self.depth)
            if _latched(topic):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            if hasattr(node, "hot_subscription"):
                sub = node.hot_subscription(cls, topic, cb, qos, raw=True)
            else:
                sub = node.create_subscription(cls, topic, cb, qos, raw=True)
            self.subscriptions.append(sub)

    def _connection(self, topic: str) -> Any:
        """The bag connection of ``topic`` (under the lock), added with its publishers' offered QoS."""
        conn = self._conns.get(topic)
        if conn is None and self._writer is not None:
            offered = []
            if self._node is not None:
                try:
                    offered = [bag_qos(i.qos_profile) for i in self._node.get_publishers_info_by_topic(topic)]
                except Exception:  # noqa: BLE001 - a node being destroyed: record without the profiles
                    offered = []
            conn = self._conns[topic] = self._writer.add_connection(
                topic, self.topics[topic], typestore=self._store, offered_qos_profiles=offered)
        return conn

    def _make_callback(self, topic: str):
        is_clock = topic.rstrip("/").endswith("clock")
        counts = self.counts

        def cb(data: bytes) -> None:
            if is_clock and len(data) >= 12:
                sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                ns = sec * 1_000_000_000 + nsec
                if ns > self.clock_ns:
                    self.clock_ns = ns
                self.last_stamp[topic] = ns
            with self._lock:
                writer = self._writer
                if writer is not None:
                    writer.write(self._conns.get(topic) or self._connection(topic), self.clock_ns, data)
                counts[topic] += 1
        return cb

    def matched(self) -> dict[str, int]:
        """Publishers matched per topic (recording starts losslessly once they are all > 0)."""
        return {s.topic_name: s.get_publisher_count() for s in self.subscriptions}

    def close(self) -> None:
        """Finish the bag; topics that had no message are listed too (count 0)."""
        with self._lock:
            if self._writer is not None:
                for topic in self.topics:
                    self._connection(topic)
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
    """A summary like ``ros2 bag info``: storage, duration, counts and types per topic.

    Not a bag, or a damaged one: :class:`~pkm_tools.bag_reindex.BagError` (one line).
    """
    from rosbags.rosbag2 import Reader

    from .bag_reindex import check_bag_folder, damaged

    check_bag_folder(Path(path))
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags' errors for a truncated or foreign file
        raise damaged(Path(path), exc) from exc
    try:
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
    finally:
        reader.close()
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
