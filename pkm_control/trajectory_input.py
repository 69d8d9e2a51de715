"""Actuator trajectories from a user's own planner (trajectory_msgs/JointTrajectory on
``pkm/joint_trajectory``), sampled on the control grid as ros2_control's
joint_trajectory_controller samples its trajectories (its ``spline`` interpolation).  ROS-free;
the controller node feeds its PID from here when ``setpoint_source`` is ``trajectory``.

The rules (joint_trajectory_controller's, but where said):

* the six actuator names (:data:`pkm_sim.ACTUATOR_NAMES`), each once, in any order; every point has
  six positions (rad, m), and six velocities and accelerations or none; ``time_from_start``
  strictly increasing from >= 0; every value finite; an active slider's positions within its
  stroke (here: the controller would clamp them).  Anything else is refused with the reason.
* ``header.stamp`` 0 means "now": the trajectory starts at the first state sampled after it came;
  a stamp (sim time) starts it then.  A trajectory that ends before the state now is refused.
* From the state at the first sample after it came (the measured positions and velocities,
  acceleration 0) the trajectory is interpolated to its first point (a first point at time 0 of a
  trajectory that starts now is taken as it is); then segment by segment, with the interpolation the two points allow:
  linear in the positions if either has no velocities, cubic with velocities, quintic with
  velocities and accelerations.  After the last point its positions are held, at rest (rates 0;
  the controller's holds the last point's rates as given).
* A new trajectory replaces the one followed, from the first state after it came.
* Before any trajectory (and when this source is switched on) the measured position of the first
  state is held.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pkm_sim.robot import ACTUATOR_NAMES, RobotDescription

__all__ = ["TrajectoryRejected", "ActuatorTrajectory", "TrajectoryFollower", "interpolate"]


class TrajectoryRejected(ValueError):
    """A trajectory the controller cannot follow; ``str()`` is the reason on one line."""


@dataclass(frozen=True)
class _Point:
    t: float  # s from the start of the trajectory
    p: np.ndarray  # (6,) actuator order
    v: np.ndarray | None
    a: np.ndarray | None


def interpolate(ta: float, a: _Point, tb: float, b: _Point, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration at ``t`` (s) between point ``a`` at ``ta`` and ``b`` at
    ``tb``: linear without velocities at both, cubic with velocities, quintic with velocities and
    accelerations at both (joint_trajectory_controller's ``interpolate_between_points``); ``t`` is
    clamped to the segment, and at a clamped end the linear law applies."""
    T = tb - ta
    s = t - ta
    vel, acc = a.v is not None and b.v is not None, a.a is not None and b.a is not None
    if s < 0.0 or s > T:
        s = min(max(s, 0.0), T)
        vel = acc = False
    p0, p1 = a.p, b.p
    if not vel:
        c1 = (p1 - p0) / T if T > 0.0 else np.zeros(6)
        return p0 + s * c1, c1.copy(), np.zeros(6)
    v0, v1 = a.v, b.v
    if not acc:
        if T > 0.0:
            c2 = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * T - v1 * T) / T**2
            c3 = (2.0 * p0 - 2.0 * p1 + v0 * T + v1 * T) / T**3
        else:
            c2 = c3 = np.zeros(6)
        return (p0 + s * (v0 + s * (c2 + s * c3)), v0 + s * (2.0 * c2 + 3.0 * s * c3), 2.0 * c2 + 6.0 * s * c3)
    a0, a1 = a.a, b.a
    c2 = 0.5 * a0
    if T > 0.0:
        c3 = (-20.0 * p0 + 20.0 * p1 - 3.0 * a0 * T**2 + a1 * T**2 - 12.0 * v0 * T - 8.0 * v1 * T) / (2.0 * T**3)
        c4 = (30.0 * p0 - 30.0 * p1 + 3.0 * a0 * T**2 - 2.0 * a1 * T**2 + 16.0 * v0 * T + 14.0 * v1 * T) / (2.0 * T**4)
        c5 = (-12.0 * p0 + 12.0 * p1 - a0 * T**2 + a1 * T**2 - 6.0 * v0 * T - 6.0 * v1 * T) / (2.0 * T**5)
    else:
        c3 = c4 = c5 = np.zeros(6)
    pos = p0 + s * (v0 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    vel_ = v0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    acc_ = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return pos, vel_, acc_


class ActuatorTrajectory:
    """A checked trajectory in actuator order (module docstring), from the parts of a JointTrajectory.

    ``names``: the joint names; ``points``: (positions, velocities, accelerations, time_from_start ns)
    per point (empty velocities/accelerations: none); ``stamp_ns``: header stamp (0: now).
    """

    def __init__(self, robot: RobotDescription, names: Sequence[str], points: Sequence[tuple], stamp_ns: int) -> None:
        names = list(names)
        if sorted(names) != sorted(ACTUATOR_NAMES):
            missing = [n for n in ACTUATOR_NAMES if n not in names]
            extra = [n for n in names if n not in ACTUATOR_NAMES or names.count(n) > 1]
            raise TrajectoryRejected(f"joint_names {names}: valid: the six actuators {list(ACTUATOR_NAMES)}, each once, "
                                     f"in any order (missing {missing}, unknown or repeated {extra})")
        if not points:
            raise TrajectoryRejected("no points: valid: one or more JointTrajectoryPoints")
        order = [names.index(n) for n in ACTUATOR_NAMES]
        lim = np.asarray(robot.zeta_limits, dtype=float)
        active = np.asarray(robot.prismatic_active, dtype=bool)
        out: list[_Point] = []
        last = -1
        for j, (pos, vel, acc, tfs) in enumerate(points):
            arrays = []
            for what, values, need in (("positions", pos, True), ("velocities", vel, False),
                                       ("accelerations", acc, False)):
                v = np.asarray(list(values), dtype=float)
                if v.size == 0 and not need:
                    arrays.append(None)
                    continue
                if v.size != 6 or not np.all(np.isfinite(v)):
                    raise TrajectoryRejected(f"point {j}: {what} {v.tolist()}: valid: 6 finite numbers (rad, m; per s"
                                             f"{'' if what == 'positions' else ' or s^2'}){'' if need else ', or none'}")
                arrays.append(v[order])
            p, v, a = arrays
            if a is not None and v is None:
                raise TrajectoryRejected(f"point {j}: accelerations without velocities: valid: velocities too, or neither")
            if int(tfs) < 0 or int(tfs) <= last:
                raise TrajectoryRejected(f"point {j}: time_from_start {int(tfs) * 1e-9:g} s: valid: >= 0 and after the "
                                         f"point before ({max(last, 0) * 1e-9:g} s)")
            beyond = [i for i in range(3) if active[i] and not lim[i, 0] <= p[3 + i] <= lim[i, 1]]
            if beyond:
                i = beyond[0]
                raise TrajectoryRejected(f"point {j}: {ACTUATOR_NAMES[3 + i]} = {p[3 + i]:g} m: valid: within the stroke "
                                         f"[{lim[i, 0]:g}, {lim[i, 1]:g}] m")
            last = int(tfs)
            out.append(_Point(int(tfs) * 1e-9, p, v, a))
        self.points = out
        self.stamp_ns = int(stamp_ns)

    @property
    def duration(self) -> float:
        """s from the start to the last point."""
        return self.points[-1].t


class TrajectoryFollower:
    """The setpoints of a controller that follows trajectories (module docstring)."""

    def __init__(self) -> None:
        self._new: ActuatorTrajectory | None = None  # came, not sampled yet
        self._traj: ActuatorTrajectory | None = None
        self._start = 0.0  # s, the trajectory's start
        self._before: tuple[float, _Point] | None = None  # the state it is interpolated from
        self._hold: np.ndarray | None = None  # (6,) held positions before any trajectory

    def accept(self, traj: ActuatorTrajectory, now_ns: int | None) -> None:
        """A checked trajectory, followed from the next sample; ``now_ns`` the latest state's stamp
        (None: none yet).  A stamped one that ends before it: TrajectoryRejected."""
        if traj.stamp_ns and now_ns is not None and traj.stamp_ns * 1e-9 + traj.duration < now_ns * 1e-9:
            raise TrajectoryRejected(f"it ends at t = {traj.stamp_ns * 1e-9 + traj.duration:.6f} s, before the state "
                                     f"now at {now_ns * 1e-9:.6f} s (header.stamp 0 starts it now)")
        self._new = traj

    def restart(self) -> None:
        """Forget the trajectory (a reset, the source switched): the next state's position is held."""
        self._new = self._traj = self._before = self._hold = None

    def sample(self, t_ns: int, measured_position: np.ndarray, measured_velocity: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Setpoint position, velocity and acceleration (6,) for the state stamped ``t_ns``."""
        t = t_ns * 1e-9
        if self._new is not None:
            tr, self._new = self._new, None
            self._traj = tr
            self._start = tr.stamp_ns * 1e-9 if tr.stamp_ns else t
            self._before = (t, _Point(0.0, np.asarray(measured_position, dtype=float).copy(),
                                      np.asarray(measured_velocity, dtype=float).copy(), np.zeros(6)))
        tr = self._traj
        if tr is None:
            if self._hold is None:
                self._hold = np.asarray(measured_position, dtype=float).copy()
            return self._hold.copy(), np.zeros(6), np.zeros(6)
        pts = tr.points
        first_t = self._start + pts[0].t
        if t < first_t:  # from the state it came in to its first point
            tb, before = self._before
            return interpolate(tb, before, first_t, pts[0], t)
        for a, b in zip(pts, pts[1:]):
            ta, tb = self._start + a.t, self._start + b.t
            if ta <= t < tb:
                return interpolate(ta, a, tb, b, t)
        return pts[-1].p.copy(), np.zeros(6), np.zeros(6)

