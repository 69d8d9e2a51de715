"""What one message costs over rclpy and Fast DDS on this machine: the publish call and the
round trip, by the number of readers in other processes (why the lockstep loop keeps the
readers of its per-period topics few).

    python bench/bench_dds.py                      # 0, 1, 2 extra readers, reliable, 3000 round trips
    python bench/bench_dds.py --readers 0 1 --best-effort --count 5000

Two processes play ping-pong on raw CDR ``rosgraph_msgs/Clock`` messages: the pinger publishes,
the ponger (a wait set on the one subscription, like the nodes' fast loops) answers at once,
and the pinger waits for the answer.  ``N`` further processes subscribe to the ping topic and
only take what comes (as the launcher's and the controller's ``/clock`` readers did).  The
figures: the wall time of ``publish`` (the sender's cost: Fast DDS delivers to each matched
reader in the calling thread) and of the round trip (two hops: what a lockstep period pays
per exchange), median and p90 over ``--count`` round trips after 200 of warm-up; the CPU time
of the publishing thread in the ``publish`` call (what a node's fast loop pays per message, as
the nodes' own accounting counts it); and the CPU of the pinger's process per round trip (every
thread: the publish, Fast DDS's own threads, the take of the answer), which grows with each
reader a publish reaches.  Two rows first publish with no reader matched at all, once per
millisecond (a control period's pace: the caches go cold in between) and back to back: the floor
of any publish here.
"""
from __future__ import annotations

import argparse
import os
import random
import resource
import statistics
import subprocess
import sys
import time

CLOCK_CDR = b"\x00\x01\x00\x00" + bytes(8)  # little-endian CDR of a zero rosgraph_msgs/Clock


def _qos(best_effort: bool):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=50, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE)


def _child(role: str, best_effort: bool, seconds: float) -> int:
    """``pong``: answer each ping; ``reader``: take pings and drop them; both for ``seconds`` at most."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rosgraph_msgs.msg import Clock

    rclpy.init()
    node = rclpy.create_node(f"bench_dds_{role}_{os.getpid()}")
    sub = node.create_subscription(Clock, "bench_dds_ping", lambda m: None, _qos(best_effort), raw=True)
    pub = node.create_publisher(Clock, "bench_dds_pong", _qos(best_effort)) if role == "pong" else None
    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(100_000_000)
        if ws.get_ready_entities("subscription"):
            while sub.handle.take_message(Clock, True) is not None:
                if pub is not None:
                    pub.publish(CLOCK_CDR)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _quantile(xs: list[float], q: float) -> float:
    return sorted(xs)[int(q * (len(xs) - 1))]


def _timed_publish(pub) -> tuple[float, float]:
    """One ``publish`` of the Clock bytes: (wall us, this thread's CPU us)."""
    a, ta = time.perf_counter(), time.thread_time_ns()
    pub.publish(CLOCK_CDR)
    return (time.perf_counter() - a) * 1e6, (time.thread_time_ns() - ta) * 1e-3


def measure(readers: int, count: int, best_effort: bool, domain: int) -> dict[str, float]:
    """One pinger (this process) against a ponger and ``readers`` passive readers."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rosgraph_msgs.msg import Clock

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    flag = ["--best-effort"] if best_effort else []
    seconds = str(60.0 + count * 0.005)
    kids = [subprocess.Popen([sys.executable, __file__, "--child", role, "--seconds", seconds, *flag], env=env)
            for role in ["pong"] + ["reader"] * readers]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("bench_dds_ping", context=ctx)
        pub = node.create_publisher(Clock, "bench_dds_ping", _qos(best_effort))
        sub = node.create_subscription(Clock, "bench_dds_pong", lambda m: None, _qos(best_effort), raw=True)
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, ctx.handle)
        t0 = time.monotonic()
        while pub.get_subscription_count() < readers + 1 or sub.get_publisher_count() < 1:
            if time.monotonic() - t0 > 60.0:
                raise RuntimeError(f"bench_dds: {pub.get_subscription_count()} of {readers + 1} readers matched in 60 s")
            time.sleep(0.05)
        time.sleep(0.5)  # the readers' own discovery settles
        pubs, rtts, pub_cpu = [], [], []
        for i in range(count + 200):
            if i == 200:
                r0 = resource.getrusage(resource.RUSAGE_SELF)
            a = time.perf_counter()
            wall, cpu = _timed_publish(pub)
            while True:
                ws.clear_entities()
                ws.add_subscription(sub.handle)
                ws.wait(1_000_000_000)
                if ws.get_ready_entities("subscription") and sub.handle.take_message(Clock, True) is not None:
                    break
            c = time.perf_counter()
            if i >= 200:
                pubs.append(wall)
                rtts.append((c - a) * 1e6)
                pub_cpu.append(cpu)
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        for k in kids:  # (rclpy's SIGTERM handler only shuts their context down: kill)
            k.kill()
        for k in kids:
            k.wait(timeout=10)
    return {"publish_p50": statistics.median(pubs), "publish_p90": _quantile(pubs, 0.9),
            "rtt_p50": statistics.median(rtts), "rtt_p90": _quantile(rtts, 0.9),
            "publish_cpu_p50": statistics.median(pub_cpu),
            "cpu": 1e6 * ((r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)) / count}


def publish_alone(count: int, best_effort: bool, domain: int, pace: float) -> dict[str, float]:
    """``publish`` with no reader matched: wall and thread CPU per call, one call every ``pace`` s (0: back to back)."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("bench_dds_alone", context=ctx)
        pub = node.create_publisher(Clock, "bench_dds_alone", _qos(best_effort))
        walls, cpus = [], []
        for i in range(count + 200):
            wall, cpu = _timed_publish(pub)
            if i >= 200:
                walls.append(wall)
                cpus.append(cpu)
            if pace > 0.0:
                time.sleep(pace)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return {"publish_p50": statistics.median(walls), "publish_p90": _quantile(walls, 0.9),
            "publish_cpu_p50": statistics.median(cpus)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--readers", type=int, nargs="+", default=[0, 1, 2],
                    help="numbers of extra reader processes on the ping topic to measure")
    ap.add_argument("--count", type=int, default=3000, help="round trips per measurement")
    ap.add_argument("--best-effort", action="store_true", help="best-effort QoS (default: reliable, as the loop)")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: random in 100-199)")
    ap.add_argument("--child", choices=["pong", "reader"], help=argparse.SUPPRESS)
    ap.add_argument("--seconds", type=float, default=60.0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        return _child(a.child, a.best_effort, a.seconds)
    domain = a.domain_id if a.domain_id is not None else random.randint(100, 199)
    qos = "best effort" if a.best_effort else "reliable"
    print(f"rclpy + Fast DDS, {qos}, raw 12-byte messages, {a.count} round trips each, "
          f"{time.strftime('%Y-%m-%d')}, load average {os.getloadavg()[0]:.2f}:")
    print("| extra readers | publish us p50 | publish us p90 | publish thread CPU us p50 | round trip us p50 | "
          "round trip us p90 | pinger CPU us / round trip |\n|---|---|---|---|---|---|---|")
    for pace, what in ((1e-3, "no reader at all, one publish per ms"), (0.0, "no reader at all, back to back")):
        r = publish_alone(a.count, a.best_effort, domain, pace)
        print(f"| {what} | {r['publish_p50']:.0f} | {r['publish_p90']:.0f} | {r['publish_cpu_p50']:.0f} | - | - | - |",
              flush=True)
    for n in a.readers:
        r = measure(n, a.count, a.best_effort, domain)
        print(f"| {n} | {r['publish_p50']:.0f} | {r['publish_p90']:.0f} | {r['publish_cpu_p50']:.0f} | "
              f"{r['rtt_p50']:.0f} | {r['rtt_p90']:.0f} | {r['cpu']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
