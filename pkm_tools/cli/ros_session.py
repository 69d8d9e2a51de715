"""What every ``pkm`` command that talks to a node set shares: its namespace, an rclpy context on
its domain, a node without parameter services, and one service call with its answer."""
from __future__ import annotations

import argparse
import time
from contextlib import contextmanager
from typing import Any, Iterator

__all__ = ["namespace_of", "ros_context", "plain_node", "call_service", "SETTLE_S", "RESEND_S"]

#: s a fresh client waits, once the service is ready, before a request that must not be sent
#: twice (the server may not have matched its response reader yet: pkm_ros.service_call)
SETTLE_S = 0.25
#: s between the sends of a request that means the same sent twice (a query, a value to set)
RESEND_S = 1.0


def namespace_of(args: argparse.Namespace) -> str:
    """The validated ``--namespace`` ("" = root); a bad one is a one-line error."""
    from pkm_ros.names import normalize_namespace

    return normalize_namespace(getattr(args, "namespace", None), "--namespace")


@contextmanager
def ros_context(domain_id: int | None) -> Iterator[Any]:
    """An initialised rclpy context on ``domain_id`` (None: the environment's ROS_DOMAIN_ID), shut down at the end."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def plain_node(ctx: Any, name: str) -> Any:
    """An rclpy node of ``ctx`` without parameter services (a command's own node)."""
    from rclpy.node import Node

    return Node(name, context=ctx, start_parameter_services=False)


def call_service(ctx: Any, srv_type: Any, name: str, req: Any, timeout: float = 5.0, repeatable: bool = False) -> Any:
    """Call service ``name`` and return its answer within ``timeout`` s (SystemExit otherwise).

    ``repeatable``: the request may reach the server twice (a query, a value to set): it is sent
    again every :data:`RESEND_S` s without an answer, the first answer wins.  Otherwise it is
    sent once, :data:`SETTLE_S` s after the service is ready.
    """
    import rclpy

    from pkm_ros.service_call import first_answer

    node = plain_node(ctx, "pkm_cli")
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        cli = node.create_client(srv_type, name)
        t0 = time.monotonic()
        while not cli.service_is_ready():
            if time.monotonic() - t0 > timeout:
                raise SystemExit(f"pkm: service {name} not available (is the node set running in this domain?)")
            ex.spin_once(timeout_sec=0.05)
        if not repeatable:
            t1 = time.monotonic()
            while time.monotonic() - t1 < SETTLE_S:
                ex.spin_once(timeout_sec=0.05)
        res = first_answer(cli, req, timeout, RESEND_S if repeatable else None, lambda: ex.spin_once(timeout_sec=0.05))
        if res is None:
            raise SystemExit(f"pkm: no answer from {name} within {timeout:g} s")
        return res
    finally:
        ex.shutdown()
        node.destroy_node()
