"""Simulation time in integer nanoseconds, as ROS time is: the one home of the s <-> ns rules.

The nodes stamp every per-period message with the sim time in ns and pair messages by that
stamp (lockstep), so a period must be a whole number of ns and every conversion must round the
same way everywhere: the ROS runs and the ROS-free runs of the experiment then step the same
instants.  ROS-free.
"""
from __future__ import annotations

import math

__all__ = ["seconds_to_ns", "period_ns"]


def seconds_to_ns(t: float) -> int:
    """s to integer ns (ROS time), rounded to the nearest ns.

    >>> seconds_to_ns(1.2), seconds_to_ns(0.2e-3)
    (1200000000, 200000)
    """
    return int(round(t * 1e9))


def period_ns(name: str, period: float) -> int:
    """A period in s as integer nanoseconds; ValueError naming ``name`` unless it is a whole number
    of ns in (0, 0.1] s.

    >>> period_ns("control_period", 0.0002)
    200000
    >>> period_ns("control_period", 1e-10)
    Traceback (most recent call last):
    ValueError: parameter 'control_period' has value 1e-10; valid: a whole number of nanoseconds (s)
    """
    if not (isinstance(period, (int, float)) and math.isfinite(period) and 0.0 < period <= 0.1):
        raise ValueError(f"parameter {name!r} has value {period!r}; valid: a period in (0, 0.1] s")
    ns = seconds_to_ns(period)
    if ns < 1 or abs(ns - period * 1e9) > 1e-3:
        raise ValueError(f"parameter {name!r} has value {period!r}; valid: a whole number of nanoseconds (s)")
    return ns
