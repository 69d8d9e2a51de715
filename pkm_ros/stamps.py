"""Stamps as integer nanoseconds, and the wall clock of the nodes' housekeeping timers."""
from __future__ import annotations

from typing import Any

from rclpy.clock import Clock, ClockType

__all__ = ["stamp_ns", "set_stamp", "steady_clock"]


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (the pairing key of lockstep)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp: Any, ns: int) -> None:
    """Write integer nanoseconds ``ns`` (>= 0) into a builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    stamp.sec = sec
    stamp.nanosec = nsec


def steady_clock() -> Clock:
    """A clock for the nodes' housekeeping timers: wall time whatever ``use_sim_time`` says
    (a timer on sim time would not fire before the first /clock, nor while paused)."""
    return Clock(clock_type=ClockType.STEADY_TIME)
