"""The launcher's recorder and the waits that make its bag hold every message of the run: the
start once every publisher is matched, the drain at the end of the run, the wait until the
traffic of a paused simulator has stopped, and the last words of the stopped nodes."""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

from .plan import LaunchPlan

__all__ = ["LaunchRecorder"]

#: s the launch waits for the recorder to match every publisher of the node set
PUBLISHERS_WAIT_S = 60.0


class LaunchRecorder:
    """A :class:`~pkm_tools.bag.Recorder` on the launcher's node: the set's topics into the plan's
    bag, or nothing (no subscription, no bag) when the plan does not record."""

    def __init__(self, plan: LaunchPlan, node: Any) -> None:
        from pkm_ros.interfaces import INPUT_TOPICS, PLANNER_TOPICS, TOPICS
        from pkm_ros.names import node_fqn, resolve_topic

        from ..bag import Recorder, default_topics

        self.recording = plan.record is not None
        self.node = node
        self.namespace = plan.namespace
        topics = default_topics(namespace=plan.namespace) if self.recording else {}
        inputs = INPUT_TOPICS + (() if "planner" in plan.nodes else PLANNER_TOPICS)  # a user's planner is an input
        #: topics recorded whoever publishes them (a user's commands)
        self.inputs = {resolve_topic(TOPICS[k], plan.namespace) for k in inputs}
        self.recorder = Recorder(plan.record, topics, own_nodes=[node_fqn(n, plan.namespace) for n in plan.nodes],
                                 open_topics=self.inputs)
        self.recorder.attach(node)

    def _topic(self, key: str) -> str:
        from pkm_ros.interfaces import TOPICS
        from pkm_ros.names import resolve_topic

        return resolve_topic(TOPICS[key], self.namespace)

    def wait_for_publishers(self, stop: threading.Event, nodes_alive: Callable[[], bool]) -> bool:
        """Until the recorder is matched with every publisher of the set (each exists from its node's
        start), then add the bag's connections; False if a node exited first."""
        t0 = time.monotonic()
        while not stop.is_set():
            matched = {t: v for t, v in self.recorder.matched().items() if t not in self.inputs}
            if all(v >= 1 for v in matched.values()):
                break
            if time.monotonic() - t0 > PUBLISHERS_WAIT_S:
                raise RuntimeError(f"recorder: publishers not found within {PUBLISHERS_WAIT_S:g} s: {matched}")
            if not nodes_alive():
                return False
            time.sleep(0.05)
        self.recorder.prepare()  # the bag's connections, before the traffic (not at first messages, mid-run)
        return True

    def drain(self, steps: int) -> None:
        """Wait until the recorder has every per-period message of step ``steps`` and traffic has stopped.

        The recorder may lag far behind the loop on a loaded machine: the wait is bounded by a
        lack of progress (15 s without a new message), not by a total time.
        """
        if not self.recording:
            return
        rec = self.recorder
        per_period = {self._topic("clock"): steps + 1, self._topic("joint_states"): steps + 1,
                      self._topic("efforts"): steps}
        last_total, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 15.0:
            total = sum(rec.counts.values())
            if total != last_total:
                last_total, quiet_since = total, time.monotonic()
            complete = all(rec.counts.get(t, 0) >= n for t, n in per_period.items())
            if complete and time.monotonic() - quiet_since > 1.0:
                return
            time.sleep(0.05)

    def wait_until_quiet(self, clock_ns: int, quiet: float = 1.0, stall: float = 15.0, limit: float = 60.0) -> None:
        """Until the recorder has the /clock of ``clock_ns`` and no state for ``quiet`` s (or ``stall`` s
        without any progress, or ``limit`` s in all: a paused realtime simulator may still publish now
        and then)."""
        per_step = [self._topic(k) for k in ("clock", "joint_states")]
        last_total, since, t0 = -1, time.monotonic(), time.monotonic()
        while time.monotonic() - since < stall and time.monotonic() - t0 < limit:
            total = sum(self.recorder.counts.get(t, 0) for t in per_step)
            if total != last_total:
                last_total, since = total, time.monotonic()
            if self.recorder.clock_ns >= clock_ns and time.monotonic() - since > quiet:
                return
            time.sleep(0.05)

    def take_the_rest(self, quiet: float = 0.5, limit: float = 5.0) -> None:
        """After the nodes stopped: spin the launcher's node for what is still queued for the
        recorder (their last words), until ``quiet`` s without one or ``limit`` s in all."""
        from pkm_ros.wait_set_loop import spin_node

        t0 = time.monotonic()
        last_total, last_change = sum(self.recorder.counts.values()), time.monotonic()

        def settled() -> bool:
            nonlocal last_total, last_change
            now, total = time.monotonic(), sum(self.recorder.counts.values())
            if total != last_total:
                last_total, last_change = total, now
            return now - last_change > quiet or now - t0 > limit
        spin_node(self.node, until=settled)
