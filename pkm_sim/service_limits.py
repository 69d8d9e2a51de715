"""The valid ranges of the simulator's service request fields: one check per field, used by
the simulator node (which refuses the request with the reason) and by the ``pkm`` tools
(which refuse the command line before anything is sent).  ROS-free: plain numbers in,
``None`` (valid) or the reason out.  The ranges are also the comments of msgs/srv/*.srv.
"""
from __future__ import annotations

import math
from typing import Any

__all__ = ["MAX_STEPS", "MAX_DISTURBANCE_ID", "MAX_TIME", "MAX_RAMP", "check_steps", "check_disturbance_id",
           "check_disturbance", "check_reset"]

#: StepSimulation.steps: at most this many control periods per request (1e9 periods = 55 h of sim time at 0.2 ms).
MAX_STEPS = 1_000_000_000
#: ClearDisturbance.id: 0 (all) or a handle InjectDisturbance returned, at most this (the uint32 range's signed half).
MAX_DISTURBANCE_ID = 2**31 - 1
#: s, the largest start_time and duration of a disturbance (sim time).
MAX_TIME = 1e9
#: s, the largest ramp of a disturbance.
MAX_RAMP = 100.0


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_steps(steps: Any) -> str | None:
    """Why ``steps`` is not a valid StepSimulation.steps (None if it is): an integer in [1, MAX_STEPS]."""
    if not _is_int(steps) or not 1 <= steps <= MAX_STEPS:
        return f"steps = {steps!r}; valid: an integer in [1, {MAX_STEPS}] (control periods)"
    return None


def check_disturbance_id(id_: Any) -> str | None:
    """Why ``id_`` is not a valid ClearDisturbance.id (None if it is): 0 (all) or in [1, MAX_DISTURBANCE_ID]."""
    if not _is_int(id_) or not 0 <= id_ <= MAX_DISTURBANCE_ID:
        return f"id = {id_!r}; valid: 0 (every disturbance) or a handle in [1, {MAX_DISTURBANCE_ID}]"
    return None


def check_disturbance(force: tuple[float, float, float], torque: tuple[float, float, float], start_time: float,
                      duration: float, ramp: float, max_force: float | None = None,
                      max_torque: float | None = None) -> str | None:
    """Why an InjectDisturbance request (or the start-up ``disturbance.*`` parameters) must be refused.

    ``force`` (N) and ``torque`` (N m) in the base frame: only force x, y and torque z may be
    non-zero (a planar robot).  ``start_time`` s (0 or < 0: now), ``duration`` s (> 0, or < 0:
    until cleared; 0 would act for no time and is refused), ``ramp`` s in [0, MAX_RAMP].
    ``max_force``/``max_torque``: the simulator's limits on |(Fx, Fy)| and |Mz| (None: unchecked,
    e.g. by a tool that does not know the node's values).
    """
    comps = {"force.x": force[0], "force.y": force[1], "force.z": force[2],
             "torque.x": torque[0], "torque.y": torque[1], "torque.z": torque[2]}
    for k, v in list(comps.items()) + [("start_time", start_time), ("duration", duration), ("ramp", ramp)]:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return f"{k} = {v!r}: every field must be a finite number"
    for k in ("force.z", "torque.x", "torque.y"):
        if comps[k] != 0.0:
            return (f"{k} = {comps[k]!r}: the planar robot takes only force.x, force.y (N) and torque.z (N m); "
                    f"{k} must be 0")
    f = math.hypot(comps["force.x"], comps["force.y"])
    if max_force is not None and f > max_force:
        return f"|(force.x, force.y)| = {f:g} N exceeds max_force = {max_force:g} N"
    if max_torque is not None and abs(comps["torque.z"]) > max_torque:
        return f"|torque.z| = {abs(comps['torque.z']):g} N m exceeds max_torque = {max_torque:g} N m"
    if ramp < 0.0 or ramp > MAX_RAMP:
        return f"ramp = {ramp!r} s; valid: [0, {MAX_RAMP:g}] s"
    if duration == 0.0:
        return "duration = 0 s would act for no time; valid: > 0 s, or < 0 for until cleared"
    if duration > MAX_TIME or start_time > MAX_TIME:
        return f"start_time = {start_time!r} s, duration = {duration!r} s; valid: at most {MAX_TIME:g} s"
    return None


def check_reset(pose: Any, zeta: Any, branches: Any) -> str | None:
    """Why a ResetSimulation request's ``pose`` (m, m, rad), ``zeta`` (m) and ``branches`` (the
    node's start values where the request left them empty) are refused (None if valid)."""
    for name, v, n in (("pose", pose, 3), ("zeta", zeta, 3), ("branches", branches, 3)):
        if len(v) != n or not all(math.isfinite(x) for x in v):
            return f"{name} = {list(v)}; valid: {n} finite numbers or empty"
    if any(b not in (1, -1) for b in branches):
        return f"branches = {list(branches)}; valid: each +1 or -1"
    return None
