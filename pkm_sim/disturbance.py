"""The disturbance schedule: wrenches on the end effector in integer-nanosecond sim time (ROS-free).

One :class:`Disturbance` is a wrench [Fx, Fy, Mz] (N, N, N m) at the platform centre that
ramps in linearly over ``ramp`` s, holds for ``duration`` s (or until cleared) and ramps out.
Times are integer ns (ROS time), so 0.1 s + 0.2 s ends at 0.3 s exactly.  The wrench held
over the control period [t_k, t_k+1) is the one scheduled at t_k (:meth:`DisturbanceSchedule.wrench_at`),
the same zero-order hold as the efforts.  Used by the simulator node (``disturbance.*``
parameters, ``pkm/inject_disturbance``, ``pkm/clear_disturbance``) and by the experiment's
ROS-free runs (:meth:`pkm_tools.experiment.spec.RunSpec.disturbance_at`).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .service_limits import check_disturbance, check_disturbance_id
from .sim_time import seconds_to_ns

__all__ = ["Disturbance", "DisturbanceSchedule", "startup_disturbance", "startup_disturbance_error"]


class Disturbance:
    """One scheduled wrench (N, N, N m) with integer-ns times: ramp in, hold, ramp out."""

    __slots__ = ("id", "wrench", "start_ns", "duration_ns", "ramp_ns")

    def __init__(self, id_: int, wrench: Sequence[float], start_ns: int, duration_ns: int | None, ramp_ns: int):
        self.id = id_
        self.wrench = np.asarray(wrench, dtype=float)
        self.start_ns = start_ns
        self.duration_ns = duration_ns  # None: until cleared
        self.ramp_ns = ramp_ns

    @classmethod
    def from_seconds(cls, id_: int, wrench: Sequence[float], start: float, duration: float | None,
                     ramp: float = 0.0) -> "Disturbance":
        """From s (``duration`` None or < 0: until cleared)."""
        return cls(id_, wrench, seconds_to_ns(start), None if duration is None or duration < 0
                   else seconds_to_ns(duration), seconds_to_ns(ramp))

    def factor(self, t_ns: int) -> float:
        """0..1 at sim time t_ns; active on [start, start + ramp + duration + ramp).

        Example: from t = 0 for 1000 ns with a 100 ns ramp: half at 50 ns, full from 100 ns to
        1100 ns (ramp + duration), half again at 1150 ns, zero from 1200 ns:

        >>> d = Disturbance(1, (1.0, 0.0, 0.0), start_ns=0, duration_ns=1_000, ramp_ns=100)
        >>> [d.factor(t) for t in (0, 50, 100, 1_099, 1_100, 1_150, 1_200)]
        [0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0]
        """
        dt = t_ns - self.start_ns
        if dt < 0:
            return 0.0
        r = self.ramp_ns
        if r > 0 and dt < r:
            return dt / r
        if self.duration_ns is None:
            return 1.0
        full_end = r + self.duration_ns
        if dt < full_end:
            return 1.0
        if r > 0 and dt < full_end + r:
            return 1.0 - (dt - full_end) / r
        return 0.0

    def expired(self, t_ns: int) -> bool:
        return self.duration_ns is not None and t_ns - self.start_ns >= 2 * self.ramp_ns + self.duration_ns

    def describe(self) -> str:
        d = "until cleared" if self.duration_ns is None else f"for {self.duration_ns * 1e-9:g} s"
        w = self.wrench
        return (f"disturbance {self.id}: Fx = {w[0]:g} N, Fy = {w[1]:g} N, Mz = {w[2]:g} N m from t = "
                f"{self.start_ns * 1e-9:.9g} s {d}" + (f", ramp {self.ramp_ns * 1e-9:g} s" if self.ramp_ns else ""))


class DisturbanceSchedule:
    """The active disturbances of a simulation, summed; expired ones are dropped as time passes."""

    def __init__(self) -> None:
        self.active: list[Disturbance] = []
        self.next_id = 1  # ids of injected disturbances; 0 is the start-up one

    def __bool__(self) -> bool:
        return bool(self.active)

    def reset(self, startup: Disturbance | None = None) -> None:
        """Drop every disturbance; schedule ``startup`` (ids keep counting)."""
        self.active = [] if startup is None else [startup]

    def inject(self, wrench: Sequence[float], start_ns: int, duration_ns: int | None, ramp_ns: int) -> Disturbance:
        d = Disturbance(self.next_id, wrench, start_ns, duration_ns, ramp_ns)
        self.next_id += 1
        self.active.append(d)
        return d

    def request(self, force: tuple[float, float, float], torque: tuple[float, float, float], start_time: float,
                duration: float, ramp: float, now_ns: int, max_force: float, max_torque: float) -> tuple[bool, str, int]:
        """An InjectDisturbance request in plain numbers (N, N m, s): checked (:func:`check_disturbance`),
        then scheduled from ``start_time`` (0, the field's default, or < 0: ``now_ns``, the sim time
        the request is handled at) for ``duration`` (< 0: until cleared).  A window that would end
        by ``now_ns`` (it could never act) is refused, naming the sim time.
        Returns (success, message, id); the id is 0 for a refused request.

        >>> s = DisturbanceSchedule()
        >>> s.request((0, 0, 0), (0, 0, 0.3), 0.0, 0.5, 0.0, 2_400_000_000, 1e3, 1e2)[:2]
        (True, 'scheduled disturbance 1: Fx = 0 N, Fy = 0 N, Mz = 0.3 N m from t = 2.4 s for 0.5 s')
        >>> s.request((0, 0, 0), (0, 0, 0.3), 1.0, 0.5, 0.0, 2_400_000_000, 1e3, 1e2)[1]
        'rejected: start_time = 1 s, duration = 0.5 s, ramp = 0 s: the disturbance would end at t = 1.5 s, \
before the current sim time t = 2.4 s (start_time 0 means now)'
        """
        why = check_disturbance(force, torque, start_time, duration, ramp, max_force, max_torque)
        if why:
            return False, f"rejected: {why}", 0
        start_ns = now_ns if start_time <= 0.0 else seconds_to_ns(start_time)
        duration_ns, ramp_ns = None if duration < 0 else seconds_to_ns(duration), seconds_to_ns(ramp)
        if duration_ns is not None and start_ns + 2 * ramp_ns + duration_ns <= now_ns:
            return False, (f"rejected: start_time = {start_time:g} s, duration = {duration:g} s, ramp = {ramp:g} s: the "
                           f"disturbance would end at t = {(start_ns + 2 * ramp_ns + duration_ns) * 1e-9:.9g} s, before "
                           f"the current sim time t = {now_ns * 1e-9:.9g} s (start_time 0 means now)"), 0
        d = self.inject((force[0], force[1], torque[2]), start_ns, duration_ns, ramp_ns)
        return True, "scheduled " + d.describe(), d.id

    def clear_request(self, id_: int) -> tuple[bool, str, int]:
        """A ClearDisturbance request: (success, message, how many were cleared); ``id_`` 0 clears all."""
        why = check_disturbance_id(id_)
        if why:
            return False, f"rejected: {why}", 0
        cleared = self.clear(id_)
        if id_ == 0 or cleared > 0:
            return True, f"cleared {cleared} disturbance(s)", cleared
        return False, f"no disturbance with id {id_} (active ids: {self.ids()})", cleared

    def clear(self, id_: int) -> int:
        """Remove the disturbance ``id_`` (0: all); the number removed."""
        before = len(self.active)
        self.active = [] if id_ == 0 else [d for d in self.active if d.id != id_]
        return before - len(self.active)

    def ids(self) -> list[int]:
        return [d.id for d in self.active]

    def wrench_at(self, t_ns: int) -> np.ndarray:
        """[Fx, Fy, Mz] (N, N, N m) scheduled at sim time t_ns: the sum of the active disturbances."""
        if not self.active:
            return np.zeros(3)
        w = np.zeros(3)
        keep = []
        for d in self.active:
            f = d.factor(t_ns)
            if f:
                w = w + f * d.wrench
            if not d.expired(t_ns):
                keep.append(d)
        self.active = keep
        return w


def startup_disturbance(p: dict[str, Any]) -> Disturbance | None:
    """The disturbance of the ``disturbance.*`` parameters (id 0; None if the wrench is zero)."""
    w = p["disturbance.wrench"]
    if not any(v != 0.0 for v in w):
        return None
    return Disturbance.from_seconds(0, w, p["disturbance.start_time"], p["disturbance.duration"],
                                    p["disturbance.ramp"])


def startup_disturbance_error(p: dict[str, Any]) -> str | None:
    """Why the ``disturbance.*`` parameters (scheduled at start-up and after every reset) are refused:
    the limits of an InjectDisturbance request (max_force, max_torque, duration), named as parameters."""
    w = p["disturbance.wrench"]
    if not any(v != 0.0 for v in w):
        return None
    why = check_disturbance((w[0], w[1], 0.0), (0.0, 0.0, w[2]), p["disturbance.start_time"],
                            p["disturbance.duration"], p["disturbance.ramp"], p["max_force"], p["max_torque"])
    if why:
        return (f"parameters 'disturbance.*' (wrench {list(w)!r}, start_time {p['disturbance.start_time']!r}, "
                f"duration {p['disturbance.duration']!r}, ramp {p['disturbance.ramp']!r}): {why}")
    return None
