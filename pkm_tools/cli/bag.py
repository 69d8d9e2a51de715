"""``pkm bag record | info | reindex``: record the node set into a new rosbag2 MCAP bag (like
``ros2 bag record``), describe a bag (``ros2 bag info``), rebuild one whose recorder died."""
from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from .arguments import ranged, yaml_float
from .ros_session import namespace_of, ros_context

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    s = sub.add_parser("bag", help="record or describe rosbag2 bags")
    bv = s.add_subparsers(dest="verb", required=True)
    t = bv.add_parser("record")
    t.add_argument("bag", help="new bag folder")
    t.add_argument("--topics", nargs="*", help="topic names or keys (default: every topic of the node set)")
    t.add_argument("--until", type=ranged(yaml_float, 0.0, open_lo=True), default=None, help="stop at this sim time (s)")
    t.add_argument("--duration", type=ranged(yaml_float, 0.0, open_lo=True), default=None,
                   help="stop after this many wall s")
    t = bv.add_parser("info")
    t.add_argument("bag")
    t = bv.add_parser("reindex", help="rebuild metadata.yaml and the MCAP index of a bag whose recorder died "
                                      "(keeps every complete chunk of a truncated file)")
    t.add_argument("bag")


def record(args: argparse.Namespace) -> int:
    """Record until ``--until`` s of sim time, ``--duration`` wall s or Ctrl-C; the counts on stderr."""
    from pkm_ros.interfaces import INPUT_TOPICS, TOPICS
    from pkm_ros.wait_set_loop import spin_node
    from pkm_ros.wait_set_node import WaitSetNode
    from pkm_ros.names import node_fqn, resolve_topic

    from ..bag import Recorder, check_new_bag, default_topics, lower_thread_priorities, restore_thread_priorities
    from ..launch import NODE_MODULES

    ns = namespace_of(args)
    topics = default_topics(args.topics or None, namespace=ns)
    check_new_bag(args.bag, "bag record")  # before anything: the old bag stays as it is
    with ros_context(args.domain_id) as ctx:
        node = WaitSetNode("pkm_bag_record", fast_path=True, context=ctx, start_parameter_services=False)
        rec = Recorder(args.bag, topics, own_nodes=[node_fqn(n, ns) for n in NODE_MODULES],
                       open_topics=[resolve_topic(TOPICS[k], ns) for k in INPUT_TOPICS])  # a user's commands
        rec.attach(node)
        batched = lower_thread_priorities(0, batch=True)  # as pkm launch --record: it must not preempt the loop
        until_ns = None if args.until is None else int(round(args.until * 1e9))
        t_end = None if args.duration is None else time.monotonic() + args.duration
        print(f"pkm bag record: {args.bag}: {len(topics)} topics; Ctrl-C to stop", file=sys.stderr)
        try:
            spin_node(node, until=lambda: (until_ns is not None and rec.clock_ns >= until_ns)
                      or (t_end is not None and time.monotonic() >= t_end))
            if until_ns is not None:  # the messages of the last step are on their way
                t0 = time.monotonic()
                spin_node(node, until=lambda: time.monotonic() - t0 > 0.5)
        except KeyboardInterrupt:
            pass
        finally:
            rec.close()
            node.destroy_node()
    restore_thread_priorities(batched)
    print(f"pkm bag record: {sum(rec.counts.values())} messages", file=sys.stderr)
    if rec.left_out():
        print(f"pkm bag record: not recorded: {rec.left_out()}", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    from ..bag import BagError, bag_info, reindex

    if args.verb == "record":
        return record(args)
    try:
        if args.verb == "reindex":
            print(f"pkm bag reindex: {reindex(args.bag).summary()}")
        print(bag_info(args.bag))
        return 0
    except BagError as exc:  # not a bag (2) or a damaged one (1): one line
        print(f"pkm bag {args.verb}: {exc}", file=sys.stderr)
        return exc.exit_code
