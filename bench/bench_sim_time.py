"""What ``use_sim_time`` costs a node on the fast path: process CPU per ``/clock`` message.

    python bench/bench_sim_time.py               # 3 rounds of 3000 /clock messages at 1 kHz
    python bench/bench_sim_time.py --rounds 5 --messages 5000

A controller node (the real :class:`pkm_control.ros.node.ControllerNode`, spun by its
fast loop, :func:`pkm_ros.wait_set_loop.spin_node`, as its process runs it) and a publisher in one
process over Fast DDS; the publisher sends ``/clock`` at 1 kHz of wall time.  Three ways, in
alternating order round by round, each in a fresh process:

- ``wall``: ``use_sim_time`` false (the node takes no /clock: the publisher's own cost);
- ``rclpy``: ``use_sim_time`` true, with rclpy's TimeSource serving /clock in the executor
  thread (``WaitSetNode.take_clock_on_fast_path`` disabled);
- ``fast``: ``use_sim_time`` true, /clock taken by the fast loop (the default).

It prints the process CPU time per /clock message (us: the publisher, the executor thread and
the fast loop together) and checks that the node clock ended on the last /clock sent.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODES = ("wall", "rclpy", "fast")


def one(mode: str, messages: int, domain: int) -> float:
    """Process CPU us per /clock message in ``mode`` (run in this process)."""
    import threading

    import rclpy
    from builtin_interfaces.msg import Time as TimeMsg
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from pkm_control.ros.node import ControllerNode
    from pkm_ros.interfaces import TOPICS, control_qos
    from pkm_ros.wait_set_loop import spin_node
    from pkm_ros.wait_set_node import WaitSetNode

    if mode == "rclpy":
        WaitSetNode.take_clock_on_fast_path = lambda self: None  # the baseline: rclpy's TimeSource keeps /clock
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = ControllerNode(context=ctx, fast_path=True,
                          parameter_overrides=[Parameter("use_sim_time", value=mode != "wall")])
    src = rclpy.create_node("clock_source", context=ctx, start_parameter_services=False)
    pub = src.create_publisher(Clock, TOPICS["clock"], control_qos(10))
    done = threading.Event()
    th = threading.Thread(target=spin_node, args=(node,), kwargs={"until": done.is_set}, daemon=True)
    th.start()
    time.sleep(1.0)  # discovery
    period, last = 1e-3, 0
    c0, t0 = time.process_time(), time.perf_counter()
    for k in range(1, messages + 1):
        last = k * 200_000
        pub.publish(Clock(clock=TimeMsg(sec=last // 10**9, nanosec=last % 10**9)))
        time.sleep(max(0.0, t0 + k * period - time.perf_counter()))
    cpu = time.process_time() - c0
    time.sleep(0.2)
    if mode != "wall" and node.get_clock().now().nanoseconds != last:
        raise RuntimeError(f"{mode}: the node clock reads {node.get_clock().now().nanoseconds} ns, not {last}")
    done.set()
    node.wake_hot_loop()
    th.join(5.0)
    return 1e6 * cpu / messages


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--messages", type=int, default=3000, help="/clock messages per run (1 kHz)")
    ap.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "73")))
    ap.add_argument("--one", choices=MODES, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(f"{one(a.one, a.messages, a.domain_id):.1f}")
        return 0
    got: dict[str, list[float]] = {m: [] for m in MODES}
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
    for r in range(a.rounds):
        for m in (MODES if r % 2 == 0 else MODES[::-1]):
            out = subprocess.run([sys.executable, __file__, "--one", m, "--messages", str(a.messages),
                                  "--domain-id", str(a.domain_id)], capture_output=True, text=True, env=env,
                                 timeout=600)
            if out.returncode != 0:
                raise RuntimeError(f"{m}: {out.stderr[-2000:]}")
            got[m].append(float(out.stdout.strip().splitlines()[-1]))
    print(f"use_sim_time on the fast path: process CPU per /clock message (us), {a.messages} messages at 1 kHz, "
          f"{a.rounds} rounds, load average {os.getloadavg()[0]:.2f}; medians (all rounds)")
    print("| node clock | CPU us per /clock | rounds |\n|---|---|---|")
    what = {"wall": "wall time (use_sim_time false)", "rclpy": "sim time, rclpy's TimeSource in the executor",
            "fast": "sim time, /clock in the fast loop (default)"}
    for m in MODES:
        print(f"| {what[m]} | {statistics.median(got[m]):.0f} | {', '.join(f'{v:.0f}' for v in got[m])} |")
    base = statistics.median(got["wall"])
    print(f"sim time costs {statistics.median(got['rclpy']) - base:.0f} us per /clock the rclpy way, "
          f"{statistics.median(got['fast']) - base:.0f} us on the fast path")
    return 0


if __name__ == "__main__":
    sys.exit(main())
