"""Redundancy resolution: the slider positions zeta(t) for a planned pose path X(t).

Every strategy gives ``(zeta, zeta_d, zeta_dd)`` (m, m/s, m/s^2; (3,) each, chain order)
for the active sliders; locked sliders stay at 0.  They share one interface::

    s = make_strategy("gradient", robot, path, branches, **params)
    s.reset(t0)                     # or s.reset(t0, zeta0, zeta_d0)
    zeta, zeta_d, zeta_dd = s.sample(t)

and are deterministic: identical inputs give identical outputs (bit for bit).
Strategies are registered by name (:data:`STRATEGIES`, :func:`register_strategy`), so
another module can add one (e.g. an offline-optimised profile) without touching this one.

* ``none``: zeta = 0 (the 3RRR, or a redundant robot with its sliders parked mid-stroke);
* ``fixed``: zeta held at given values, checked against the stroke;
* ``gradient``: the gradient flow of paper eq. 22, see :class:`GradientFlow`.

The objective phi (paper section 3) is unit-free (docs/model.md, item 9): see :func:`phi_terms`.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from pkm_sim import kinematics as K
from pkm_sim.errors import ConfigError
from pkm_sim.numerics import det3
from pkm_sim.robot import RobotDescription, load_robot

from .trajectory import PosePath

__all__ = [
    "STRATEGIES", "register_strategy", "make_strategy", "strategy_names",
    "RedundancyStrategy", "NoRedundancy", "FixedZeta", "GradientFlow",
    "ChainEvaluation", "evaluate_chains", "phi_terms", "PhiParams", "check_zeta",
]


#: name -> strategy class
STRATEGIES: dict[str, type["RedundancyStrategy"]] = {}
#: strategies defined in other modules, imported on first use (name -> module)
PLUGIN_MODULES: dict[str, str] = {"optimized": "pkm_planner.optimized"}


def _load_plugins() -> None:
    import importlib

    for name, module in PLUGIN_MODULES.items():
        if name not in STRATEGIES:
            try:
                importlib.import_module(module)
            except ImportError:  # optional module absent
                pass


def register_strategy(name: str) -> Callable[[type], type]:
    """Class decorator: make a :class:`RedundancyStrategy` subclass available under ``name``."""

    def deco(cls: type) -> type:
        if name in STRATEGIES and STRATEGIES[name] is not cls:
            raise ValueError(f"redundancy strategy {name!r} is already registered ({STRATEGIES[name].__name__})")
        cls.name = name
        STRATEGIES[name] = cls
        return cls

    return deco


def strategy_names() -> list[str]:
    """Registered strategy names (including the plug-in modules of :data:`PLUGIN_MODULES` that import)."""
    _load_plugins()
    return sorted(STRATEGIES)


def make_strategy(
    name: str,
    robot: RobotDescription | str,
    path: PosePath,
    branches: Sequence[int] | None = None,
    **params: Any,
) -> "RedundancyStrategy":
    """Build the strategy registered as ``name`` (ConfigError for an unknown name or parameter)."""
    if name not in STRATEGIES:
        _load_plugins()
    if name not in STRATEGIES:
        raise ConfigError(f"parameter 'strategy' has value {name!r}; valid: one of {strategy_names()}")
    return STRATEGIES[name](robot, path, branches, **params)


def _branches(robot: RobotDescription, branches: Sequence[int] | None) -> tuple[int, int, int]:
    b = robot.default_branches if branches is None else tuple(branches)
    if len(b) != 3 or not all(v in (1, -1) and not isinstance(v, bool) for v in b):
        raise ConfigError(f"parameter 'branches' has value {branches!r}; valid: three signs, each +1 or -1")
    return tuple(int(v) for v in b)  # type: ignore[return-value]


class RedundancyStrategy(ABC):
    """Base class: ``reset(t0, zeta0=None, zeta_d0=None)`` then ``sample(t)`` for t >= t0."""

    name = "?"

    def __init__(self, robot: RobotDescription | str, path: PosePath, branches: Sequence[int] | None = None) -> None:
        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        self.path = path
        self.branches = _branches(self.robot, branches)
        self.active = np.asarray(self.robot.prismatic_active, dtype=bool)
        self.limits = self.robot.zeta_limits  # (3, 2) m

    @abstractmethod
    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        """Start (or restart) at time t0 (s)."""

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(zeta, zeta_d, zeta_dd) at time t (s): (3,) each, m, m/s, m/s^2."""

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at the non-decreasing times ``ts`` (s): three (N, 3) arrays.  This default
        calls :meth:`sample` in order (a strategy that integrates forward needs it); strategies
        with a closed form override it with one vectorised evaluation."""
        n = len(ts)
        Z, Zd, Zdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for j, t in enumerate(np.asarray(ts, dtype=float).tolist()):
            Z[j], Zd[j], Zdd[j] = self.sample(t)
        return Z, Zd, Zdd

    def initial_zeta(self) -> np.ndarray:
        """m, zeta at the reset time (the simulator should start there)."""
        return self.sample(self._t0)[0]

    def continue_on(self, path: PosePath, t: float) -> None:
        """Go on along a new pose path from time ``t`` (s) on: samples up to ``t`` stay as they
        were, later ones follow ``path`` (a move planned at run time; see :mod:`pkm_planner.goals`).
        This default switches the path: right for a strategy whose zeta(t) does not depend on it."""
        self.path = path

    def params(self) -> dict[str, Any]:
        """The parameters that rebuild this strategy (for logs and bags)."""
        return {}


def check_zeta(robot: RobotDescription, name: str, zeta: Sequence[float]) -> np.ndarray:
    """``zeta`` (m) as a (3,) array within the stroke of the active chains, the entries of locked
    chains set to 0; else a one-line ConfigError naming the parameter ``name``, the value and
    the valid range (the check of every strategy's slider-position parameters)."""
    try:
        z = np.array(zeta, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise ConfigError(f"parameter {name!r} has value {zeta!r}; valid: three slider positions (m)") from None
    lim = robot.zeta_limits
    for i in range(3):
        if not robot.prismatic_active[i]:
            z[i] = 0.0
            continue
        if not (math.isfinite(z[i]) and lim[i, 0] <= z[i] <= lim[i, 1]):
            raise ConfigError(
                f"parameter '{name}[{i}]' (zeta_{i + 1}) has value {float(z[i])!r} m; valid: "
                f"[{float(lim[i, 0])!r}, {float(lim[i, 1])!r}] m (stroke {robot.stroke!r} m centred on 0)"
            )
    return z


@register_strategy("fixed")
class FixedZeta(RedundancyStrategy):
    """zeta held at ``zeta`` (m, (3,)); entries of locked chains are ignored (they stay 0)."""

    def __init__(self, robot, path, branches=None, zeta: Sequence[float] = (0.0, 0.0, 0.0), **params: Any) -> None:
        if params:
            raise ConfigError(f"strategy 'fixed': unknown parameter(s) {sorted(params)}; valid: ['zeta']")
        super().__init__(robot, path, branches)
        self.zeta = check_zeta(self.robot, "zeta", zeta)
        self._t0 = 0.0

    def reset(self, t0: float = 0.0, zeta0=None, zeta_d0=None) -> None:
        self._t0 = float(t0)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.zeta.copy(), np.zeros(3), np.zeros(3)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(ts)
        return np.tile(self.zeta, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))

    def params(self) -> dict[str, Any]:
        return {"zeta": self.zeta.tolist()}


@register_strategy("none")
class NoRedundancy(FixedZeta):
    """zeta = 0 for every chain (the 3RRR; redundant sliders parked mid-stroke)."""

    def __init__(self, robot, path, branches=None, **params: Any) -> None:
        if params:
            raise ConfigError(f"strategy 'none': unknown parameter(s) {sorted(params)}; it takes none")
        super().__init__(robot, path, branches)

    def params(self) -> dict[str, Any]:
        return {}


# =========================================================================== phi
@dataclass(frozen=True)
class ChainEvaluation:
    """Kinematics of the three chains at one pose and N slider vectors (arrays (N, 3) or (N,)).

    ``cos_q`` = cos(beta_i - theta_i) = (|A_i C_i|^2 - l2^2 - l3^2) / (2 l2 l3), defined for every
    zeta (|cos_q| > 1 means unreachable); ``sin2`` = 1 - cos_q^2 = sin^2(beta_i - theta_i) where
    reachable, negative beyond the reach limit (smooth through it).  theta, beta (rad) and
    det_n = det(A) / (l3^3 h) are NaN where a chain is unreachable.  The *_dzeta fields are the
    partial derivatives with respect to zeta_i of the own chain (1/m), the pose held fixed.
    """

    reachable: np.ndarray  # (N,) bool, all chains
    cos_q: np.ndarray
    sin2: np.ndarray
    theta: np.ndarray
    beta: np.ndarray
    det_n: np.ndarray  # (N,)
    dsin2_dzeta: np.ndarray
    ddet_dzeta: np.ndarray  # (N, 3), NaN where unreachable


def evaluate_chains(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray,
                    branches: Sequence[int]) -> ChainEvaluation:
    """IK (eq. 2-5), det of the normalised A (eq. 7) and their zeta-derivatives, vectorised, no exceptions.

    pose (3,) (m, m, rad); zeta (N, 3) m (not checked against the stroke).

    With the pose fixed, chain i is a two-link loop from A_i(zeta_i) to the fixed C_i;
    differentiating B_i + l3 e(beta_i) = C_i along e(theta_i) gives
    d beta_i / d zeta_i = cos(gamma_i - theta_i) / (l3 sin(beta_i - theta_i)) (:func:`~pkm_sim.kinematics.beta_rate_by_zeta`),
    and
    d det_n / d beta_i is det_n with row i replaced by its beta-derivative
    [-sin beta_i, cos beta_i, sin(beta_i - gamma_i - alpha)].
    """
    Z = np.atleast_2d(np.asarray(zeta, dtype=float))
    al = float(pose[2])
    r = K.rho(robot, np.asarray(pose, dtype=float), Z, check_stroke=False)  # (N, 3, 2), eq. 2
    cos_q, sin2, dsin2 = K.elbow_cosine(robot, r)
    e1, e2, e3 = K.ik_coefficients(robot, r)  # eq. 3
    disc = K.ik_discriminant(e1, e2, e3)
    reach_c = disc >= 0.0
    with np.errstate(invalid="ignore"):
        theta = K.theta_eq4(e1, e2, e3, np.where(reach_c, disc, np.nan), np.asarray(branches, dtype=float))
        beta = K.beta_eq5(robot, r, theta)
    ok = np.all(reach_c, axis=-1)
    # normalised rows of A (eq. 7) and their beta-derivatives, (N, 3, 3) each
    rows_n = K.normalized_A_rows(robot, al, beta)
    rows_m = K.normalized_A_rows_dbeta(robot, al, beta)
    n0, n1, n2 = rows_n[..., 0], rows_n[..., 1], rows_n[..., 2]
    m0, m1, m2 = rows_m[..., 0], rows_m[..., 1], rows_m[..., 2]

    rows = [(n0[:, i], n1[:, i], n2[:, i]) for i in range(3)]
    drows = [(m0[:, i], m1[:, i], m2[:, i]) for i in range(3)]
    det_n = det3(*rows)
    dbeta = K.beta_rate_by_zeta(robot, theta, beta)
    ddet = np.empty_like(Z)
    for i in range(3):
        rr = list(rows)
        rr[i] = drows[i]
        ddet[:, i] = det3(*rr) * dbeta[:, i]
    det_n = np.where(ok, det_n, np.nan)
    ddet[~ok] = np.nan
    return ChainEvaluation(ok, cos_q, sin2, theta, beta, det_n, dsin2, ddet)


MEASURES = ("det", "log_det", "sigma")


@dataclass(frozen=True)
class PhiParams:
    """Parameters of phi (all unit-free); see :func:`phi_terms` for the formula.

    measure: type-II margin m: ``det`` = |det(A)| / (l3^3 h) (default; smooth away from 0),
      ``log_det``: log of the combined margin (a barrier; its gradient grows as it shrinks),
      ``sigma``: smallest singular value of the normalised A (rows / l3, alpha column / h; not
      smooth where singular values cross; gradient by finite differences only).
    leg_reach_threshold s1: below the leg reach measure |sin(beta_i - theta_i)| = s1 the reach factor w_i < 1 (legs near
      stretched/folded, det B = 0, the reach limit of IK).
    margin_target M*: > 0 makes the margin term a one-sided barrier -((M* - M)_+ / M*)^2 that acts
      only while the combined margin M < M* (the sliders do not chase a far maximiser while the
      margin is ample); 0 (default) uses M itself (not with ``log_det``).
    weight_type2 w2: weight of the margin term.
    weight_leg_reach w1: weight of the additive reach penalty, which pulls a chain that is near or
      beyond its reach limit back (also where IK has no solution).
    """

    measure: str = "det"
    margin_target: float = 0.0
    weight_type2: float = 1.0
    weight_leg_reach: float = 1.0
    leg_reach_threshold: float = 0.3

    def validate(self) -> None:
        if self.measure not in MEASURES:
            raise ConfigError(f"parameter 'measure' has value {self.measure!r}; valid: one of {list(MEASURES)}")
        for k, lo, hi in (("margin_target", 0.0, 10.0), ("weight_type2", 0.0, 1e6), ("weight_leg_reach", 0.0, 1e6),
                          ("leg_reach_threshold", 1e-3, 1.0)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(f"parameter {k!r} has value {v!r}; valid: a number in [{lo}, {hi}] (unit-free)")
        if self.measure == "log_det" and self.margin_target > 0.0:
            raise ConfigError("parameter 'margin_target' must be 0 with measure 'log_det' (the log is a barrier already)")


def leg_reach_factor(sin2: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """w(u) = u/u0 (2 - u/u0) for u = sin^2(beta - theta) < u0 = threshold^2, else 1; and dw/du.

    w(0) = 0 at the reach limit, w(u0) = 1 with zero slope (C1); continued linearly-negative below 0.
    """
    u0 = threshold * threshold
    r = sin2 / u0
    w = np.where(r < 1.0, r * (2.0 - r), 1.0)
    dw = np.where(r < 1.0, (2.0 - 2.0 * r) / u0, 0.0)
    return w, dw


def phi_terms(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray, branches: Sequence[int],
              p: PhiParams, active: np.ndarray, gradient: bool = True):
    """phi(zeta) at a fixed pose, its analytic gradient (1/m) and the combined margin, for N slider vectors.

    Combined margin M = m * prod_{active i} w(sin^2(beta_i - theta_i)) (m the type-II margin,
    w of :func:`leg_reach_factor`): equal to m away from the legs' reach limits and going to 0 at a
    leg's reach limit, which also cancels the 1/sin growth of d beta / d zeta there.

    phi = w2 T2(M) - w1 sum_active ((u0 - sin^2_i)_+ / u0)^2 with T2(M) = M (``det``, ``sigma``),
    log M (``log_det``) or -((M* - M)_+ / M*)^2 (margin_target M* > 0).  Where a chain is
    unreachable M is taken as 0 (T2 at its worst, no gradient from it) and the reach penalty
    alone drives zeta back.  Locked chains have zero gradient.
    Returns (phi (N,), grad (N, 3) (zeros for ``sigma``), M (N,), m (N,), ChainEvaluation).
    """
    ev = evaluate_chains(robot, pose, zeta, branches)
    ok = ev.reachable
    if p.measure == "sigma":
        m = np.zeros(ok.shape)
        if np.any(ok):
            m[ok] = K.sigma_min_normalized(K.normalized_A_rows(robot, float(pose[2]), ev.beta[ok]))
        dm = np.zeros_like(ev.ddet_dzeta)
    else:
        det = np.where(ok, ev.det_n, 0.0)
        m = np.abs(det)
        dm = np.where(ok[:, None], np.sign(det)[:, None] * np.nan_to_num(ev.ddet_dzeta), 0.0)
    w, dw = leg_reach_factor(ev.sin2, p.leg_reach_threshold)
    w = np.where(active, w, 1.0)
    dw = np.where(active, dw, 0.0)
    W = np.prod(w, axis=-1)
    M = np.where(ok, m * W, 0.0)
    # d(m W)/dzeta_i = dm_i W + m (W / w_i) dw_i dsin2_i; W / w_i as the product of the other two
    others = np.stack([w[:, 1] * w[:, 2], w[:, 0] * w[:, 2], w[:, 0] * w[:, 1]], axis=-1)
    dM = np.where(ok[:, None], dm * W[:, None] + m[:, None] * others * dw * ev.dsin2_dzeta, 0.0)
    if p.measure == "log_det":
        pos = M > 0.0
        T2 = np.where(pos, np.log(np.where(pos, M, 1.0)), -1e3)
        dT2 = np.where(pos[:, None], dM / np.where(pos, M, 1.0)[:, None], 0.0)
    elif p.margin_target > 0.0:
        short = np.maximum(p.margin_target - M, 0.0) / p.margin_target
        T2 = -short * short
        dT2 = (2.0 * short / p.margin_target)[:, None] * dM
    else:
        T2, dT2 = M, dM
    u0 = p.leg_reach_threshold ** 2
    lack = np.where(active, np.maximum(u0 - ev.sin2, 0.0) / u0, 0.0)
    T1 = -p.weight_leg_reach * np.sum(lack * lack, axis=-1)
    dT1 = p.weight_leg_reach * 2.0 * lack / u0 * ev.dsin2_dzeta
    phi = p.weight_type2 * T2 + T1
    grad = np.where(active, p.weight_type2 * dT2 + dT1, 0.0) if gradient else np.zeros_like(dT1)
    return phi, grad, M, m, ev


class _ScalarPhi:
    """The analytic gradient of :func:`phi_terms` for one slider vector, in plain floats.

    Same formulas as :func:`evaluate_chains` / :func:`phi_terms` (tested equal); the gradient flow
    calls it once per integration step, where numpy's per-call overhead would dominate.
    """

    def __init__(self, robot: RobotDescription, branches: Sequence[int], p: PhiParams, active: np.ndarray) -> None:
        self.chains = K.ScalarChains(robot, branches)  # eq. 2-5 and the rows of A, scalar
        self.l2, self.l3 = robot.l2, robot.l3
        self.p = p
        self.u0 = p.leg_reach_threshold ** 2
        self.active = [bool(v) for v in active]

    def grad(self, pose: Sequence[float], zeta: Sequence[float]) -> list[float]:
        l2, l3, ch = self.l2, self.l3, self.chains
        x, y, al = float(pose[0]), float(pose[1]), float(pose[2])
        p, u0 = self.p, self.u0
        ok = True
        n = []
        dn = []
        dbeta = [0.0, 0.0, 0.0]
        sin2 = [0.0, 0.0, 0.0]
        dsin2 = [0.0, 0.0, 0.0]
        for i in range(3):
            rx, ry = ch.rho(i, x, y, al, zeta[i])
            c = (rx * rx + ry * ry - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
            sin2[i] = 1.0 - c * c
            dsin2[i] = 2.0 * c * (rx * ch.cg[i] + ry * ch.sg[i]) / (l2 * l3)
            disc, th, be = ch.ik(i, rx, ry)
            if disc < 0.0:
                ok = False
                continue
            row, drow = ch.a_row(i, al, be)
            n.append(row)
            dn.append(drow)
            sbt = math.sin(be - th)
            dbeta[i] = math.cos(ch.g[i] - th) / (l3 * sbt) if sbt != 0.0 else 0.0
        grad = [0.0, 0.0, 0.0]
        if ok:
            det = det3(n[0], n[1], n[2])
            sgn = 1.0 if det > 0.0 else (-1.0 if det < 0.0 else 0.0)
            m = abs(det)
            dm = [sgn * det3(dn[0], n[1], n[2]) * dbeta[0], sgn * det3(n[0], dn[1], n[2]) * dbeta[1],
                  sgn * det3(n[0], n[1], dn[2]) * dbeta[2]]
            w = [1.0, 1.0, 1.0]
            dw = [0.0, 0.0, 0.0]
            for i in range(3):
                if self.active[i]:
                    r = sin2[i] / u0
                    if r < 1.0:
                        w[i] = r * (2.0 - r)
                        dw[i] = (2.0 - 2.0 * r) / u0
            W = w[0] * w[1] * w[2]
            others = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
            M = m * W
            dM = [dm[i] * W + m * others[i] * dw[i] * dsin2[i] for i in range(3)]
            if p.measure == "log_det":
                f = 1.0 / M if M > 0.0 else 0.0
            elif p.margin_target > 0.0:
                short = max(p.margin_target - M, 0.0) / p.margin_target
                f = 2.0 * short / p.margin_target
            else:
                f = 1.0
            for i in range(3):
                grad[i] = p.weight_type2 * f * dM[i]
        for i in range(3):
            if not self.active[i]:
                grad[i] = 0.0
                continue
            lack = max(u0 - sin2[i], 0.0) / u0
            grad[i] += p.weight_leg_reach * 2.0 * lack / u0 * dsin2[i]
        return grad


# =========================================================================== gradient flow (eq. 22)
GRADIENT_MODES = ("analytic", "central_difference")


def hermite_quintic(t: float, t0: float, h: float, p0, v0, a0, p1, v1, a1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic on [t0, t0 + h] matching position, velocity and acceleration at both ends;
    returns its value and first two time derivatives at t (C2 interpolation of the flow's grid)."""
    s = (t - t0) / h
    V0, V1 = v0 * h, v1 * h
    A0, A1 = a0 * h * h, a1 * h * h
    dp = p1 - p0
    c3 = 10.0 * dp - 6.0 * V0 - 4.0 * V1 - 1.5 * A0 + 0.5 * A1
    c4 = -15.0 * dp + 8.0 * V0 + 7.0 * V1 + 1.5 * A0 - A1
    c5 = 6.0 * dp - 3.0 * (V0 + V1) - 0.5 * (A0 - A1)
    c2 = 0.5 * A0
    p = p0 + s * (V0 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dps = V0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    ddps = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return p, dps / h, ddps / (h * h)


def _num(name: str, v: Any, lo: float, hi: float, unit: str, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
        raise ConfigError(f"parameter {name!r} has value {v!r}; valid: a finite number in [{lo}, {hi}] {unit}")
    v = float(v)
    if v > hi or v < lo or (lo_open and v == lo):
        br = "(" if lo_open else "["
        raise ConfigError(f"parameter {name!r} has value {v!r}; valid: {br}{lo}, {hi}] {unit}")
    return v


@register_strategy("gradient")
class GradientFlow(RedundancyStrategy):
    """Paper eq. 22: zeta'' = k_phi grad phi(zeta, t) + Gamma(zeta, zeta'), active sliders only.

    phi(zeta, t) (see :func:`phi_terms`, unit-free) is the mean of the fixed-pose phi at the
    planned pose X(t) and, with ``preview_time`` tau > 0 (s), at X(t + tau): the paper lets phi
    depend on t, and looking ahead lets the sliders start moving before the margin drops.
    grad phi is in 1/m, so the gain ``gain`` k_phi is in m^2/s^2.  Gamma (m/s^2) is

    * ``-damping * zeta'`` (damping c, 1/s): convergence to a maximiser;
    * end-of-stroke springs and dampers: within ``stroke_margin`` (m) of either end,
      ``-stroke_stiffness * penetration - stroke_damping * zeta'`` (1/s^2, 1/s);

    ``max_acceleration`` (m/s^2, 0 = none) bounds |zeta''| per slider (so the carriage forces
    stay bounded), with a braking governor that, once the deceleration needed to stop half-way
    into the end zone exceeds half that bound, applies it, so a bounded acceleration cannot carry
    a carriage into the hard stop.  A hard stop (zeta clipped, zeta' = 0) is the last resort;
    :attr:`stroke_hits` counts it, :attr:`governor_steps` the braking steps.

    Defaults (tuned on the paper path, branches +1): ``log_det`` (a barrier: the flow cannot
    cross det A = 0, which the plain ``det`` measure does on the PRRR+2RRR), gain 5 m^2/s^2,
    damping 30 1/s, preview 0.15 s, |zeta''| <= 80 m/s^2.  min |det A|/(l3^3 h) along the path:
    3PRRR 1.23, 2PRRR+RRR 1.24 (fixed zeta = (0.1, -0.05, 0.02) m: 1.06), PRRR+2RRR 0.31 (the
    best attainable on the det < 0 side at the end pose is about 0.36); zeta = 0 crosses 0 at
    t = 0.261 s.  Without the preview and the bound the maximiser jumps across the stroke during
    the fast move (docs/model.md, reference path) and the carriages are driven at several hundred m/s^2.

    Integration: fixed step ``step`` (s) on the grid t0 + k step, velocity Verlet with the
    (linear) damping treated by the trapezoidal rule, one phi-gradient per pose per step; between
    grid points (zeta, zeta', zeta'') come from the quintic Hermite interpolant of the grid values,
    so positions, velocities and accelerations are consistent and the result depends only on the
    parameters, not on when it is sampled.  ``gradient``: ``analytic`` (default) or
    ``central_difference`` (step ``fd_step`` m; required for measure ``sigma``).

    ``initial_zeta`` (m) is the start position (locked chains 0); with ``settle_time`` > 0 (s) the
    flow first runs that long at the frozen start pose X(t0), and starts at rest where it settled.

    The integration runs in the compiled backend (:mod:`pkm_sim.fast_flow`, the same step the study
    loop uses) unless ``integration="python"`` (the readable :meth:`_drive` and :meth:`_advance`
    below, the reference the compiled step is tested against), ``gradient="central_difference"``
    (Python only) or numba cannot be imported (then Python, with one warning per process).
    """

    DEFAULTS: dict[str, Any] = dict(
        measure="log_det", margin_target=0.0, weight_type2=1.0, weight_leg_reach=1.0, leg_reach_threshold=0.3,
        gain=5.0, damping=30.0, stroke_margin=0.015, stroke_stiffness=4.0e4, stroke_damping=400.0,
        max_acceleration=80.0, step=2e-4, gradient="analytic", fd_step=1e-6,
        initial_zeta=(0.0, 0.0, 0.0), settle_time=0.0, preview_time=0.15,
    )

    def __init__(self, robot, path, branches=None, *, integration: str = "compiled", **params: Any) -> None:
        super().__init__(robot, path, branches)
        if integration not in ("compiled", "python"):
            raise ConfigError(f"parameter 'integration' has value {integration!r}; valid: 'compiled' or 'python'")
        unknown = set(params) - set(self.DEFAULTS)
        if unknown:
            raise ConfigError(f"strategy 'gradient': unknown parameter(s) {sorted(unknown)}; valid: {sorted(self.DEFAULTS)}")
        p = {**self.DEFAULTS, **params}
        self.phi_params = PhiParams(p["measure"], p["margin_target"], p["weight_type2"], p["weight_leg_reach"],
                                    p["leg_reach_threshold"])
        self.phi_params.validate()
        self.gain = _num("gain", p["gain"], 0.0, 1e6, "m^2/s^2")
        self.damping = _num("damping", p["damping"], 0.0, 1e5, "1/s")
        half = 0.5 * self.robot.stroke
        self.stroke_margin = _num("stroke_margin", p["stroke_margin"], 0.0, max(half, 0.0), "m")
        self.stroke_stiffness = _num("stroke_stiffness", p["stroke_stiffness"], 0.0, 1e9, "1/s^2")
        self.stroke_damping = _num("stroke_damping", p["stroke_damping"], 0.0, 1e6, "1/s")
        self.max_acceleration = _num("max_acceleration", p["max_acceleration"], 0.0, 1e6, "m/s^2 (0 = no bound)")
        self.step = _num("step", p["step"], 0.0, 0.01, "s", lo_open=True)
        if p["gradient"] not in GRADIENT_MODES:
            raise ConfigError(f"parameter 'gradient' has value {p['gradient']!r}; valid: one of {list(GRADIENT_MODES)}")
        if self.phi_params.measure == "sigma" and p["gradient"] != "central_difference":
            raise ConfigError("parameter 'gradient' must be 'central_difference' with measure 'sigma' (no analytic gradient)")
        self.gradient_mode = p["gradient"]
        self.fd_step = _num("fd_step", p["fd_step"], 0.0, 1e-2, "m", lo_open=True)
        self.initial = check_zeta(self.robot, "initial_zeta", p["initial_zeta"])
        self.settle_time = _num("settle_time", p["settle_time"], 0.0, 100.0, "s")
        self.preview_time = _num("preview_time", p["preview_time"], 0.0, 10.0, "s")
        self._p = p
        self._scalar = _ScalarPhi(self.robot, self.branches, self.phi_params, self.active)
        lim = self.limits
        self._soft_lo = lim[:, 0] + self.stroke_margin
        self._soft_hi = lim[:, 1] - self.stroke_margin
        self._stop_lo = lim[:, 0] + 0.5 * self.stroke_margin
        self._stop_hi = lim[:, 1] - 0.5 * self.stroke_margin
        self._counters = np.zeros(2, dtype=np.int64)  # steps that hit the stroke's end, braking steps
        self._fast = self._compiled_kernels() if integration == "compiled" and self.gradient_mode == "analytic" else None
        self.reset(path.start_time)
        if self._fast is not None:  # the kernels loaded now (numba: from its cache, some ms), not in a period
            self._fast[0].flow_extend(self._fast[1], self._fast[2], self._path_rows, self._Z, self._V, self._A, 0, 0,
                                      self._t0, 0, np.zeros(2, dtype=np.int64))
            e = np.zeros((0, 3))
            self._fast[0].flow_sample_many(self._fast[2], self._Z, self._V, self._A, 0, self._t0, np.zeros(0), e, e, e)

    @property
    def integration(self) -> str:
        """"compiled" (:mod:`pkm_sim.fast_flow`) or "python" (the readable :meth:`_advance`)."""
        return "python" if self._fast is None else "compiled"

    @property
    def stroke_hits(self) -> int:
        """Integration steps since the last reset in which a slider reached the end of its stroke."""
        return int(self._counters[0])

    @property
    def governor_steps(self) -> int:
        """Integration steps since the last reset in which the braking governor acted."""
        return int(self._counters[1])

    def _compiled_kernels(self) -> Any:
        """The compiled flow (:mod:`pkm_sim.fast_flow`) and its packed parameters; None (the Python
        integration, said once) where numba cannot be imported."""
        try:
            from pkm_sim.compiled import flow as fast_flow, layout as fast_layout
        except ImportError as exc:
            from pkm_sim.compiled.fallback import warn_numpy_fallback

            warn_numpy_fallback("gradient_flow", exc)
            return None
        pp = self.phi_params
        lim = self.limits
        f = fast_flow.pack_flow(
            gain=self.gain, damping=self.damping, stroke_stiffness=self.stroke_stiffness,
            stroke_damping=self.stroke_damping, max_acceleration=self.max_acceleration, step=self.step,
            measure=pp.measure, margin_target=pp.margin_target, weight_type2=pp.weight_type2,
            weight_leg_reach=pp.weight_leg_reach, leg_reach_threshold=pp.leg_reach_threshold, preview_time=self.preview_time,
            soft=np.column_stack([self._soft_lo, self._soft_hi]), stop=np.column_stack([self._stop_lo, self._stop_hi]),
            limits=lim, active=self.active, branches=self.branches)
        return fast_flow, fast_layout.pack_params(self.robot), f

    def _packed_path(self) -> np.ndarray:
        """The path as the compiled kernels take it (:func:`pkm_sim.fast_chains.pack_path`)."""
        return self.path.compiled_rows()

    def params(self) -> dict[str, Any]:
        out = dict(self._p)
        out["initial_zeta"] = [float(v) for v in self.initial]
        return out

    # --- the right-hand side of eq. 22 ------------------------------------------------
    def gradient_phi(self, zeta: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """grad phi (1/m), (3,), at a fixed pose (m, m, rad); zeros for locked chains."""
        pp = self.phi_params
        if self.gradient_mode == "analytic":
            return np.array(self._scalar.grad(pose, zeta))
        idx = np.flatnonzero(self.active)
        Z = np.repeat(zeta[None, :], 2 * idx.size, axis=0)
        for j, i in enumerate(idx):
            Z[2 * j, i] += self.fd_step
            Z[2 * j + 1, i] -= self.fd_step
        phi, _, _, _, _ = phi_terms(self.robot, pose, Z, self.branches, pp, self.active, gradient=False)
        g = np.zeros(3)
        g[idx] = (phi[0::2] - phi[1::2]) / (2.0 * self.fd_step)
        return g

    def poses_at(self, t: float) -> list[np.ndarray]:
        """The poses phi(., t) looks at: X(t), and X(t + preview_time) when preview_time > 0."""
        if self.preview_time > 0.0:
            return [self.path.evaluate(t)[0], self.path.evaluate(t + self.preview_time)[0]]
        return [self.path.evaluate(t)[0]]

    def gradient_at(self, zeta: np.ndarray, poses: list[np.ndarray]) -> np.ndarray:
        """grad phi(zeta, t) (1/m): the mean of the fixed-pose gradients over :meth:`poses_at`."""
        g = self.gradient_phi(zeta, poses[0])
        for pose in poses[1:]:
            g = g + self.gradient_phi(zeta, pose)
        return g / len(poses)

    def _drive(self, zeta: np.ndarray, poses: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Velocity-independent acceleration g(zeta, t) (m/s^2) and damping coefficient C(zeta) (1/s),
        so that zeta'' = g - C zeta' (before the acceleration bound)."""
        g = self.gain * self.gradient_at(zeta, poses)
        pen = np.maximum(zeta - self._soft_hi, 0.0) - np.maximum(self._soft_lo - zeta, 0.0)
        g = g - self.stroke_stiffness * pen
        C = self.damping + np.where(pen != 0.0, self.stroke_damping, 0.0)
        g[~self.active] = 0.0
        return g, C

    def _advance(self, z: np.ndarray, v: np.ndarray, a: np.ndarray, poses_next: list[np.ndarray]):
        h = self.step
        zn = z + h * v + 0.5 * h * h * a
        lim = self.limits
        hit = (zn < lim[:, 0]) | (zn > lim[:, 1])
        if np.any(hit & self.active):
            self._counters[0] += 1
        zn = np.clip(zn, lim[:, 0], lim[:, 1])
        g, C = self._drive(zn, poses_next)
        vn = (v + 0.5 * h * (a + g)) / (1.0 + 0.5 * h * C)
        an = g - C * vn
        amax = self.max_acceleration
        if amax > 0.0:
            if np.any(np.abs(an) > amax):
                an = np.clip(an, -amax, amax)
                vn = v + 0.5 * h * (a + an)
            # braking governor: the deceleration that stops the carriage at the stop point
            # (half-way into the end zone) ahead; engaged once it exceeds amax / 2, so a bounded
            # acceleration cannot carry the carriage into the hard stop
            d = np.where(vn > 0.0, self._stop_hi - zn, zn - self._stop_lo)
            need = np.minimum(vn * vn / (2.0 * np.maximum(d, 1e-9)), np.abs(vn) / h)
            brake = self.active & (need > 0.5 * amax) & (np.sign(vn) * an > -need)
            if np.any(brake):
                an = np.where(brake, -np.sign(vn) * need, an)
                vn = v + 0.5 * h * (a + an)
                self._counters[1] += 1
        vn[hit] = 0.0
        zn[~self.active] = 0.0
        vn[~self.active] = 0.0
        an[~self.active] = 0.0
        return zn, vn, an

    # --- interface ---------------------------------------------------------------------
    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        """Start at t0 (s) from zeta0 (m; default ``initial_zeta``) and zeta_d0 (m/s; default 0)."""
        self._t0 = _num("t0", t0, -1e9, 1e9, "s")
        z = self.initial.copy() if zeta0 is None else check_zeta(self.robot, "zeta0", zeta0)
        v = np.zeros(3) if zeta_d0 is None else np.array(zeta_d0, dtype=float).reshape(3)
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"parameter 'zeta_d0' has value {v.tolist()}; valid: finite slider rates (m/s)")
        v[~self.active] = 0.0
        self._counters[:] = 0
        settle = int(round(self.settle_time / self.step)) if self.settle_time > 0.0 and zeta0 is None else 0
        key = (self._t0, self.path, self.integration, z.tobytes(), v.tobytes(), settle)
        start = getattr(self, "_start", None)
        if start is not None and start[0] == key:  # the same start again (a planner resets what it built): kept
            z, v, a, counters = (x.copy() for x in start[1:])
            self._counters[:] = counters
        elif self._fast is not None:
            fast_flow, w, f = self._fast
            self._path_rows = self._packed_path()
            a = np.zeros(3)
            fast_flow.flow_start(w, f, self._path_rows, self._t0, z, v, settle, a, self._counters)
        else:
            a = self._start_python(z, v, settle)
        self._start = (key, z.copy(), v.copy(), a.copy(), self._counters.copy())
        cap = 4096
        self._Z = np.empty((cap, 3))
        self._V = np.empty((cap, 3))
        self._A = np.empty((cap, 3))
        self._Z[0], self._V[0], self._A[0] = z, v, a
        self._k0 = 0  # grid index of row 0 of the buffers
        self._n = 1  # rows filled

    def _start_python(self, z: np.ndarray, v: np.ndarray, settle: int) -> np.ndarray:
        """The readable start of :meth:`reset`: ``settle`` steps at the frozen start pose from (z, v),
        then at rest; z and v are updated in place; returns the acceleration at t0."""
        pose0 = [self.path.evaluate(self._t0)[0]] * (2 if self.preview_time > 0.0 else 1)
        if settle > 0:
            g, C = self._drive(z, pose0)
            a = g - C * v
            zz, vv = z, v
            for _ in range(settle):
                zz, vv, a = self._advance(zz, vv, a, pose0)
            z[:] = zz
            v[:] = 0.0
        g, C = self._drive(z, self.poses_at(self._t0))
        a = g - C * v
        if self.max_acceleration > 0.0:
            a = np.clip(a, -self.max_acceleration, self.max_acceleration)
        a[~self.active] = 0.0
        return a

    def _extend_to(self, k: int) -> None:
        """Integrate until grid node k is available."""
        while self._k0 + self._n - 1 < k:
            if self._n == self._Z.shape[0]:
                if self._n >= 200_000:  # keep the last half (20 s at 0.1 ms): memory stays bounded
                    keep = self._n // 2
                    for arr in (self._Z, self._V, self._A):
                        arr[:keep] = arr[self._n - keep:self._n]
                    self._k0 += self._n - keep
                    self._n = keep
                else:
                    for name in ("_Z", "_V", "_A"):
                        old = getattr(self, name)
                        new = np.empty((2 * old.shape[0], 3))
                        new[: self._n] = old[: self._n]
                        setattr(self, name, new)
            j = self._n - 1
            if self._fast is not None:  # as many nodes as fit in the buffers, in one compiled call
                fast_flow, w, f = self._fast
                j1 = min(k - self._k0, self._Z.shape[0] - 1)
                fast_flow.flow_extend(w, f, self._path_rows, self._Z, self._V, self._A, j, j1, self._t0, self._k0,
                                      self._counters)
                self._n = j1 + 1
                continue
            kn = self._k0 + j + 1
            poses = self.poses_at(self._t0 + kn * self.step)
            self._Z[j + 1], self._V[j + 1], self._A[j + 1] = self._advance(self._Z[j], self._V[j], self._A[j], poses)
            self._n += 1

    def continue_on(self, path: PosePath, t: float) -> None:
        """The flow goes on from its state at ``t`` (s): the grid nodes up to the first one at or
        after ``t`` are kept (every sample up to ``t`` is unchanged), the later ones are integrated
        again with phi on ``path``."""
        k = max(0, math.ceil((t - self._t0) / self.step - 1e-9))
        self._extend_to(k)
        self._n = max(1, k - self._k0 + 1)
        self.path = path

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        if t <= self._t0:
            return self._Z[0].copy() if self._k0 == 0 else self._row(self._k0), np.zeros(3), np.zeros(3)
        u = (t - self._t0) / self.step
        k = int(math.floor(u))
        frac = u - k
        if frac < 1e-9:  # on a grid node (up to rounding of t)
            self._extend_to(k)
            return self._row(k)
        if frac > 1.0 - 1e-9:
            self._extend_to(k + 1)
            return self._row(k + 1)
        self._extend_to(k + 1)
        j = k - self._k0
        if j < 0:
            raise ValueError(f"parameter 't' = {t!r} s is older than the kept history (from {self._t0 + self._k0 * self.step} s)")
        return hermite_quintic(t, self._t0 + k * self.step, self.step, self._Z[j], self._V[j], self._A[j],
                               self._Z[j + 1], self._V[j + 1], self._A[j + 1])

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at the non-decreasing times ``ts`` (s): the grid integrated up to the last of
        them, then one compiled evaluation (the Python integration: :meth:`sample` per time)."""
        if self._fast is None:
            return super().sample_many(ts)
        tv = np.ascontiguousarray(ts, dtype=float).reshape(-1)
        n = tv.size
        Z, Zd, Zdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        if n == 0:
            return Z, Zd, Zdd
        if not np.all(np.isfinite(tv)):
            raise ValueError(f"parameter 't' has value {tv.tolist()!r}; valid: finite times (s)")
        if tv[-1] > self._t0:
            u = (float(tv[-1]) - self._t0) / self.step
            k = int(math.floor(u))
            self._extend_to(k if u - k < 1e-9 else k + 1)
        bad = self._fast[0].flow_sample_many(self._fast[2], self._Z, self._V, self._A, self._k0, self._t0, tv, Z, Zd, Zdd)
        if bad >= 0:
            raise ValueError(f"parameter 't' = {float(tv[bad])!r} s is older than the kept history (from "
                             f"{self._t0 + self._k0 * self.step} s)")
        return Z, Zd, Zdd

    def _row(self, k: int):
        j = k - self._k0
        if j < 0:
            raise ValueError(f"time is older than the kept history (from {self._t0 + self._k0 * self.step} s)")
        return self._Z[j].copy(), self._V[j].copy(), self._A[j].copy()

    def grid(self, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The grid values up to t_end (s): times (K,), zeta, zeta_d, zeta_dd (K, 3)."""
        k = int(math.floor((t_end - self._t0) / self.step + 1e-9))
        self._extend_to(k)
        j = k - self._k0 + 1
        ts = self._t0 + (self._k0 + np.arange(j)) * self.step
        return ts, self._Z[:j].copy(), self._V[:j].copy(), self._A[:j].copy()
