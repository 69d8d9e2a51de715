"""Pick-and-place paths of the end effector: straight lines in (x, y, alpha) with a
rest-to-rest quintic time law (paper section 4: "accelerations and velocities in
these limiting positions are null").

A :class:`PosePath` is a sequence of poses ``X_k = [x, y, alpha]`` (m, m, rad), the
duration of each move between consecutive poses (s) and an optional hold (dwell)
at each pose (s).  Evaluated on time ``t`` (s) it returns ``(X, Xd, Xdd)``, each a
``(3,)`` array in m, m/s, m/s^2 for x, y and rad, rad/s, rad/s^2 for alpha.
Before ``start_time`` the path holds its first pose; after its last hold it holds
its last pose.

The move between two poses is ``X(t) = X_a + s(tau) (X_b - X_a)`` with
``tau = (t - t_a) / T`` and ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``: the unique
quintic with ``s(0) = 0, s(1) = 1`` and zero first and second derivatives at both
ends.  alpha is interpolated as given (no wrapping): a path from 170 deg to
-170 deg turns through 340 deg, as written.

A path may start moving (a move planned at run time from a platform in motion): with
``start_velocity`` V0 and ``start_acceleration`` A0 the first move is the quintic with the
initial conditions ``X(0) = X_a, X'(0) = V0, X''(0) = A0`` that rests at ``X_b``:
``X = X_a + s(tau) (X_b - X_a) + T V0 b1(tau) + T^2 A0 b2(tau)`` with the Hermite basis
``b1 = tau - 6 tau^3 + 8 tau^4 - 3 tau^5`` and ``b2 = (tau^2 - 3 tau^3 + 3 tau^4 - tau^5) / 2``
(:func:`start_basis`: b1'(0) = 1, b2''(0) = 1, every other end value 0), per coordinate;
the deviation from the straight line decays over the move.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from pkm_sim.errors import ConfigError
from pkm_sim.robot import PAPER_END, PAPER_START  # the paper's path ends (m, m, rad), defined with the robots

__all__ = ["quintic", "start_basis", "finite_times", "PosePath", "PickAndPlace", "paper_path", "PAPER_START", "PAPER_END"]

#: Duration of the paper's move (s) and the end of the simulation (s).
PAPER_MOVE_TIME = 0.3
PAPER_END_TIME = 1.2


def finite_times(ts: Sequence[float] | np.ndarray) -> np.ndarray:
    """``ts`` (s) as a flat float array, else a one-line ValueError naming the parameter ``ts``."""
    tv = np.asarray(ts, dtype=float).ravel()
    if not np.all(np.isfinite(tv)):
        raise ValueError(f"parameter 'ts' has value {tv.tolist()!r}; valid: finite times (s)")
    return tv


def quintic(tau: float | np.ndarray) -> tuple[Any, Any, Any]:
    """Rest-to-rest quintic time law and its derivatives with respect to tau.

    ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``s' = 30 tau^2 (1 - tau)^2``,
    ``s'' = 60 tau (1 - tau) (1 - 2 tau)``; tau is clipped to [0, 1] (unit-free).

    Example: half way, s = 1/8 (10 - 15/2 + 6/4) = 1/2, s' = 30/16 = 1.875, s'' = 0:

    >>> [float(v) for v in quintic(0.5)]
    [0.5, 1.875, 0.0]
    """
    t = np.clip(tau, 0.0, 1.0)
    s = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    ds = 30.0 * t * t * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return s, ds, dds


def start_basis(tau: float | np.ndarray) -> tuple[Any, ...]:
    """The quintic Hermite basis of a move's initial rate and acceleration, and their tau-derivatives:
    ``(b1, b1', b1'', b2, b2', b2'')`` with b1(0) = b1''(0) = 0, b1'(0) = 1, b2(0) = b2'(0) = 0,
    b2''(0) = 1, and value, first and second derivative 0 at tau = 1 (tau clipped to [0, 1]).

    >>> [round(float(v), 12) for v in start_basis(1.0)]
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    >>> [round(float(v), 12) + 0.0 for v in start_basis(0.0)]
    [0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    """
    t = np.clip(tau, 0.0, 1.0)
    t2 = t * t
    b1 = t * (1.0 + t2 * (-6.0 + t * (8.0 - 3.0 * t)))
    db1 = 1.0 + t2 * (-18.0 + t * (32.0 - 15.0 * t))
    ddb1 = t * (-36.0 + t * (96.0 - 60.0 * t))
    b2 = 0.5 * t2 * (1.0 + t * (-3.0 + t * (3.0 - t)))
    db2 = t * (1.0 + t * (-4.5 + t * (6.0 - 2.5 * t)))
    ddb2 = 1.0 + t * (-9.0 + t * (18.0 - 10.0 * t))
    return b1, db1, ddb1, b2, db2, ddb2


def _finite(name: str, value: Any, valid: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ConfigError(f"parameter {name!r} has value {value!r}; valid: {valid}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"parameter {name!r} has value {value!r}; valid: {valid}")
    return v


@dataclass(frozen=True)
class _Move:
    t0: float  # s, start of the move
    T: float  # s, duration
    xa: np.ndarray  # (3,) start pose
    dx: np.ndarray  # (3,) end - start
    v0: np.ndarray | None = None  # (3,) rate at the start (a path that starts moving), else None
    a0: np.ndarray | None = None  # (3,) acceleration at the start

    def start_terms(self, tau: Any) -> tuple[Any, Any, Any]:
        """The terms of the initial rate and acceleration (:func:`start_basis`) in X, X', X''
        (shapes tau.shape + (3,)); zeros for a move that starts at rest."""
        b1, db1, ddb1, b2, db2, ddb2 = (np.asarray(b)[..., None] for b in start_basis(tau))
        T, v, a = self.T, self.v0, self.a0
        return T * v * b1 + T * T * a * b2, v * db1 + T * a * db2, v * ddb1 / T + a * ddb2


class PosePath:
    """A sequence of poses joined by straight rest-to-rest quintic moves.

    Parameters
    ----------
    poses:
        ``(n, 3)`` poses ``[x, y, alpha]`` (m, m, rad), n >= 1.
    durations:
        ``(n - 1,)`` duration of each move (s), each > 0.
    holds:
        ``(n,)`` time spent at rest at pose k before the next move starts (s), each >= 0;
        ``holds[-1]`` is the final hold.  Default: all 0.
    start_time:
        time at which the first hold starts (s).
    start_velocity, start_acceleration:
        ``(3,)`` rate (m/s, m/s, rad/s) and acceleration (m/s^2, m/s^2, rad/s^2) at the start of
        the first move (default 0: at rest); nonzero ones need a first move and ``holds[0] = 0``.
    """

    def __init__(
        self,
        poses: Sequence[Sequence[float]] | np.ndarray,
        durations: Sequence[float] | np.ndarray,
        holds: Sequence[float] | np.ndarray | None = None,
        start_time: float = 0.0,
        start_velocity: Sequence[float] | np.ndarray | None = None,
        start_acceleration: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        try:
            P = np.array(poses, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter 'poses' has value {poses!r}; valid: a list of [x, y, alpha] (m, m, rad)") from exc
        if P.ndim == 1 and P.size % 3 == 0 and P.size > 0:
            P = P.reshape(-1, 3)  # flat ROS double array [x0 y0 a0 x1 y1 a1 ...]
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1:
            raise ConfigError(
                f"parameter 'poses' has shape {P.shape}; valid: (n, 3) poses [x, y, alpha] (m, m, rad) "
                "with n >= 1, or a flat list of 3 n numbers"
            )
        if not np.all(np.isfinite(P)):
            raise ConfigError(f"parameter 'poses' has value {P.tolist()}; valid: finite numbers (m, m, rad)")
        n = P.shape[0]
        D = np.atleast_1d(np.asarray(durations, dtype=float))
        if D.shape != (n - 1,):
            raise ConfigError(
                f"parameter 'durations' has {D.size} entries {D.tolist()}; valid: one duration (s) per move, "
                f"{n - 1} for {n} poses"
            )
        for k, d in enumerate(D):
            if not math.isfinite(d) or d <= 0.0:
                raise ConfigError(f"parameter 'durations[{k}]' has value {float(d)!r}; valid: a finite duration > 0 s")
        H = np.zeros(n) if holds is None else np.atleast_1d(np.array(holds, dtype=float))
        if H.shape != (n,):
            raise ConfigError(
                f"parameter 'holds' has {H.size} entries {H.tolist()}; valid: one hold time (s) per pose, {n} for {n} poses"
            )
        for k, hk in enumerate(H):
            if not math.isfinite(hk) or hk < 0.0:
                raise ConfigError(f"parameter 'holds[{k}]' has value {float(hk)!r}; valid: a finite time >= 0 s")
        t0 = _finite("start_time", start_time, "a finite time (s)")
        rates = []
        for name, r in (("start_velocity", start_velocity), ("start_acceleration", start_acceleration)):
            rv = np.zeros(3) if r is None else np.array(r, dtype=float).reshape(-1)
            if rv.shape != (3,) or not np.all(np.isfinite(rv)):
                raise ConfigError(f"parameter {name!r} has value {rv.tolist()}; valid: three finite numbers "
                                  "(rates of x, y, alpha: m, m, rad per s or s^2)")
            rates.append(rv)
        moving = bool(np.any(rates[0] != 0.0) or np.any(rates[1] != 0.0))
        if moving and (n < 2 or H[0] != 0.0):
            raise ConfigError(f"parameter 'holds[0]' has value {float(H[0])!r} with {n} pose(s); valid: a path that "
                              "starts moving (start_velocity or start_acceleration nonzero) has a first move and no "
                              "first hold (0)")
        self.start_velocity, self.start_acceleration = rates
        self.poses = P
        self.durations = D
        self.holds = H
        self.start_time = t0
        moves = []
        t = t0 + H[0]
        for k in range(n - 1):
            start = (rates[0], rates[1]) if moving and k == 0 else (None, None)
            moves.append(_Move(t, D[k], P[k].copy(), P[k + 1] - P[k], *start))
            t += D[k] + H[k + 1]
        self._moves = moves
        self._t_starts = np.array([m.t0 for m in moves])
        #: s, time at which the last hold ends (the path holds its last pose afterwards).
        self.end_time = t

    @property
    def move_start_times(self) -> np.ndarray:
        """s, the time at which each move starts (after the hold at its first pose)."""
        return self._t_starts.copy()

    def compiled_rows(self) -> np.ndarray:
        """The path as the compiled kernels take it (:func:`pkm_sim.compiled.chains.pack_path`): one row
        per move, the first with the rate and acceleration the path starts with."""
        from pkm_sim.compiled.chains import pack_path

        return pack_path(self.poses, self.move_start_times, self.durations, self.start_velocity,
                         self.start_acceleration)

    @property
    def motion_end_time(self) -> float:
        """s, time at which the last move ends (before the final hold)."""
        if not self._moves:
            return self.start_time
        m = self._moves[-1]
        return m.t0 + m.T

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose, velocity and acceleration at time ``t`` (s): three ``(3,)`` arrays."""
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        zero = np.zeros(3)
        if not self._moves:
            return self.poses[0].copy(), zero, zero.copy()
        k = int(np.searchsorted(self._t_starts, t, side="right")) - 1
        if k < 0:
            return self.poses[0].copy(), zero, zero.copy()
        m = self._moves[k]
        tau = (t - m.t0) / m.T
        if tau >= 1.0:
            return self.poses[k + 1].copy(), zero, zero.copy()
        s, ds, dds = quintic(tau)
        X, Xd, Xdd = m.xa + s * m.dx, (ds / m.T) * m.dx, (dds / (m.T * m.T)) * m.dx
        if m.v0 is not None:
            dX, dXd, dXdd = m.start_terms(tau)
            X, Xd, Xdd = X + dX, Xd + dXd, Xdd + dXdd
        return X, Xd, Xdd

    __call__ = evaluate

    def sample(self, ts: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`evaluate`: three ``(N, 3)`` arrays for the times ``ts`` (s), equal
        to it to rounding (numpy squares arrays by a product, scalars by ``pow``: 1 ulp apart)."""
        ts = finite_times(ts)
        n = ts.size
        X = np.tile(self.poses[0], (n, 1))
        Xd = np.zeros((n, 3))
        Xdd = np.zeros((n, 3))
        if not self._moves or n == 0:
            return X, Xd, Xdd
        k = np.searchsorted(self._t_starts, ts, side="right") - 1
        for j, m in enumerate(self._moves):
            sel = np.flatnonzero(k == j)
            if sel.size == 0:
                continue
            tau = (ts[sel] - m.t0) / m.T
            done = tau >= 1.0
            X[sel[done]] = self.poses[j + 1]
            go = sel[~done]
            s, ds, dds = quintic(tau[~done])
            X[go] = m.xa + s[:, None] * m.dx
            Xd[go] = (ds / m.T)[:, None] * m.dx
            Xdd[go] = (dds / (m.T * m.T))[:, None] * m.dx
            if m.v0 is not None:
                dX, dXd, dXdd = m.start_terms(tau[~done])
                X[go] += dX
                Xd[go] += dXd
                Xdd[go] += dXdd
        return X, Xd, Xdd

    # --- parameters ---------------------------------------------------------
    def to_params(self) -> dict[str, Any]:
        """Flat parameters (ROS 2 friendly: double arrays), inverse of :meth:`from_params`."""
        out = {
            "poses": [float(v) for v in self.poses.ravel()],
            "durations": [float(v) for v in self.durations],
            "holds": [float(v) for v in self.holds],
            "start_time": float(self.start_time),
        }
        for name in ("start_velocity", "start_acceleration"):  # only a path that starts moving has them
            if np.any(getattr(self, name) != 0.0):
                out[name] = [float(v) for v in getattr(self, name)]
        return out

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "PosePath":
        """Build from a mapping with keys ``poses`` (flat [x0 y0 a0 x1 ...] or (n, 3); m, rad),
        ``durations`` (s), optional ``holds`` (s), ``start_time`` (s), ``start_velocity`` and
        ``start_acceleration``.  An empty or unset (None: ``[]`` in a ROS parameter file) list of
        durations or holds is empty."""
        valid = {"poses", "durations", "holds", "start_time", "start_velocity", "start_acceleration"}
        unknown = set(params) - valid
        if unknown:
            raise ConfigError(f"path parameters: unknown key(s) {sorted(unknown)}; valid: {sorted(valid)}")
        if "poses" not in params or "durations" not in params:
            raise ConfigError("path parameters: 'poses' and 'durations' are required")
        holds = params.get("holds")
        if holds is not None and len(holds) == 0:
            holds = None
        durations = params["durations"] if params["durations"] is not None else []
        return cls(params["poses"], durations, holds, params.get("start_time", 0.0),
                   params.get("start_velocity"), params.get("start_acceleration"))

    def __repr__(self) -> str:
        return (
            f"PosePath(poses={self.poses.tolist()}, durations={self.durations.tolist()}, "
            f"holds={self.holds.tolist()}, start_time={self.start_time})"
        )


#: Alias: a pick-and-place task is a pose path.
PickAndPlace = PosePath


def paper_path(start_time: float = 0.0) -> PosePath:
    """The pick-and-place path of docs/model.md that reproduces Fig. 3-7.

    (0.150 m, 0.000 m, 25 deg) -> (-0.190 m, 0.020 m, 37 deg) in 0.3 s, straight line
    in (x, y, alpha), quintic rest-to-rest, then held until 1.2 s.
    """
    return PosePath(
        [PAPER_START, PAPER_END],
        [PAPER_MOVE_TIME],
        [0.0, PAPER_END_TIME - PAPER_MOVE_TIME],
        start_time=start_time,
    )
