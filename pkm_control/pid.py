"""A discrete PID with the semantics of ros-controls ``control_toolbox::Pid``, vectorised.

One :class:`VectorPid` holds ``n`` independent PIDs (one per actuator) whose gains are
``(n,)`` numpy arrays, so the 5 kHz loop costs a handful of array operations per step.

Gains and limits (per channel; the units are those of the channel: for a rotary
actuator error in rad and command in N m, for a linear one m and N):

* ``p`` (command/error), ``i`` (command/(error s)), ``d`` (command s/error);
* ``i_clamp_min <= i_clamp_max``: bounds of the integral *term* (command units);
* ``u_clamp_min <= u_clamp_max``: bounds of the command (command units);
* ``antiwindup_strategy`` (per channel): ``"none"``, ``"back_calculation"`` or
  ``"conditional_integration"`` (control_toolbox's names);
* ``error_deadband`` (error units, >= 0): errors smaller in magnitude do not integrate
  (the integral term is held), as control_toolbox's ``error_deadband``; 0 = off;
* ``tracking_time_constant`` T_t (s) of back-calculation; 0 picks control_toolbox's
  default ``sqrt(d / i)`` (or ``p / i`` when d = 0);
* ``derivative_filter_time_constant`` T_f (s): first-order low-pass on the derivative
  signal, 0 = no filter (control_toolbox has none; this is an addition).

Discretisation (explicit period ``dt``, s), one call of :meth:`VectorPid.compute` at step k:

1. ``p_term = p e_k``;
2. derivative signal ``r_k`` = the given error rate (e.g. setpoint velocity minus
   measured velocity), or the backward difference ``(e_k - e_{k-1}) / dt``; on the first
   call after a reset the difference is 0 (control_toolbox starts from e_{-1} = 0, a
   "derivative kick"; we do not);
3. filter (backward Euler of ``T_f y' + y = r``): ``y_k = y_{k-1} + dt / (T_f + dt) (r_k - y_{k-1})``,
   ``y_0 = r_0``; ``d_term = d y_k``;
4. ``u_unsat = p_term + i_term + d_term`` with the integral term accumulated up to step k-1;
   ``u = clip(u_unsat, u_min, u_max)``;
5. integral update (forward Euler, as control_toolbox):
   ``none``: ``i_term += dt i e_k``;
   ``back_calculation``: ``i_term += dt (i e_k + (u - u_unsat) / T_t)`` (when i != 0);
   ``conditional_integration``: ``i_term += dt i e_k`` unless the command is saturated and
   ``e_k u_unsat > 0`` (the error would push further into saturation);
   no update at all where ``|e_k| < error_deadband``;
   then ``i_term = clip(i_term, i_clamp_min, i_clamp_max)`` for every strategy.

The command is held constant over the period (zero-order hold) by the caller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ANTIWINDUP_STRATEGIES", "PidGains", "VectorPid", "validate_gain"]

ANTIWINDUP_STRATEGIES = ("none", "back_calculation", "conditional_integration")

_NONNEG = ("p", "i", "d", "tracking_time_constant", "derivative_filter_time_constant", "error_deadband")
_CLAMPS = (("i_clamp_min", "i_clamp_max"), ("u_clamp_min", "u_clamp_max"))


def validate_gain(name: str, value: Any) -> float:
    """Check one scalar gain or limit; raise ValueError naming it, its value and the valid range."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"parameter {name!r} has value {value!r}; valid: a number")
    v = float(value)
    base = name.rsplit(".", 1)[-1]
    if base in _NONNEG:
        if not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"parameter {name!r} has value {value!r}; valid: a finite number >= 0")
    elif base.endswith("_min"):
        if math.isnan(v) or v == math.inf:
            raise ValueError(f"parameter {name!r} has value {value!r}; valid: a number in [-inf, inf)")
    elif base.endswith("_max"):
        if math.isnan(v) or v == -math.inf:
            raise ValueError(f"parameter {name!r} has value {value!r}; valid: a number in (-inf, inf]")
    elif not math.isfinite(v):
        raise ValueError(f"parameter {name!r} has value {value!r}; valid: a finite number")
    return v


@dataclass
class PidGains:
    """Gains of ``n`` PIDs, each field an ``(n,)`` array (see the module docstring for units)."""

    p: np.ndarray
    i: np.ndarray
    d: np.ndarray
    i_clamp_min: np.ndarray
    i_clamp_max: np.ndarray
    u_clamp_min: np.ndarray
    u_clamp_max: np.ndarray
    tracking_time_constant: np.ndarray
    derivative_filter_time_constant: np.ndarray
    error_deadband: np.ndarray
    #: per channel (a single name: every channel)
    antiwindup_strategy: tuple[str, ...] | str = "none"
    names: tuple[str, ...] = field(default_factory=tuple)

    @classmethod
    def uniform(cls, n: int, antiwindup_strategy: str = "none", **values: float) -> "PidGains":
        """``n`` channels with the same scalar gains (missing ones: 0, clamps: +/- inf)."""
        defaults = dict(
            p=0.0, i=0.0, d=0.0, i_clamp_min=-math.inf, i_clamp_max=math.inf,
            u_clamp_min=-math.inf, u_clamp_max=math.inf,
            tracking_time_constant=0.0, derivative_filter_time_constant=0.0, error_deadband=0.0,
        )
        unknown = set(values) - set(defaults)
        if unknown:
            raise ValueError(f"unknown PID parameter(s) {sorted(unknown)}; valid: {sorted(defaults)}")
        defaults.update(values)
        g = cls(**{k: np.full(n, float(v)) for k, v in defaults.items()}, antiwindup_strategy=antiwindup_strategy)
        g.validate()
        return g

    @property
    def n(self) -> int:
        return int(self.p.shape[0])

    def copy(self) -> "PidGains":
        return PidGains(
            **{k: np.array(getattr(self, k), dtype=float) for k in self.array_fields()},
            antiwindup_strategy=self.strategies(), names=tuple(self.names),
        )

    @staticmethod
    def array_fields() -> tuple[str, ...]:
        return ("p", "i", "d", "i_clamp_min", "i_clamp_max", "u_clamp_min", "u_clamp_max",
                "tracking_time_constant", "derivative_filter_time_constant", "error_deadband")

    def strategies(self) -> tuple[str, ...]:
        """The anti-windup strategy of each channel."""
        a = self.antiwindup_strategy
        return (a,) * self.n if isinstance(a, str) else tuple(a)

    def validate(self) -> None:
        """Raise ValueError naming the first invalid parameter (channel, value, valid range)."""
        n = self.n
        strategies = self.strategies()
        if len(strategies) != n:
            raise ValueError(f"parameter 'antiwindup_strategy' has {len(strategies)} entries; valid: {n}, one per channel")
        for j, a in enumerate(strategies):
            if a not in ANTIWINDUP_STRATEGIES:
                raise ValueError(f"parameter '{self._label(j)}.antiwindup_strategy' has value {a!r}; "
                                 f"valid: one of {list(ANTIWINDUP_STRATEGIES)}")
        self.antiwindup_strategy = strategies
        for k in self.array_fields():
            a = np.asarray(getattr(self, k), dtype=float)
            if a.shape != (n,):
                raise ValueError(f"parameter {k!r} has shape {a.shape}; valid: ({n},), one value per channel")
            setattr(self, k, a)
            for j, v in enumerate(a):
                validate_gain(f"{self._label(j)}.{k}", float(v))
        for lo, hi in _CLAMPS:
            a, b = getattr(self, lo), getattr(self, hi)
            for j in range(n):
                if a[j] > b[j]:
                    raise ValueError(
                        f"parameters {self._label(j)}.{lo} = {a[j]!r} and {self._label(j)}.{hi} = {b[j]!r}; "
                        f"valid: {lo} <= {hi}"
                    )

    def _label(self, j: int) -> str:
        return self.names[j] if j < len(self.names) else f"channel[{j}]"

    def effective_tracking_time_constant(self) -> np.ndarray:
        """T_t (s) used by back-calculation: the given one, or control_toolbox's default
        sqrt(d / i) (p / i when d = 0) where it is 0; inf where i = 0 (no integral)."""
        tt = self.tracking_time_constant.copy()
        zero = tt == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            default = np.where(self.d > 0.0, np.sqrt(self.d / self.i), self.p / self.i)
        tt[zero] = default[zero]
        tt[~np.isfinite(tt) | (tt <= 0.0)] = math.inf
        return tt


class VectorPid:
    """``n`` discrete PIDs with period ``dt`` (s); see the module docstring for the equations.

    New gains given to :meth:`set_gains` are validated at once and take effect at the
    next :meth:`compute` (as control_toolbox's realtime box).
    """

    def __init__(self, gains: PidGains, dt: float) -> None:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"parameter 'dt' has value {dt!r}; valid: a finite period > 0 s")
        gains.validate()
        self.dt = float(dt)
        self.n = gains.n
        self._pending: PidGains | None = None
        self._apply(gains.copy())
        self.reset()

    # --- gains --------------------------------------------------------------
    def _apply(self, g: PidGains) -> None:
        self.gains = g
        self._tt_inv = 1.0 / g.effective_tracking_time_constant()
        self._filter_a = self.dt / (g.derivative_filter_time_constant + self.dt)
        codes = np.array([ANTIWINDUP_STRATEGIES.index(a) for a in g.strategies()])
        #: one strategy for every channel: its code (the common case, one branch); else None and masks
        self._aw = int(codes[0]) if np.all(codes == codes[0]) else None
        self._aw_bc = codes == 1
        self._aw_ci = codes == 2
        self._deadband = g.error_deadband if np.any(g.error_deadband > 0.0) else None

    @property
    def tracking_inverse(self) -> np.ndarray:
        """1/T_t (1/s) per channel as back-calculation uses it (0 where there is no integral)."""
        return self._tt_inv.copy()

    @property
    def filter_factor(self) -> np.ndarray:
        """dt / (T_f + dt) per channel: the step of the derivative filter (1: no filter)."""
        return np.broadcast_to(self._filter_a, (self.n,)).copy()

    def set_gains(self, gains: PidGains) -> None:
        """Validate ``gains`` now (ValueError if invalid); apply them at the next step."""
        g = gains.copy()
        g.validate()
        if g.n != self.n:
            raise ValueError(f"gains have {g.n} channels; valid: {self.n}")
        self._pending = g

    # --- state --------------------------------------------------------------
    def reset(self, keep_integral: bool = False) -> None:
        """Zero the state (integral term, previous error, derivative filter)."""
        if not keep_integral:
            self.i_term = np.zeros(self.n)
        self._e_prev = np.zeros(self.n)
        self._y = np.zeros(self.n)
        self._first = True
        self.p_term = np.zeros(self.n)
        self.d_term = np.zeros(self.n)
        self.i_term_used = np.zeros(self.n)
        self.u_unsat = np.zeros(self.n)
        self.u = np.zeros(self.n)
        self.saturated = np.zeros(self.n, dtype=bool)

    @property
    def previous_error(self) -> np.ndarray:
        """The error of the last :meth:`compute` (zeros after :meth:`reset`), from which a caller
        forms its own ``error_delta`` (e.g. with wrapped angles). Read-only: do not modify."""
        return self._e_prev

    def compute(
        self,
        error: np.ndarray,
        error_dot: np.ndarray | None = None,
        u_min: np.ndarray | None = None,
        u_max: np.ndarray | None = None,
        error_delta: np.ndarray | None = None,
    ) -> np.ndarray:
        """Command for this step (``(n,)``).

        error: setpoint minus measured, ``(n,)``.  error_dot: its rate (units/s) or None for
        the backward difference.  u_min/u_max: optional extra command bounds for this step,
        intersected with the u clamps (used to keep PID + feed-forward inside the actuator
        limits, with anti-windup aware of it).  error_delta: optional ``e_k - e_{k-1}`` to use
        in the backward difference instead of the plain difference (e.g. wrapped for angles).

        Example: p = 10, i = 100 /s, dt = 0.01 s.  The first command is p e (the integral
        term starts at 0); the second adds dt i e = 0.01 * 100 * e:

        >>> pid = VectorPid(PidGains.uniform(2, p=10.0, i=100.0), dt=0.01)
        >>> pid.compute(np.array([0.1, -0.2])).tolist()
        [1.0, -2.0]
        >>> np.round(pid.compute(np.array([0.1, -0.2])), 12).tolist()
        [1.1, -2.2]
        """
        if self._pending is not None:
            self._apply(self._pending)
            self._pending = None
        g = self.gains
        dt = self.dt
        e = np.asarray(error, dtype=float)
        if not math.isfinite(float(e.sum())):
            raise ValueError(f"parameter 'error' has value {e.tolist()}; valid: finite numbers")
        self.p_term = g.p * e
        if error_dot is not None:
            r = np.asarray(error_dot, dtype=float)
            if not math.isfinite(float(r.sum())):
                raise ValueError(f"parameter 'error_dot' has value {r.tolist()}; valid: finite numbers")
        elif self._first:
            r = np.zeros(self.n)
        else:
            r = ((e - self._e_prev) if error_delta is None else np.asarray(error_delta, dtype=float)) / dt
        if self._first:
            self._y = r.copy()
        else:
            self._y = self._y + self._filter_a * (r - self._y)
        self._first = False
        self._e_prev = e.copy()
        self.d_term = g.d * self._y
        self.i_term_used = self.i_term.copy()
        u_unsat = self.p_term + self.i_term + self.d_term
        lo = g.u_clamp_min if u_min is None else np.maximum(g.u_clamp_min, u_min)
        hi = g.u_clamp_max if u_max is None else np.minimum(g.u_clamp_max, u_max)
        u = np.minimum(np.maximum(u_unsat, lo), hi)
        sat = u != u_unsat
        aw = self._aw
        if aw == 0:
            inc = dt * g.i * e
        elif aw == 1:
            inc = dt * (g.i * e + np.where(g.i != 0.0, (u - u_unsat) * self._tt_inv, 0.0))
        elif aw == 2:
            inc = np.where(sat & (e * u_unsat > 0.0), 0.0, dt * g.i * e)
        else:  # strategies differ between channels (e.g. rotary and linear groups)
            plain = dt * g.i * e
            back = dt * (g.i * e + np.where(g.i != 0.0, (u - u_unsat) * self._tt_inv, 0.0))
            freeze = self._aw_ci & sat & (e * u_unsat > 0.0)
            inc = np.where(self._aw_bc, back, np.where(freeze, 0.0, plain))
        if self._deadband is not None:
            inc = np.where(np.abs(e) < self._deadband, 0.0, inc)
        self.i_term = np.minimum(np.maximum(self.i_term + inc, g.i_clamp_min), g.i_clamp_max)
        self.u_unsat = u_unsat
        self.u = u
        self.saturated = sat
        return u
