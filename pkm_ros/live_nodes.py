"""Which of some fully qualified node names a live node holds on the ROS graph: the check a node
(and ``pkm launch``, for its three) makes before it starts, so that two node sets on one domain
refuse to mix their topics instead of running into each other without a word.

One rclpy context is one DDS participant; a probe node in it sees the nodes of the other
participants once discovery has reached it.  Fast DDS discovers a new participant within a tenth
of a second when its first announcements get through, and otherwise at the other participant's
next periodic announcement, every 3 s (``python bench/bench_discovery.py`` shows both kinds), so
the probe waits up to :data:`DISCOVERY_WAIT_S`, one period and a margin, for the names:
``PKM_DISCOVERY_WAIT`` (s) sets another wait (a discovery configured otherwise, or a test suite
that needs no check).

A listed name is not yet a live node: a process killed with SIGKILL leaves its node in the graph
until its participant's lease runs out (tens of seconds), and a respawned node must still start.
So each listed name is asked for its parameter list (``<node>/list_parameters``, served by every
node with the standard parameter services): a node that answers within :data:`ANSWER_TIMEOUT_S`
is live, a silent one is not.  Not detected: two sets started within the discovery wait of each
other, a node without parameter services, and a peer that publishes on the topics without a node
of the set's names (docs/security.md).
"""
from __future__ import annotations

import math
import os
import time
from collections import Counter
from typing import Any, Sequence

__all__ = ["DISCOVERY_WAIT_S", "ANSWER_TIMEOUT_S", "NAMES_CHECKED_ENV", "WAIT_ENV", "discovery_wait",
           "live_nodes", "already_running"]

#: s a probe waits for the names to appear in the graph: Fast DDS's participant announcement
#: period (3 s) and a margin.
DISCOVERY_WAIT_S = 4.0
#: The environment variable that sets another wait (s, 0 to 60).
WAIT_ENV = "PKM_DISCOVERY_WAIT"
#: s a listed node has to answer ``list_parameters`` (a live node's executor answers in milliseconds).
ANSWER_TIMEOUT_S = 1.5
#: Set to "1" in the environment of the nodes ``pkm launch`` starts: it checked their names itself,
#: just before (a node started under it skips its own check, and a respawned one its wait for the
#: dead one it replaces).
NAMES_CHECKED_ENV = "PKM_NODE_NAMES_CHECKED"


def discovery_wait() -> float:
    """s to wait for the names: ``PKM_DISCOVERY_WAIT`` if set (ValueError naming it if it is not a
    number in [0, 60]), else :data:`DISCOVERY_WAIT_S`."""
    text = os.environ.get(WAIT_ENV, "").strip()
    if not text:
        return DISCOVERY_WAIT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 60.0:
        raise ValueError(f"{WAIT_ENV} = {text!r}; valid: s in [0, 60] (default {DISCOVERY_WAIT_S:g})")
    return value


def _fqn(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def live_nodes(context: Any, fqns: Sequence[str] | None = None, *, probe: str = "pkm_name_check",
               wait_s: float | None = None, timeout_s: float = ANSWER_TIMEOUT_S) -> list[str]:
    """The names of ``fqns`` (fully qualified: ``/r1/simulator``) that a live node holds on the
    graph of ``context``; None: the probe's own name.  The probe is a node named ``probe`` with the
    context's remaps (``-r __node:=``, ``-r __ns:=``), so it has the fully qualified name of the
    node it stands for, and without parameter services and rosout, so it never answers for one."""
    import rclpy
    from rcl_interfaces.srv import ListParameters
    from rclpy.node import Node

    node = Node(probe, context=context, start_parameter_services=False, enable_rosout=False)
    ex = rclpy.executors.SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        own = node.get_fully_qualified_name()
        targets = [own] if fqns is None else list(fqns)
        deadline = time.monotonic() + (discovery_wait() if wait_s is None else wait_s)
        while True:
            seen = Counter(_fqn(ns, n) for n, ns in node.get_node_names_and_namespaces())
            seen[own] -= 1  # the probe itself
            listed = [f for f in targets if seen[f] > 0]
            if len(listed) == len(targets) or time.monotonic() >= deadline:
                break
            time.sleep(0.02)
        if not listed:
            return []
        clients = {f: node.create_client(ListParameters, f"{f}/list_parameters") for f in listed}
        futures: dict[str, Any] = {}
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not all(f in futures and futures[f].done() for f in listed):
            for f, cli in clients.items():
                if f not in futures and cli.service_is_ready():
                    futures[f] = cli.call_async(ListParameters.Request(depth=1))
            ex.spin_once(timeout_sec=0.02)
        return [f for f in listed if f in futures and futures[f].done()]
    finally:
        ex.remove_node(node)
        ex.shutdown()
        node.destroy_node()


def already_running(fqns: Sequence[str], domain_id: int) -> str:
    """The one line that refuses a start: the names, the domain, and how to run beside them."""
    what = f"node {fqns[0]} is" if len(fqns) == 1 else f"nodes {', '.join(fqns)} are"
    return (f"{what} already running in ROS domain {domain_id}; to run beside it, use another namespace "
            f"(pkm launch --namespace NS, ros2 run ... --ros-args -r __ns:=/NS) or another domain "
            f"(pkm --domain-id N, ROS_DOMAIN_ID=N)")
