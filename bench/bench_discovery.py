"""How long a fresh DDS participant takes to list a node of another process, and how long that node
takes to answer ``list_parameters``: the figures behind :data:`pkm_ros.live_nodes.DISCOVERY_WAIT_S`
and :data:`~pkm_ros.live_nodes.ANSWER_TIMEOUT_S` (the duplicate-name check of every node start).

    python bench/bench_discovery.py [--runs 20] [--busy 2]

``--busy N`` runs N busy loops beside it (a loaded machine).  Run it with the suite's discovery
range (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) on a domain nobody else uses (``ROS_DOMAIN_ID``).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time


_HOLDER = """
import rclpy, rclpy.executors, rclpy.node
rclpy.init()
try:
    rclpy.spin(rclpy.node.Node('pkm_discovery_holder'))
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
"""


def _one(target: str) -> tuple[float, float]:
    """(s until ``target`` is listed, s until it answered list_parameters), from the context's start."""
    import rclpy
    from rcl_interfaces.srv import ListParameters
    from rclpy.node import Node

    ctx = rclpy.Context()
    t0 = time.monotonic()
    rclpy.init(context=ctx)
    node = Node("pkm_discovery_probe", context=ctx, start_parameter_services=False, enable_rosout=False)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        while not any(f"{ns.rstrip('/')}/{n}" == target for n, ns in node.get_node_names_and_namespaces()):
            if time.monotonic() - t0 > 30.0:
                raise SystemExit(f"{target} not listed within 30 s")
            time.sleep(0.005)
        listed = time.monotonic() - t0
        cli = node.create_client(ListParameters, f"{target}/list_parameters")
        while not cli.service_is_ready():
            ex.spin_once(timeout_sec=0.005)
        fut = cli.call_async(ListParameters.Request(depth=1))
        while not fut.done():
            ex.spin_once(timeout_sec=0.005)
        return listed, time.monotonic() - t0 - listed
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def main() -> None:
    from pkm_ros.live_nodes import ANSWER_TIMEOUT_S, DISCOVERY_WAIT_S

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--busy", type=int, default=0, help="busy loops to run beside the measurement")
    a = ap.parse_args()
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER])
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(a.busy)]
    try:
        time.sleep(3.0)
        rows = [_one("/pkm_discovery_holder") for _ in range(a.runs)]
    finally:
        for p in [holder, *busy]:
            p.terminate()
            p.wait(10.0)
    listed = sorted(r[0] for r in rows)
    answer = sorted(r[1] for r in rows)
    print(f"{a.runs} runs, {a.busy} busy loops beside, load average {os.getloadavg()[0]:.2f}:")
    print("  listed after (s), each run: " + " ".join(f"{r[0]:.3f}" for r in rows))
    print(f"  listed after (s): median {listed[len(listed) // 2]:.3f}, max {listed[-1]:.3f}; "
          f"DISCOVERY_WAIT_S = {DISCOVERY_WAIT_S} s ({DISCOVERY_WAIT_S / listed[-1]:.1f}x the max)")
    print(f"  answered list_parameters after (s): median {answer[len(answer) // 2]:.3f}, max {answer[-1]:.3f}; "
          f"ANSWER_TIMEOUT_S = {ANSWER_TIMEOUT_S} s")


if __name__ == "__main__":
    main()
