"""The wall-clock period schedule of a realtime loop and its lateness statistics (no rclpy).

The simulator node in realtime mode on the fast path steps when :attr:`PeriodClock.next_ns`
passes; :meth:`PeriodClock.tick` records how late each period started (the jitter) and keeps
the schedule from bursting after a long stall.  :meth:`PeriodClock.summary` is the line that
``bench/bench_ros_loop.py --realtime`` reads from the simulator's final diagnostic.
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["PeriodClock"]


class PeriodClock:
    """Deadlines every period (ns of the monotonic clock) and the lateness of the last ``size`` periods."""

    #: periods behind the schedule after which it restarts from now (e.g. paused by the OS): no burst
    MAX_BEHIND = 10

    def __init__(self, size: int = 1 << 16) -> None:
        self.next_ns: int | None = None  # the next period's start; None: not started
        self.late = np.zeros(size, dtype=np.int64)  # ns, ring buffer of recent period-start lateness
        self.count = 0  # periods ticked
        self.overruns = 0  # restarts of the schedule
        self.zero_periods = 0  # periods stepped with zero efforts (counted by the caller)

    def start(self, period_ns: int, now_ns: int | None = None) -> None:
        """The first period starts one period from now."""
        self.next_ns = (time.monotonic_ns() if now_ns is None else now_ns) + period_ns

    def tick(self, period_ns: int, now_ns: int | None = None) -> None:
        """A period starts (at ``now_ns``, default now): record its lateness, schedule the next."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        self.late[self.count % self.late.size] = now - self.next_ns
        self.count += 1
        self.next_ns += period_ns
        if now - self.next_ns > self.MAX_BEHIND * period_ns:
            self.overruns += 1
            self.next_ns = now + period_ns

    def summary(self) -> str:
        """How late the recent periods started (median, p99, max, ms) and the overruns ("" before any).

        >>> c = PeriodClock(size=4)
        >>> c.start(1_000_000, now_ns=0)
        >>> for now in (1_000_000, 2_500_000, 3_000_000):  # on time, 0.5 ms late, on time
        ...     c.tick(1_000_000, now_ns=now)
        >>> print(c.summary().replace("; ", ";\\n"))
        ;
        period start lateness over the last 3 periods: median 0.000 ms, p99 0.500 ms, max 0.500 ms;
        0 overruns;
        0 periods with zero efforts
        """
        n = min(self.count, self.late.size)
        if n == 0:
            return ""
        late = np.sort(self.late[:n]) * 1e-6
        return (f"; period start lateness over the last {n} periods: median {late[n // 2]:.3f} ms, "
                f"p99 {late[min(n - 1, int(0.99 * n))]:.3f} ms, max {late[-1]:.3f} ms; {self.overruns} overruns; "
                f"{self.zero_periods} periods with zero efforts")
