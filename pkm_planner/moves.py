"""Moves planned at run time, from where the platform is planned to be, moving or not: their
durations from velocity and acceleration limits, the stop that brings a plan to rest, the slider
motion of a goal that moves or holds its sliders, and the checks a plan passes before it is
followed (reach, type-II crossings).  ROS-free; :mod:`pkm_planner.goals` uses them.

A move from a state (X0, V0, A0) to a pose X1 is a :class:`~pkm_planner.trajectory.PosePath`
whose first move starts with that rate and acceleration: per coordinate of (x, y, alpha) the
quintic that matches position, velocity and acceleration at its start and rests at X1 (a
straight line in the pose space when it starts at rest).  Its duration is the shortest that keeps
the peak translation speed |(x', y')| and acceleration and the peak rotation rate |alpha'| and
acceleration within :class:`MoveLimits` (a start already beyond a limit keeps that value as the
bound); the following moves of a path start at rest, each as short as the limits allow.

A stop (a cancel) is the quartic that reaches rest from (X0, V0, A0) with zero acceleration,
``X(T) = X0 + T (V0 / 2 + A0 T / 12)`` (the integral of the cubic velocity from (V0, A0) to
rest), its duration the shortest within the acceleration limits, at most ``stop_time``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pkm_sim import kinematics as K
from pkm_sim.errors import ConfigError
from pkm_sim.robot import RobotDescription

from .gradient_flow import GradientFlow
from .redundancy import RedundancyStrategy
from .setpoints import stroke_samples, unreachable_chains
from .trajectory import PosePath, quintic, start_basis

__all__ = ["MoveLimits", "MIN_DURATION", "nearest_angle", "move_duration", "stop_duration", "rest_offset",
           "goal_path", "stop_path", "SliderMove", "TimeShifted", "plan_problem"]

#: s, the shortest move (a goal at the pose the platform is at is a move of this duration)
MIN_DURATION = 0.01
#: s, spacing of the samples of a plan check (a type-II crossing shows as a sign change of det A)
CHECK_DT = 0.002
#: the most samples of one move in a plan check
MAX_CHECKS = 2000
_TAU = np.linspace(0.0, 1.0, 101)  # samples of a move for its peak rates
_S, _DS, _DDS = quintic(_TAU)
_B1, _DB1, _DDB1, _B2, _DB2, _DDB2 = start_basis(_TAU)


@dataclass(frozen=True)
class MoveLimits:
    """Limits of a move planned at run time (SI): peak translation speed (m/s) and acceleration
    (m/s^2) of (x, y), peak rotation rate (rad/s) and acceleration (rad/s^2) of alpha, and the
    longest stop of a cancel (s)."""

    linear_speed: float = 0.5
    linear_acceleration: float = 5.0
    angular_speed: float = 2.0
    angular_acceleration: float = 20.0
    stop_time: float = 0.3

    def validate(self) -> "MoveLimits":
        for name, unit in (("linear_speed", "m/s"), ("linear_acceleration", "m/s^2"), ("angular_speed", "rad/s"),
                           ("angular_acceleration", "rad/s^2"), ("stop_time", "s")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0.0 < v <= 1e6):
                raise ConfigError(f"parameter 'goal.{name}' has value {v!r}; valid: a number in (0, 1e6] {unit}")
        return self


def nearest_angle(alpha: float, reference: float) -> float:
    """rad, the angle equal to ``alpha`` modulo 2 pi nearest to ``reference`` (a goal's yaw is
    reached by the shorter turn).

    >>> round(nearest_angle(-3.0, 3.0), 12)  # -3.0 + 2 pi: 0.28 rad on, not 6 rad back
    3.283185307180
    """
    return float(reference + K.wrap_angle(alpha - reference))


def _peaks(D: np.ndarray, V0: np.ndarray, A0: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Peak |(x', y')|, |(x'', y'')|, |alpha'|, |alpha''| of moves of durations T (M,) by offsets D
    (M, 3) from (V0, A0): (M, 4)."""
    T3 = T[:, None, None]
    D3 = D[:, None, :]
    Xd = _DS[None, :, None] * D3 / T3 + V0 * _DB1[None, :, None] + T3 * A0 * _DB2[None, :, None]
    Xdd = _DDS[None, :, None] * D3 / (T3 * T3) + V0 * _DDB1[None, :, None] / T3 + A0 * _DDB2[None, :, None]
    return np.stack([np.hypot(Xd[..., 0], Xd[..., 1]).max(axis=1), np.hypot(Xdd[..., 0], Xdd[..., 1]).max(axis=1),
                     np.abs(Xd[..., 2]).max(axis=1), np.abs(Xdd[..., 2]).max(axis=1)], axis=1)


def _bounds(V0: np.ndarray, A0: np.ndarray, limits: MoveLimits) -> np.ndarray:
    """The four peak bounds: the limits, or the start's own value where it exceeds one (1e-9 slack)."""
    start = np.array([math.hypot(V0[0], V0[1]), math.hypot(A0[0], A0[1]), abs(V0[2]), abs(A0[2])])
    lim = np.array([limits.linear_speed, limits.linear_acceleration, limits.angular_speed,
                    limits.angular_acceleration])
    return np.maximum(lim, start) * (1.0 + 1e-9)


def _shortest(offset, V0: np.ndarray, A0: np.ndarray, limits: MoveLimits, t_max: float) -> float:
    """The shortest duration in [MIN_DURATION, t_max] whose move (offset ``offset(T)``) keeps its peaks
    within bounds: a geometric scan, then bisection to 1e-6 relative; t_max if none does."""
    bound = _bounds(V0, A0, limits)
    grid = MIN_DURATION * 1.05 ** np.arange(int(math.log(t_max / MIN_DURATION) / math.log(1.05)) + 2)
    grid = np.minimum(grid, t_max)
    ok = np.all(_peaks(offset(grid), V0, A0, grid) <= bound, axis=1)
    if not ok.any():
        return float(t_max)
    j = int(np.argmax(ok))
    if j == 0:
        return float(grid[0])
    lo, hi = float(grid[j - 1]), float(grid[j])
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        T = np.array([mid])
        if np.all(_peaks(offset(T), V0, A0, T) <= bound):
            hi = mid
        else:
            lo = mid
    return hi


def move_duration(X0: np.ndarray, V0: np.ndarray, A0: np.ndarray, X1: np.ndarray, limits: MoveLimits) -> float:
    """s, the shortest move from (X0, V0, A0) to rest at X1 within ``limits``; from rest the closed
    form of the quintic's peaks (15/8 d/T, 10/sqrt(3) d/T^2), at least :data:`MIN_DURATION`.

    >>> round(move_duration(np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.4, 0.0, 0.0]), MoveLimits()), 6)
    1.5
    """
    D = np.asarray(X1, dtype=float) - np.asarray(X0, dtype=float)
    V0, A0 = np.asarray(V0, dtype=float), np.asarray(A0, dtype=float)
    if not (np.any(V0) or np.any(A0)):
        d_lin, d_rot = math.hypot(D[0], D[1]), abs(D[2])
        return max(MIN_DURATION, 15.0 / 8.0 * d_lin / limits.linear_speed,
                   math.sqrt(10.0 / math.sqrt(3.0) * d_lin / limits.linear_acceleration),
                   15.0 / 8.0 * d_rot / limits.angular_speed,
                   math.sqrt(10.0 / math.sqrt(3.0) * d_rot / limits.angular_acceleration))
    return _shortest(lambda T: np.broadcast_to(D, (T.size, 3)), V0, A0, limits, 1e3)


def rest_offset(V0: np.ndarray, A0: np.ndarray, T: np.ndarray | float) -> np.ndarray:
    """X(T) - X0 of the stop of duration T (s) from rate V0 and acceleration A0: T (V0 / 2 + A0 T / 12)."""
    T = np.asarray(T, dtype=float)[..., None]
    return T * (np.asarray(V0) / 2.0 + np.asarray(A0) * T / 12.0)


def stop_duration(V0: np.ndarray, A0: np.ndarray, limits: MoveLimits) -> float:
    """s, the shortest stop from (V0, A0) within the acceleration limits, at most ``stop_time``."""
    V0, A0 = np.asarray(V0, dtype=float), np.asarray(A0, dtype=float)
    if not (np.any(V0) or np.any(A0)):
        return MIN_DURATION
    return _shortest(lambda T: rest_offset(V0, A0, T), V0, A0, limits, limits.stop_time)


def goal_path(t_start: float, X0: np.ndarray, V0: np.ndarray, A0: np.ndarray, poses: np.ndarray,
              durations: Sequence[float], holds: Sequence[float], limits: MoveLimits) -> PosePath:
    """The plan of a goal: from (X0, V0, A0) at ``t_start`` (s) through ``poses`` (n, 3) (each alpha
    taken modulo 2 pi nearest to the one before), one move each; ``durations[k]`` (s) > 0 is used
    as given, 0 or missing from the limits; ``holds[k]`` (s) rest at pose k (missing: 0)."""
    P = [np.asarray(X0, dtype=float)]
    for p in np.asarray(poses, dtype=float):
        P.append(np.array([p[0], p[1], nearest_angle(float(p[2]), float(P[-1][2]))]))
    T = []
    for k in range(1, len(P)):
        given = float(durations[k - 1]) if k - 1 < len(durations) else 0.0
        v0, a0 = (V0, A0) if k == 1 else (np.zeros(3), np.zeros(3))
        T.append(given if given > 0.0 else move_duration(P[k - 1], v0, a0, P[k], limits))
    H = [0.0] + [float(holds[k]) if k < len(holds) else 0.0 for k in range(len(P) - 1)]
    return PosePath(P, T, H, start_time=t_start, start_velocity=V0, start_acceleration=A0)


def stop_path(t_start: float, X0: np.ndarray, V0: np.ndarray, A0: np.ndarray, limits: MoveLimits) -> PosePath:
    """The plan of a cancel: from (X0, V0, A0) at ``t_start`` (s) to rest (module docstring), then held."""
    T = stop_duration(V0, A0, limits)
    X1 = np.asarray(X0, dtype=float) + rest_offset(V0, A0, T)
    return PosePath([X0, X1], [T], [0.0, 0.0], start_time=t_start, start_velocity=V0, start_acceleration=A0)


class SliderMove(RedundancyStrategy):
    """The sliders along a path of their own (a :class:`~pkm_planner.trajectory.PosePath` of the three
    slider positions, m): one move from their state to a target (or to rest), then held; locked
    chains 0.  The slider motion of a goal with strategy ``fixed`` or ``none``, and of any plan but
    the gradient flow's when it is stopped.  Not registered: goals build it."""

    def __init__(self, robot: RobotDescription | str, path: PosePath, branches: Sequence[int] | None,
                 sliders: PosePath, name: str = "fixed") -> None:
        super().__init__(robot, path, branches)
        self.sliders = sliders
        self.name = name
        self.zeta = np.where(self.active, sliders.poses[-1], 0.0)  #: m, where the sliders are held at the end
        self._t0 = sliders.start_time

    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        self._t0 = float(t0)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Z, Zd, Zdd = self.sample_many(np.array([t], dtype=float))
        return Z[0], Zd[0], Zdd[0]

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The slider path at ``ts`` (s), kept within the stroke: a move that starts moving towards a
        stroke end it stops at overshoots it by a little (the quintic of its start rate), and rests at
        the end instead (its rates 0 there)."""
        Z, Zd, Zdd = self.sliders.sample(ts)
        lim = self.robot.zeta_limits
        a = self.active
        inside = (Z >= lim[:, 0]) & (Z <= lim[:, 1])
        Z = np.clip(Z, lim[:, 0], lim[:, 1])
        return np.where(a, Z, 0.0), np.where(a & inside, Zd, 0.0), np.where(a & inside, Zdd, 0.0)


class TimeShifted(RedundancyStrategy):
    """Another strategy ``shift`` s later: a plan computed for a start that came later (an optimised
    profile that was ready only then, while the platform rested)."""

    def __init__(self, inner: RedundancyStrategy, path: PosePath, shift: float) -> None:
        super().__init__(inner.robot, path, inner.branches)
        self.inner = inner
        self.shift = float(shift)
        self.name = inner.name
        self._t0 = inner.path.start_time + self.shift

    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        self._t0 = float(t0)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.inner.sample(t - self.shift)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.inner.sample_many(np.asarray(ts, dtype=float) - self.shift)


def _check_times(path: PosePath, t_from: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (s) of a plan from ``t_from`` to its last move's end, about every
    :data:`CHECK_DT` s, 25 to :data:`MAX_CHECKS` per move, and the index of the path pose each move goes to."""
    ts, to = [np.array([t_from])], [np.array([1])]
    t = path.start_time + float(path.holds[0])
    for k, T in enumerate(path.durations):
        n = min(MAX_CHECKS, max(25, int(math.ceil(float(T) / CHECK_DT))))  # (a slow move: the same poses, spread)
        s = t + np.linspace(0.0, float(T), n + 1)[1:]
        keep = s > t_from
        ts.append(s[keep])
        to.append(np.full(int(keep.sum()), k + 1))
        t += float(T) + float(path.holds[k + 1])
    return np.concatenate(ts), np.concatenate(to)


def plan_problem(robot: RobotDescription, branches: Sequence[int], path: PosePath, strategy: RedundancyStrategy,
                 t_from: float, allow_singular: bool = False) -> str | None:
    """Why a plan cannot be followed from ``t_from`` (s) on (None if it can), on one line.

    Sampled along every move (:func:`_check_times`).  With a slider plan known in advance (every
    strategy but the gradient flow) the chains use it: a pose that a chain cannot reach with its
    planned slider position, or a sign change of det A (a type-II singularity crossed, where
    the sliders do not move away from it), is a problem unless ``allow_singular``.  With the
    gradient flow a chain passes if some slider position in its stroke reaches the pose (eq. 4 has
    a root), as :func:`pkm_planner.setpoints.unreachable_reason` checks a configured plan.
    """
    ts, to = _check_times(path, t_from)
    X = path.sample(ts)[0]
    where = [f"t = {t:.4f} s ({t - path.start_time:.4f} s into the goal, on the move to pose {j} of the path)"
             for t, j in ((float(ts[n]), int(to[n])) for n in range(ts.size))]
    if isinstance(strategy, GradientFlow):
        bad = unreachable_chains(robot, X, stroke_samples(robot))
        if bad.any():
            n, i = (int(v) for v in np.argwhere(bad)[0])
            return (f"unreachable: chain {i + 1} cannot reach the pose (x = {X[n, 0]:.4f} m, y = {X[n, 1]:.4f} m, "
                    f"alpha = {X[n, 2]:.4f} rad) at {where[n]} at any slider position in its stroke")
        return None
    Z = strategy.sample_many(ts)[0]
    ev = K.evaluate_grid(robot, X, Z, branches, check_stroke=False)
    if not ev.reachable.all():
        n = int(np.argmin(ev.reachable))
        i = int(np.argmax(ev.discriminant[n] < 0.0))
        return (f"unreachable: chain {i + 1} cannot reach the pose (x = {X[n, 0]:.4f} m, y = {X[n, 1]:.4f} m, "
                f"alpha = {X[n, 2]:.4f} rad) at {where[n]} with its slider at zeta_{i + 1} = {Z[n, i]:.4f} m")
    det = ev.det_A_normalized
    flip = np.flatnonzero((np.sign(det[1:]) != np.sign(det[:-1])) | (det[1:] == 0.0))
    if flip.size and not allow_singular:
        n = int(flip[0])
        f = det[n] / (det[n] - det[n + 1]) if det[n] != det[n + 1] else 0.0
        t = float(ts[n] + f * (ts[n + 1] - ts[n]))
        near = n if abs(det[n]) <= abs(det[n + 1]) else n + 1
        return (f"the plan crosses a type-II singularity at t = {t:.4f} s ({t - path.start_time:.4f} s into the "
                f"goal, on the move to pose {int(to[n + 1])} of the path): the type-II margin |det A|/(l3^3 h) falls "
                f"to 0 there ({abs(det[near]):.4f} at the nearest sample, t = {float(ts[near]):.4f} s) with the "
                f"sliders at zeta = {np.round(Z[near], 4).tolist()} m, which do not move away from it; set "
                "allow_singular to follow it anyway")
    return None

