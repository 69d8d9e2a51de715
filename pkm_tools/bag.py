"""rosbag2 bags (MCAP storage, metadata version 9) written with ``rosbags`` from raw CDR.

The :class:`Recorder` node subscribes with ``raw=True`` (the serialized CDR bytes are
written as received; nothing is deserialized on the way), on the fast path of
:mod:`pkm_ros.wait_set_loop`.  Recording must not slow the loop it records (it shares the
cores), so the per-message Python is kept to a list append: the fast loop takes every
queued message, one wake every ``batch_s`` (not one per message), and the batch is appended
to the MCAP chunk in one pass (:class:`_McapAppender`, the same bytes as rosbags'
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

import importlib
import os
import struct
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Sequence

from .bag_types import pkm_msgs_definitions, typestore  # part of this module's API

__all__ = ["pkm_msgs_definitions", "typestore", "Recorder", "bag_info", "read_bag", "import_type",
           "lower_thread_priorities", "restore_thread_priorities", "REALTIME_RECORDER_NICE", "check_new_bag"]


def import_type(type_name: str) -> Any:
    """'pkg/msg/Type' (or 'pkg/Type') -> the Python message class; an action's topic types too
    ('pkg/action/Name_FeedbackMessage', '_Goal', '_Result', '_Feedback': rosidl puts them on the
    action class, ``Name.Impl.FeedbackMessage``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    pkg, kind, name = parts
    mod = importlib.import_module(f"{pkg}.{kind}")
    if kind == "action" and not hasattr(mod, name) and "_" in name:
        action, part = name.rsplit("_", 1)
        cls = getattr(mod, action)
        return getattr(cls, part) if part in ("Goal", "Result", "Feedback") else getattr(cls.Impl, part)
    return getattr(mod, name)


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
    """Topics published transient local, keep-last 1 (subscribed likewise, to get what came before)."""
    from pkm_ros.interfaces import LATCHED_TOPICS, TOPICS

    return any(topic.rstrip("/").endswith("/" + TOPICS[k].lstrip("/")) for k in LATCHED_TOPICS)


def check_new_bag(path: str | os.PathLike, what: str = "bag") -> Path:
    """``path`` as a Path if a new bag can be written there (rosbags writes only a folder that does
    not exist yet); ConfigError on one line otherwise, before anything starts (the old bag is untouched)."""
    from pkm_sim.errors import ConfigError

    p = Path(path)
    if p.exists() or p.is_symlink():
        if p.is_dir():
            held = ("already holds a bag" if (p / "metadata.yaml").exists() or any(p.glob("*.mcap"))
                    else "exists already")
        else:
            held = "is an existing file"
        raise ConfigError(f"{what} {str(p)!r} {held}; valid: a folder that does not exist yet "
                          "(a new bag is never written over an old one)")
    return p


#: An MCAP Message record's head: opcode 0x05, record length, channel id, sequence, log time, publish time.
_MCAP_MESSAGE = struct.Struct("<BQHIQQ")
_MCAP_CHUNK_BYTES = 2**20  #: rosbags closes a chunk once it holds more than this (McapWriter.write)
#: s a message whose publisher the graph does not list yet is held before it is left out
#: (a new node's name reaches the graph a little after its first endpoints).
HOLD_S = 5.0


class _McapAppender:
    """Appends a batch of messages to the open chunk of rosbags' MCAP storage in one pass.

    ``Writer.write`` costs ~12 us of Python per message (a record built field by field in a
    BytesIO, a linear connection check); this does the same bookkeeping (chunk index, times,
    counts, the chunk closed past 1 MiB) with one ``struct.pack`` per message, so the file
    holds the same bytes (tests/test_bag_mcap.py compares the two).  It relies on rosbags'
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
        st, w, pack = self.storage, self.writer, _MCAP_MESSAGE.pack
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
            if bio.tell() > _MCAP_CHUNK_BYTES:
                chunk.message_start_time, chunk.message_end_time = c_lo, c_hi
                st.close_chunk()
                chunk = st.chunk
                bio, index = chunk.bio, chunk.msgs
                c_lo, c_hi = chunk.message_start_time, chunk.message_end_time
        chunk.message_start_time, chunk.message_end_time = c_lo, c_hi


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
    hold what arrives meanwhile.  Default 10 ms (one wake per ~6 periods of a lockstep run at 600
    periods/s): against 2 ms, the launcher's main thread used ~30 % less CPU in a 5,000-period
    recorded run, and the recorded rate was 3 % higher (medians of 4 interleaved pairs); a stop's
    drain takes at most 10 ms longer.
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
        self._append: _McapAppender | None = None
        if self.path is not None:
            from rosbags.rosbag2 import StoragePlugin, Writer

            self._store = typestore()
            self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
            if _McapAppender.usable(self._writer):
                self._append = _McapAppender(self._writer)

    def attach(self, node: Any) -> None:
        from rclpy.qos import DurabilityPolicy

        from pkm_ros.interfaces import control_qos

        self._node = node
        for topic, tname in self.topics.items():
            cls = import_type(tname)
            cb = self._make_callback(topic)
            qos = control_qos(self.depth)
            if _latched(topic):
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


#: The nice increment of a recorder beside a realtime loop (``pkm launch --record`` of a scenario
#: in ``mode: realtime``): on a machine with few cores the fast loops then win the cores at
#: each period start, and the recorder catches up in the idle rest of the period.
REALTIME_RECORDER_NICE = 10


def lower_thread_priorities(increment: int, keep: Iterable[int] = (), batch: bool = False
                            ) -> dict[int, tuple[int, int, int]]:
    """Raise the nice value of every thread of this process by ``increment`` (Linux: nice is per
    thread) and, with ``batch``, put it under SCHED_BATCH, except the native thread ids ``keep``
    (a thread that forks the nodes: they inherit its nice value and policy).  Threads started
    later by a lowered thread inherit its values.

    SCHED_BATCH (sched(7)) keeps a thread's fair share of the CPU but its wake-ups do not
    preempt a running thread: a recorder woken by a message waits for the next tick or a free
    core instead of interrupting the loop it records (a lockstep loop's turns are short and
    latency-bound).  Unlike SCHED_IDLE it cannot starve under load, and an unprivileged
    thread may switch back.  Returns {thread id: (nice, policy, priority) before} for
    :func:`restore_thread_priorities`; {} where not supported."""
    out: dict[int, tuple[int, int, int]] = {}
    policy = getattr(os, "SCHED_BATCH", None) if batch else None
    if (increment <= 0 and policy is None) or not hasattr(os, "setpriority"):
        return out
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return out
    keep = set(keep)
    for tid in tids:
        if tid in keep:
            continue
        try:
            nice = os.getpriority(os.PRIO_PROCESS, tid)
            out[tid] = (nice, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
            if policy is not None and out[tid][1] == os.SCHED_OTHER:
                os.sched_setscheduler(tid, policy, os.sched_param(0))
            if increment > 0:
                os.setpriority(os.PRIO_PROCESS, tid, min(19, nice + int(increment)))
        except OSError:  # a thread that just ended
            pass
    return out


def restore_thread_priorities(before: dict[int, tuple[int, int, int]]) -> None:
    """Undo :func:`lower_thread_priorities` where allowed (the policy always goes back; lowering a
    nice value again needs CAP_SYS_NICE or an RLIMIT_NICE: refused, the thread keeps the higher one)."""
    for tid, (nice, policy, prio) in before.items():
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(prio))
        except OSError:  # (a thread that ended)
            pass
        try:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        except OSError:
            pass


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
    except Exception as exc:  # rosbags' errors for a truncated or foreign file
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
    """{resolved topic: type} of the node set's topics (all of them, or those of ``names``), as
    the nodes of a set in ``namespace`` name them (:func:`pkm_ros.names.resolve_topic`).

    A name is a key of :data:`~pkm_ros.interfaces.TOPICS` (``joint_states``), its topic as the nodes
    give it (``pkm/setpoints``) or resolved (``/pkm/setpoints``).  Any other: ValueError naming it.
    """
    from pkm_ros.names import resolve_topic
    from pkm_ros.interfaces import TOPICS, topic_types
    from pkm_ros.parameters import nearest_name

    types = topic_types()
    forms = {key: {key, topic, resolve_topic(topic, namespace)} for key, topic in TOPICS.items()}
    unknown = [n for n in (names or ()) if not any(n in f for f in forms.values())]
    if unknown:
        valid = sorted(resolve_topic(t, namespace) for t in TOPICS.values())
        raise ValueError(f"topics: {unknown[0]!r} is not a topic of the node set"
                         f"{nearest_name(unknown[0], [f for fs in forms.values() for f in fs])}; "
                         f"valid: {', '.join(valid)} (or their keys: {', '.join(TOPICS)})")
    return {resolve_topic(TOPICS[key], namespace): types[key] for key, f in forms.items()
            if names is None or f & set(names)}
