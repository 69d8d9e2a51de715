"""``pkm topic list | echo | hz``: the topics of the ROS graph, one topic's messages as YAML (like
``ros2 topic echo``), and its rate per wall second and, for stamped messages, per sim second."""
from __future__ import annotations

import argparse
import array
import struct
import sys
import time
from typing import Any

from .arguments import ranged, yaml_float
from .ros_session import namespace_of, plain_node, ros_context

__all__ = ["add_parser", "run", "message_to_yaml", "echo_qos"]


def add_parser(sub: Any) -> None:
    s = sub.add_parser("topic", help="list, echo or measure topics")
    tv = s.add_subparsers(dest="verb", required=True)
    t = tv.add_parser("list")
    t.add_argument("-t", "--show-types", action="store_true")
    t.add_argument("--wait", type=ranged(yaml_float, 0.0), default=1.5, help="s of discovery (default 1.5)")
    t = tv.add_parser("echo")
    t.add_argument("topic")
    t.add_argument("-n", "--count", type=ranged(int, 0), default=0, help="stop after N messages (0: never)")
    t.add_argument("--wait", type=ranged(yaml_float, 0.0), default=5.0, help="s to wait for the topic (default 5)")
    t = tv.add_parser("hz")
    t.add_argument("topic")
    t.add_argument("--duration", type=ranged(yaml_float, 0.0, open_lo=True), default=None,
                   help="stop this many wall s after the first message")
    t.add_argument("--wait", type=ranged(yaml_float, 0.0), default=5.0,
                   help="s to wait for the topic and, with --duration, for its first message (default 5)")


def _plain(v: Any) -> Any:
    if hasattr(v, "get_fields_and_field_types"):
        return {k: _plain(getattr(v, k)) for k in v.get_fields_and_field_types()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, array.array) or hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, bytes):
        return list(v)
    return v


def message_to_yaml(msg: Any) -> str:
    """A message as YAML (like ``ros2 topic echo``)."""
    import yaml

    return yaml.safe_dump(_plain(msg), sort_keys=False, default_flow_style=None, width=120).rstrip()


def discover_type(node: Any, topic: str, timeout: float) -> str:
    """The type of ``topic`` from the ROS graph (the middleware updates it in the background)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        time.sleep(0.05)
    raise SystemExit(f"pkm topic: {topic} not found within {timeout:g} s")


def echo_qos(node: Any, topic: str) -> Any:
    """The QoS ``pkm topic echo`` subscribes with: that of the loop topics, transient local where every
    publisher offers it (``tf_static``, ``pkm/disturbance``: the last message, sent before the echo
    started, comes too), as ``ros2 topic echo`` adapts its QoS to the publishers'."""
    from rclpy.qos import DurabilityPolicy

    from pkm_ros.interfaces import control_qos

    qos = control_qos(100)
    offered = node.get_publishers_info_by_topic(topic)
    if offered and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in offered):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def _wait_matched(sub: Any, timeout: float) -> None:
    t0 = time.monotonic()
    while sub.get_publisher_count() < 1 and time.monotonic() - t0 < timeout:
        time.sleep(0.02)


def list_topics(ctx: Any, args: argparse.Namespace, ns: str) -> int:
    """Print the graph's topics (those of namespace ``ns`` if given) after ``--wait`` s of discovery."""
    import rclpy

    node = plain_node(ctx, "pkm_topic")
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    t0 = time.monotonic()
    while time.monotonic() - t0 < args.wait:
        ex.spin_once(timeout_sec=0.05)
    for name, types in sorted(node.get_topic_names_and_types()):
        if ns and not name.startswith(ns + "/"):  # the namespace's topics (its clock is one)
            continue
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    ex.shutdown()
    node.destroy_node()
    return 0


def echo(node: Any, cls: Any, topic: str, args: argparse.Namespace) -> int:
    """Print each message of ``topic`` as YAML, ``--count`` of them (0: until Ctrl-C)."""
    from pkm_ros.wait_set_loop import spin_node

    seen = 0

    def on_msg(m: Any) -> None:
        nonlocal seen
        if args.count and seen >= args.count:
            return
        print(message_to_yaml(m) + "\n---", flush=True)
        seen += 1

    _wait_matched(node.hot_subscription(cls, topic, on_msg, echo_qos(node, topic)), args.wait)
    spin_node(node, until=lambda: bool(args.count) and seen >= args.count)
    return 0


def _rate_line(topic: str, new: list[tuple[float, int | None]]) -> str:
    """One second's report: messages per wall s and, with stamps, per sim s."""
    if len(new) < 2:
        return f"{topic}: {len(new)} msgs in the last second"
    line = f"{topic}: {(len(new) - 1) / (new[-1][0] - new[0][0]):.1f} msgs per wall s over {len(new)} msgs"
    if new[0][1] is not None and new[-1][1] is not None and new[-1][1] > new[0][1]:
        line += f", {(len(new) - 1) / ((new[-1][1] - new[0][1]) * 1e-9):.1f} per sim s"
    return line


def hz(node: Any, cls: Any, tname: str, topic: str, args: argparse.Namespace) -> int:
    """Print the rate of ``topic`` once a second from its raw messages, for ``--duration`` s from
    the first one (or until Ctrl-C); status 1 if none came within ``--wait`` s."""
    from pkm_ros.interfaces import control_qos
    from pkm_ros.wait_set_loop import spin_node

    stamps: list[tuple[float, int | None]] = []  # (wall s, header stamp ns or None)
    stamped = "header" in getattr(cls, "get_fields_and_field_types", lambda: {})() or tname.endswith("/Clock")

    def on_raw(data: bytes) -> None:
        s = None
        if stamped and len(data) >= 12:
            sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
            s = sec * 1_000_000_000 + nsec
        stamps.append((time.monotonic(), s))

    _wait_matched(node.hot_subscription(cls, topic, on_raw, control_qos(1000), raw=True), args.wait)
    # --duration counts from the first message, which may come some s after the match (a writer
    # discovers a new reader later than the reader discovers it); that wait is bounded by --wait
    first_by = time.monotonic() + args.wait
    last_report, reported, end = time.monotonic(), 0, None

    def report() -> bool:
        nonlocal last_report, reported, end
        now = time.monotonic()
        if args.duration and end is None and stamps:
            end = stamps[0][0] + args.duration
        if now - last_report >= 1.0:
            new, reported = stamps[reported:], len(stamps)
            print(_rate_line(topic, new), flush=True)
            last_report = now
        if args.duration and not stamps and now >= first_by:
            return True
        return end is not None and now >= end

    spin_node(node, until=report)
    if args.duration and not stamps:
        print(f"pkm topic hz: no message on {topic} within {args.wait:g} s", file=sys.stderr)
        return 1
    return 0


def run(args: argparse.Namespace) -> int:
    from pkm_ros.wait_set_node import WaitSetNode
    from pkm_ros.names import resolve_topic

    from ..bag import import_type

    ns = namespace_of(args)
    with ros_context(args.domain_id) as ctx:
        try:
            if args.verb == "list":
                return list_topics(ctx, args, ns)
            topic = resolve_topic(args.topic, ns)
            node = WaitSetNode("pkm_topic", fast_path=True, context=ctx, start_parameter_services=False)
            tname = discover_type(node, topic, args.wait)
            cls = import_type(tname)
            try:
                return echo(node, cls, topic, args) if args.verb == "echo" else hz(node, cls, tname, topic, args)
            finally:
                node.destroy_node()
        except KeyboardInterrupt:
            return 0
