"""The recorder: the node set's topics into a new rosbag2 bag (MCAP storage, metadata version 9),
written with ``rosbags`` from raw CDR.

The :class:`Recorder` node subscribes with ``raw=True`` (the serialized CDR bytes are
written as received; nothing is deserialized on the way), on the fast path of
:mod:`pkm_ros.wait_set_loop`.  Recording must not slow the loop it records (it shares the
cores), so the per-message Python is kept to a list append: the fast loop takes every
queued message, one wake every ``batch_s`` (not one per message), and the batch is appended
to the MCAP chunk in one pass (:class:`~.mcap_append.McapAppender`, the same bytes as rosbags'
``Writer.write``).  The bag's typestore is the ROS 2 one of ``rosbags`` plus
the pkm_msgs definitions registered from their ``.msg`` text, so the bag carries the
definitions of every type it holds (MCAP schemas) and reads back anywhere.

Timestamps: sim time (the latest ``/clock`` the recorder has seen, in ns), like
``ros2 bag record --use-sim-time``; before the first clock, 0.

QoS: each topic's entry in ``metadata.yaml`` carries ``offered_qos_profiles``, the QoS of
its publishers as the ROS graph reports them when the topic's first message arrives (as
``ros2 bag record`` does), so ``ros2 bag play`` offers the same again (``tf_static``,
``pkm/disturbance`` and ``pkm/start_state`` transient local).  Those are subscribed transient
local: the recorder gets the static frames, the wrench acting now and the start state even when it
starts after the simulator.  A topic nobody publishes yet (a user's ``goal_pose``,
``pkm/joint_trajectory``) gets the QoS it is subscribed with, the QoS a publisher must offer to be
recorded.

Only the node set's own messages: with ``own_nodes`` (the set's fully qualified node names) a
message is written only if its publisher (the GID in the message info) is an endpoint of one of
those nodes in the ROS graph (``get_publishers_info_by_topic``); others, a second node set or a
peer publishing on the same topics, are counted in :attr:`Recorder.foreign` and left out.
The set's inputs (``open_topics``: a user's ``goal_pose`` and ``pkm/joint_trajectory``, and the
planner's topics when a user's planner takes its place) are recorded whoever publishes them.
"""
from __future__ import annotations

import struct
import threading
import time
from pathlib import Path
from typing import Any, Iterable

from .mcap_append import McapAppender
from .message_types import import_type, typestore
from .topics import is_latched

__all__ = ["Recorder"]

#: s a message whose publisher the graph does not list yet is held before it is left out
#: (a new node's name reaches the graph a little after its first endpoints).
HOLD_S = 5.0


def bag_qos(profile: Any) -> Any:
    """An rclpy QoSProfile as a rosbags ``Qos`` (what ``offered_qos_profiles`` holds)."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    def t(d: Any) -> QosTime:
        return QosTime(*divmod(int(d.nanoseconds), 1_000_000_000))

    return Qos(QosHistory[profile.history.name], int(profile.depth), QosReliability[profile.reliability.name],
               QosDurability[profile.durability.name], t(profile.deadline), t(profile.lifespan),
               QosLiveliness[profile.liveliness.name], t(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


class Recorder:
    """Record topics (raw CDR) into a new rosbag2 MCAP bag at ``path`` while spun.

    ``topics``: {topic name: 'pkg/msg/Type'}.  Call :meth:`attach` with a node (a
    :class:`~pkm_ros.wait_set_node.WaitSetNode` for the fast path) before spinning it, and
    :meth:`close` at the end; :meth:`prepare` once the publishers are matched adds the bag's
    connections before the traffic starts.  :attr:`counts` holds the messages recorded per
    topic (in the bag once the batch they came in is written, at the latest by :meth:`close`).

    ``batch_s``: on the fast path, s the loop waits after taking what was queued, so that the
    next wake finds a batch (one wake per ``batch_s`` instead of one per message: a wake costs
    a context switch on a core the recorded loop needs).  The subscriptions' ``depth`` must
    hold what arrives meanwhile; a stop's drain takes at most ``batch_s`` longer.
    """

    def __init__(self, path: str | Path | None, topics: dict[str, str], depth: int = 10000,
                 batch_s: float = 0.01, own_nodes: Iterable[str] | None = None,
                 open_topics: Iterable[str] = ()) -> None:
        self.path = None if path is None else Path(path)
        self.topics = dict(topics)
        self.depth = depth
        self.batch_s = float(batch_s)
        self.counts: dict[str, int] = {t: 0 for t in topics}
        #: the fully qualified names of the nodes whose messages are recorded (None: every publisher's)
        self.own_nodes = None if own_nodes is None else frozenset(own_nodes)
        #: topics recorded whoever publishes them (the set's inputs: a user's goals and trajectories)
        self.open_topics = frozenset(open_topics)
        #: messages left out per topic: their publisher is no node of own_nodes
        self.foreign: dict[str, int] = {t: 0 for t in topics}
        #: fully qualified names of the nodes whose messages were left out
        self.foreign_nodes: set[str] = set()
        self._own_gids: set[bytes] = set()  # publisher GIDs of own_nodes (from the graph)
        self._foreign_gids: set[bytes] = set()
        self._held: list[tuple[str, int, bytes, bytes, float]] = []  # publisher not in the graph yet, and when taken
        self.clock_ns = 0
        self.last_stamp: dict[str, int] = {}
        self.subscriptions: list[Any] = []
        self._writer = None
        self._conns: dict[str, Any] = {}  # added by prepare(), or at a topic's first message
        self._qos: dict[str, Any] = {}  # the QoS each topic is subscribed with (attach)
        self._node: Any = None
        self._store: Any = None
        self._lock = threading.Lock()
        self._pending: list[tuple[str, int, bytes, bytes]] = []  # taken, not yet written (written in batches)
        self._batched = False  # True on the fast path: the loop calls flush() after each batch
        self._append: McapAppender | None = None
        if self.path is not None:
            from rosbags.rosbag2 import StoragePlugin, Writer

            self._store = typestore()
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
            if McapAppender.usable(self._writer):
                self._append = McapAppender(self._writer)

    def attach(self, node: Any) -> None:
        from rclpy.qos import DurabilityPolicy

        from pkm_ros.interfaces import control_qos

        self._node = node
        for topic, tname in self.topics.items():
            cls = import_type(tname)
            cb = self._make_callback(topic)
            qos = control_qos(self.depth)
            if is_latched(topic):
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            self._qos[topic] = qos
            if hasattr(node, "hot_subscription"):
                sub = node.hot_subscription(cls, topic, cb, qos, raw=True, with_info=True)
            else:
                sub = node.create_subscription(cls, topic, cb, qos, raw=True)
            self.subscriptions.append(sub)
        if getattr(node, "fast_path", False) and hasattr(node, "on_hot_batch"):
            # the fast loop calls on_hot_batch once it has taken every queued message: write them then
            before = node.on_hot_batch

            def on_hot_batch() -> None:
                before()
                self.flush()
            node.on_hot_batch = on_hot_batch
            node.hot_batch_gap_s = max(getattr(node, "hot_batch_gap_s", 0.0), self.batch_s)
            self._batched = True

    def prepare(self) -> None:
        """Add every topic's bag connection now, with its publishers' QoS (call it once they are
        matched, before the traffic starts: not at a first message, in the middle of the run)."""
        with self._lock:
            self._read_publishers()  # the set's publishers, known before their first message
            for topic in self.topics:
                self._connection(topic)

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
                if not offered and topic in self._qos:  # nobody publishes it yet: what it is subscribed with
                    offered = [bag_qos(self._qos[topic])]
            conn = self._conns[topic] = self._writer.add_connection(
                topic, self.topics[topic], typestore=self._store, offered_qos_profiles=offered)
        return conn

    def _make_callback(self, topic: str):
        is_clock = topic.rstrip("/").endswith("clock")

        own = self._own_gids

        def cb(data: bytes, info: dict) -> None:
            gid = info["publisher_gid"]["data"]
            if is_clock and len(data) >= 12 and (gid in own or self._own(gid)):  # bag time: the set's own clock only
                sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
                ns = sec * 1_000_000_000 + nsec
                if ns > self.clock_ns:
                    self.clock_ns = ns
                self.last_stamp[topic] = ns
            pending = self._pending
            pending.append((topic, self.clock_ns, data, gid))
            if not self._batched or len(pending) >= 4096:
                self.flush()
        return cb

    def _own(self, gid: bytes) -> bool:
        """Is ``gid`` a publisher of the set (every one is without ``own_nodes``)? Not known yet: the
        graph is read again (once per new publisher, not per message)."""
        if self.own_nodes is None or gid in self._own_gids:
            return True
        if gid not in self._foreign_gids:
            self._read_publishers()
        return gid in self._own_gids

    def _read_publishers(self) -> None:
        """Sort the publishers the graph lists for the topics into the set's and the others'."""
        if self._node is None or self.own_nodes is None:
            return
        for topic in self.topics:
            try:
                infos = self._node.get_publishers_info_by_topic(topic)
            except Exception:  # noqa: BLE001 - a node being destroyed: nothing more is sorted
                return
            for i in infos:
                if i.node_name.startswith("_"):  # "_NODE_NAME_UNKNOWN_": its node not discovered yet
                    continue
                fqn = f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                gid = bytes(i.endpoint_gid)
                if fqn in self.own_nodes:
                    self._own_gids.add(gid)
                else:
                    self._foreign_gids.add(gid)
                    self.foreign_nodes.add(fqn)

    def flush(self, final: bool = False) -> None:
        """Write the set's messages taken so far into the bag (in the order they were taken).

        A message whose publisher the graph does not list yet (a node that just started) is held
        and sorted at a later flush; one still unknown after :data:`HOLD_S` (or at ``final``) is
        left out."""
        if not self._pending and not self._held:
            return
        with self._lock:
            items, self._pending = self._pending, []
            writer = self._writer
            if writer is None:
                return
            if self.own_nodes is not None:
                items = self._sort(items, final)
            counts = self.counts
            for t, _, _, _ in items:
                counts[t] += 1
            conns = self._conns
            rows = [((conns.get(t) or self._connection(t)), ts, d) for t, ts, d, _ in items]
            if self._append is not None:
                self._append.write([(c.id, ts, d) for c, ts, d in rows])
            else:
                for c, ts, d in rows:
                    writer.write(c, ts, d)

    def _sort(self, items: list[tuple[str, int, bytes, bytes]], final: bool) -> list[tuple[str, int, bytes, bytes]]:
        """``items`` (and the held ones) of the set's publishers; the others counted in :attr:`foreign`."""
        own, other, anyone = self._own_gids, self._foreign_gids, self.open_topics
        keep = [it for it in items if it[3] in own or it[0] in anyone]
        if len(keep) == len(items) and not self._held:  # (every batch of a set recorded alone)
            return keep
        if self._held or any(g not in own and g not in other and t not in anyone for t, _, _, g in items):
            self._read_publishers()
            now = time.monotonic()
            held, self._held = self._held, []
            resolved = []
            for t, ts, d, g, since in held:
                if g in own:
                    resolved.append((t, ts, d, g))
                elif g in other or final or now - since > HOLD_S:
                    self.foreign[t] += 1
                else:
                    self._held.append((t, ts, d, g, since))
            for t, ts, d, g in items:
                if g not in own and g not in other and t not in anyone and not final:
                    self._held.append((t, ts, d, g, now))
            items = resolved + items  # (taken before this batch)
        keep = [it for it in items if it[3] in own or it[0] in anyone]
        if len(keep) < len(items):
            for t, _, _, g in items:
                if g not in own and t not in anyone and (g in other or final):
                    self.foreign[t] += 1
        return keep

    def left_out(self) -> str:
        """What was not recorded, on one line ("" if nothing): messages per topic, and the nodes that sent them."""
        if not any(self.foreign.values()):
            return ""
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.foreign.items()) if n)
        nodes = ", ".join(sorted(self.foreign_nodes)) or "nodes not in the graph"
        return f"{sum(self.foreign.values())} messages from publishers outside the node set ({nodes}): {counts}"

    def matched(self) -> dict[str, int]:
        """Publishers matched per topic (recording starts losslessly once they are all > 0)."""
        return {s.topic_name: s.get_publisher_count() for s in self.subscriptions}

    def close(self) -> None:
        """Finish the bag; topics that had no message are listed too (count 0)."""
        self.flush(final=True)
        with self._lock:
            if self._writer is not None:
                for topic in self.topics:
                    self._connection(topic)
                self._writer.close()
                self._writer = None
