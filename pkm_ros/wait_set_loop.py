"""How a node spins: on a standard rclpy executor (what a normal ROS 2 install does with any node,
and what the in-process tests use), or in the wait-set loop: the node's hot subscriptions (the
per-control-period messages) are waited on with one rcl wait set in the main thread, while a
standard executor in a background thread serves everything else (services, parameters, timers).
The standard executor rebuilds its wait set and wraps every callback in a task per message; the
direct wait does neither.  Both call the same callbacks, so they give the same results.
"""
from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable

import rclpy
from rclpy.guard_condition import GuardCondition
from rclpy.node import Node

from .realtime import REALTIME_SWITCH_INTERVAL, set_realtime_priority
from .wait_set_node import WaitSetNode

__all__ = ["spin_node", "spin_wait_set", "loop_summary"]


def spin_node(node: Node, *, fast: bool | None = None, until: Callable[[], bool] | None = None) -> None:
    """Spin ``node`` until shutdown (or ``until()`` is true): in the wait-set loop if it was built with ``fast_path``."""
    fast = getattr(node, "fast_path", False) if fast is None else fast
    if not fast:
        ex = rclpy.executors.SingleThreadedExecutor(context=node.context)
        ex.add_node(node)
        try:
            while node.context.ok() and not (until and until()):
                ex.spin_once(timeout_sec=0.1)
        finally:
            ex.remove_node(node)
            ex.shutdown()
        return
    spin_wait_set(node, until)



#: ns before a deadline from which the wait-set loop stops waiting in rcl and sleeps (clock_nanosleep)
#: straight to the deadline, then takes what came and steps: a wait set's timeout overshoots on a busy
#: machine (it re-takes DDS locks on waking), a sleep much less.  Messages that come in the last
#: stretch are taken at the deadline, before the step they feed: nothing in the loop needs them sooner.
_SLEEP_MARGIN_NS = 1_000_000


def spin_wait_set(node: WaitSetNode, until: Callable[[], bool] | None) -> None:
    """Serve ``node``'s hot subscriptions and deadline from one rcl wait set in this thread (module docstring)."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerGuardCondition

    ctx = node.context
    node.take_clock_on_fast_path()  # use_sim_time: /clock taken here, not by the executor
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()

    def background() -> None:
        # one step below the wait-set loop: never preempted by ordinary processes while it holds
        # the GIL the loop waits for (services, timers: short callbacks)
        prio = getattr(node, "realtime_priority", 0)
        set_realtime_priority(node, prio - 1 if prio > 1 else 0, "executor thread")
        while ctx.ok() and not stop.is_set():
            try:
                ex.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - a failed callback must not stop the services
                if ctx.ok() and not stop.is_set():
                    node.get_logger().error(f"callback failed: {type(exc).__name__}: {exc}")
    th = threading.Thread(target=background, name=f"{node.get_name()}-executor", daemon=True)
    th.start()
    # woken by rclpy's SIGINT handler where it is installed (an rclpy.init() of the caller's); a node
    # process has it off (run_node_main): there the stop is raised once the wait returns (<= 50 ms)
    sigint = SignalHandlerGuardCondition(context=ctx)
    wake = GuardCondition(None, None, context=ctx)  # triggered by node.wake_hot_loop()
    node._hot_wake = wake
    if set_realtime_priority(node, getattr(node, "realtime_priority", 0), "wait-set loop"):
        # the executor thread runs Python between its waits (timers, services): holding the GIL it
        # would keep the FIFO loop waiting up to the default 5 ms switch interval
        sys.setswitchinterval(REALTIME_SWITCH_INTERVAL)
    version: int | None = None  # the hot_version the wait set was built for (None: not yet)
    max_wait = 50_000_000
    stats = node.hot_stats
    perf = time.perf_counter
    cpu = time.thread_time
    try:
        while ctx.ok() and not (until and until()):
            if node.hot_version != version:  # first, or a hot subscription came at run time (sim time on)
                version = node.hot_version  # read before the list: a change after it is seen next time
                subs = list(node.hot_subscriptions)
                ws = _rclpy.WaitSet(len(subs), 2, 0, 0, 0, 0, ctx.handle)
                pointers = [(s.handle.pointer, s, getattr(s, "pkm_with_info", False)) for s in subs]
            dl = node.hot_deadline_ns()
            timeout = max_wait
            if dl is not None:
                left = dl - time.monotonic_ns()
                if left <= _SLEEP_MARGIN_NS:  # the last stretch: one precise sleep, then take what came
                    if left > 0:
                        time.sleep(left * 1e-9)
                    timeout = 0
                else:
                    timeout = min(max_wait, left - _SLEEP_MARGIN_NS)
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.add_guard_condition(sigint.handle)
            ws.add_guard_condition(wake.handle)
            t0 = perf()
            ws.wait(timeout)
            t1 = perf()
            c1 = cpu()
            stats["wait_s"] += t1 - t0
            stats["loops"] += 1
            if not ctx.ok():
                break
            ready = ws.get_ready_entities("subscription")
            if ready:
                for ptr, s, with_info in pointers:
                    if ptr in ready:
                        while True:
                            taken = s.handle.take_message(s.msg_type, s.raw)
                            if taken is None:
                                break
                            stats["messages"] += 1
                            try:
                                if with_info:
                                    s.callback(taken[0], taken[1])
                                else:
                                    s.callback(taken[0])
                            except Exception as exc:  # noqa: BLE001 - one bad message must not stop the node
                                node.get_logger().error(
                                    f"callback on {s.topic_name} failed: {type(exc).__name__}: {exc}",
                                    throttle_duration_sec=1.0)
                try:
                    node.on_hot_batch()
                except Exception as exc:  # noqa: BLE001 - as for a callback
                    node.get_logger().error(f"on_hot_batch failed: {type(exc).__name__}: {exc}",
                                            throttle_duration_sec=1.0)
            if dl is not None and time.monotonic_ns() >= dl:
                node.on_hot_deadline()
            stats["callback_s"] += perf() - t1
            stats["callback_cpu_s"] += cpu() - c1
            if ready and dl is None and node.hot_batch_gap_s > 0.0:
                time.sleep(node.hot_batch_gap_s)
    finally:
        stop.set()
        th.join(timeout=2.0)
        node._hot_wake = None
        for g in (sigint, wake):
            try:
                g.destroy()
            except Exception:  # noqa: BLE001
                pass
        ex.remove_node(node)
        ex.shutdown()


def loop_summary(node: Any) -> str:
    """One line on where the wait-set loop's time went (for the log at shutdown)."""
    st = getattr(node, "hot_stats", None)
    if not st or not st["messages"]:
        return ""
    n = st["messages"]
    return (f"fast loop: {n} messages, {1e6 * st['callback_s'] / n:.1f} us of work per message "
            f"({1e6 * st['callback_cpu_s'] / n:.1f} us CPU, {1e6 * getattr(node, 'core_time', 0.0) / n:.1f} us CPU "
            f"of it in the core), {st['wait_s']:.2f} s waiting in {st['loops']} waits")
