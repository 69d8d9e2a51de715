"""Offline optimisation of the whole slider profile zeta(t) for a given pose path (beyond the paper).

The gradient flow of eq. 22 (:class:`pkm_planner.redundancy.GradientFlow`) is local in time:
on the paper's path its maximiser can jump across the stroke during the fast move and drive
the 0.6 kg carriages hard.  This planner knows the whole path in advance and chooses one
smooth profile per active slider that maximises the *minimum* type-II margin along the path,
under bounds on the carriage accelerations and the stroke, away from the legs' reach limits.

Profile (per active chain i, per move k of the path, tau = (t - t_k) / T_k in [0, 1])::

    zeta_i(t) = z_i,k + (z_i,k+1 - z_i,k) s(tau) + sum_m c_i,k,m 64 (tau (1 - tau))^3 P_m(2 tau - 1)

with s the rest-to-rest quintic of the path (``trajectory.quintic``), P_m the Legendre
polynomials (m = 0 .. n_bumps - 1) and z_i,k one knot per pose of the path.  Every term has
zero velocity and acceleration at both ends of each move (s' = s'' = 0; the bumps vanish with
their first two derivatives), so the profile is rest-to-rest and C2; during the holds zeta
stays at the knot.  Locked chains stay at 0.

Optimisation (scipy SLSQP, epigraph form of the max-min)::

    maximise   t - w mean_dense (zeta_dd / a_ref)^2                      (w = ``smoothing``)
    subject to m(X(t_j), zeta(t_j)) >= t                   on the sample grid (``sample_dt``)
               sin^2(beta_i - theta_i) >= s1^2, active i  on the sample grid (leg reach, IK)
               |zeta_i| <= stroke/2 - clearance            on the sample grid
               |zeta_dd_i| <= max_acceleration             on the sample grid (carriage forces)
               |zeta_d_i| <= max_velocity                  (if > 0)

where m = |det(A)| / (l3^3 h) (the project's type-II margin, ``kinematics.type2_margin``).
The margin and sin^2 constraints have analytic gradients: with the pose held, chain i's
beta_i depends on zeta_i only, d beta_i / d zeta_i = cos(gamma_i - theta_i) / (l3 sin(beta_i -
theta_i)), and d det / d beta_i replaces row i by its derivative; the stroke and acceleration
constraints are linear in the coefficients.  ``sin^2 = 1 - cos^2`` with ``cos = (|A_iC_i|^2 -
l2^2 - l3^2) / (2 l2 l3)`` is smooth and defined (negative) beyond the reach limit, so an
unreachable sample is a strongly violated constraint with a gradient that points back, not an
exception; its margin is taken as -1.

Starting points (deterministic, no random numbers): the best constant zeta on a grid of
``n_start`` values per active chain (vectorised over the grid and the samples), the profile
through the per-pose best zeta of that grid, and a greedy sequence of plain quintic moves between
grid knots (each end knot the one whose transition keeps the best minimum margin).  The result is the best feasible one of the
refined starts and the starts themselves, so it is never worse than the best constant zeta of
the grid.  Results are cached in memory per (robot, path, branches, options) and, if a cache
folder is given (default: ``$PKM_CACHE_DIR``, else ``<venv>/cache/redundant_pkm`` when running
in a virtual environment, else none), on disk, keyed also by this file's hash.

A second phase (``relax`` > 0) then minimises mean (zeta_dd / max_acceleration)^2 subject to the
same constraints and a minimum margin of (1 - relax) times the best one: the gentlest profile
that gives up at most that fraction of the margin (2 % by default).

Defaults and why: ``sample_dt`` 5 ms (61 samples on the paper's 0.3 s move; the margin varies
on a 10-50 ms scale), ``dense_dt`` 1 ms, 4 bumps per move and chain, ``max_acceleration``
20 m/s^2 (12 N of inertial force on a 0.6 kg carriage; the quintic of a full-stroke move in
0.3 s needs 16 m/s^2), ``leg_reach_threshold`` 0.2 (legs at least 11.5 deg from stretched or
folded: theta rates stay within 5x of the well-conditioned case; 0.3 costs the 3PRRR a third of
its margin on the paper path, 0.1 lets it reach 2.45 with nearly stretched legs), clearance
0.1 mm.
"""
from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
import sys
import time
import warnings
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy.optimize import minimize

from pkm_sim import kinematics as K
from pkm_sim.errors import ConfigError, UnreachablePoseError
from pkm_sim.robot import RobotDescription, load_robot

from .redundancy import RedundancyStrategy, check_zeta, register_strategy
from .trajectory import PosePath, quintic

__all__ = [
    "OptimizerOptions", "ZetaProfile", "OptimizationResult", "optimize_zeta_profile",
    "OptimizedProfile", "default_cache_dir", "clear_cache",
]

_SOURCE_HASH = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]
#: The results kept in memory (most recently used last): a study worker plans one move after another, so
#: the cache is bounded (a worker of a million-run study would otherwise keep every profile it planned).
_MEMORY_CACHE: "OrderedDict[str, OptimizationResult]" = OrderedDict()
_MEMORY_CACHE_SIZE = 256


# =========================================================================== options
@dataclass(frozen=True)
class OptimizerOptions:
    """Parameters of :func:`optimize_zeta_profile` (SI units; see the module docstring)."""

    sample_dt: float = 0.005  #: s, spacing of the margin / leg reach samples along each move
    dense_dt: float = 0.001  #: s, spacing of the final checks and of the reported metrics
    n_bumps: int = 4  #: bump functions per move and active chain (0: a quintic between optimised knots)
    max_acceleration: float = 20.0  #: m/s^2, bound on |zeta_dd| of every active slider
    max_velocity: float = 0.0  #: m/s, bound on |zeta_d| (0 = none)
    leg_reach_threshold: float = 0.2  #: unit-free, lower bound on |sin(beta_i - theta_i)| of the active chains
    stroke_clearance: float = 1e-4  #: m, kept from each end of the stroke
    smoothing: float = 1e-3  #: unit-free weight of mean (zeta_dd / max_acceleration)^2 in the objective
    relax: float = 0.02  #: unit-free; phase 2 minimises the accelerations keeping (1 - relax) of the best margin (0: skip)
    n_start: int = 7  #: grid values per active chain for the starting points (odd: includes 0)
    maxiter: int = 100  #: SLSQP iterations per start (and for the relax phase)
    ftol: float = 1e-8  #: SLSQP tolerance
    design_wrench: tuple[float, float, float] = (0.0, 0.0, 0.2)  #: N, N, N m the closed loop is to hold (paper: Mz)
    design_stiffness: tuple[float, float] = (113.4, 3360.0)  #: N m/rad, N/m: the P gains (paper Table 3)
    deflected_margin: float = 0.1  #: unit-free floor of the margin of the statically deflected states
    refine_starts: int = 0  #: SLSQP refines this many of the best-scoring starting points (0: all of them)

    def validate(self) -> "OptimizerOptions":
        def num(name: str, lo: float, hi: float, unit: str, lo_open: bool = False) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(float(v)) or v > hi or v < lo or (lo_open and v == lo):
                br = "(" if lo_open else "["
                raise ConfigError(f"parameter {name!r} has value {v!r}; valid: a number in {br}{lo}, {hi}] {unit}")

        def integer(name: str, lo: int, hi: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                raise ConfigError(f"parameter {name!r} has value {v!r}; valid: an integer in [{lo}, {hi}]")

        num("sample_dt", 0.0, 0.1, "s", lo_open=True)
        num("dense_dt", 0.0, 0.1, "s", lo_open=True)
        integer("n_bumps", 0, 12)
        num("max_acceleration", 0.0, 1e4, "m/s^2", lo_open=True)
        num("max_velocity", 0.0, 1e3, "m/s (0 = no bound)")
        num("leg_reach_threshold", 0.0, 0.99, "(unit-free)")
        num("stroke_clearance", 0.0, 0.01, "m")
        num("smoothing", 0.0, 1e3, "(unit-free)")
        num("relax", 0.0, 0.5, "(unit-free fraction of the best minimum margin)")
        integer("n_start", 1, 21)
        integer("maxiter", 1, 10000)
        num("ftol", 0.0, 1e-2, "", lo_open=True)
        num("deflected_margin", 0.0, 10.0, "(unit-free)")
        integer("refine_starts", 0, 10)
        for name, n, unit in (("design_wrench", 3, "N, N, N m"), ("design_stiffness", 2, "N m/rad, N/m")):
            v = getattr(self, name)
            try:
                a = np.asarray(v, dtype=float).reshape(n)
            except (TypeError, ValueError):
                a = np.full(1, np.nan)
            if a.shape != (n,) or not np.all(np.isfinite(a)) or (name == "design_stiffness" and not np.all(a > 0.0)):
                valid = "two stiffnesses > 0" if n == 2 else "three finite numbers [Fx, Fy, Mz]"
                raise ConfigError(f"parameter {name!r} has value {v!r}; valid: {valid} ({unit})")
            object.__setattr__(self, name, tuple(float(x) for x in a))
        return self


# =========================================================================== the profile
def _path_moves(path: PosePath) -> list[tuple[float, float]]:
    """(start time, duration) in s of each move of the path (public attributes only)."""
    out = []
    t = path.start_time + float(path.holds[0])
    for k, d in enumerate(path.durations):
        out.append((t, float(d)))
        t += float(d) + float(path.holds[k + 1])
    return out


@functools.lru_cache(maxsize=8)
def _legendre_columns(n_bumps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Legendre-series coefficients (n_bumps, n_bumps), column m: P_m, dP_m/dx and d^2P_m/dx^2 (legder of
    the unit series; zero rows above the derivative's degree), read-only."""
    C = np.eye(n_bumps)
    D1 = np.zeros((n_bumps, n_bumps))
    D2 = np.zeros((n_bumps, n_bumps))
    for m in range(1, n_bumps):
        D1[:m, m] = npleg.legder(C[:m + 1, m], 1)
        if m >= 2:
            D2[:m - 1, m] = npleg.legder(C[:m + 1, m], 2)
    for a in (C, D1, D2):
        a.setflags(write=False)
    return C, D1, D2


def _bump_basis(tau: np.ndarray, n_bumps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """64 (tau (1 - tau))^3 P_m(2 tau - 1), m < n_bumps, and its first two tau-derivatives, (N, n_bumps).
    The n_bumps polynomials are evaluated together (legval of a coefficient matrix: column by column the
    numbers of the series one at a time)."""
    w = tau * (1.0 - tau)
    wd = 1.0 - 2.0 * tau
    f = (64.0 * w**3)[:, None]
    fd = (192.0 * w**2 * wd)[:, None]
    fdd = (384.0 * w * wd**2 - 384.0 * w**2)[:, None]
    if n_bumps == 0:
        return np.empty((tau.size, 0)), np.empty((tau.size, 0)), np.empty((tau.size, 0))
    x = 2.0 * tau - 1.0
    C, D1, D2 = _legendre_columns(n_bumps)
    P = npleg.legval(x, C).T
    Pd = 2.0 * npleg.legval(x, D1).T
    Pdd = 4.0 * npleg.legval(x, D2).T
    return f * P, fd * P + f * Pd, fdd * P + 2.0 * fd * Pd + f * Pdd


def _design(moves: list[tuple[float, float]], n_poses: int, n_bumps: int, k: np.ndarray, tau: np.ndarray):
    """Rows mapping the per-chain coefficients [knots (n_poses) | bumps (n_moves * n_bumps)] to
    zeta, zeta_d, zeta_dd at (move k, tau) samples: three (N, n_par) arrays (per m, s^-1, s^-2)."""
    n_par = n_poses + len(moves) * n_bumps
    N = tau.size
    Phi = np.zeros((N, n_par))
    Phid = np.zeros_like(Phi)
    Phidd = np.zeros_like(Phi)
    if not moves:
        Phi[:, 0] = 1.0
        return Phi, Phid, Phidd
    T = np.array([m[1] for m in moves])[k]
    s, ds, dds = quintic(tau)
    r = np.arange(N)
    Phi[r, k] = 1.0 - s
    Phi[r, k + 1] += s
    Phid[r, k] = -ds / T
    Phid[r, k + 1] += ds / T
    Phidd[r, k] = -dds / T**2
    Phidd[r, k + 1] += dds / T**2
    if n_bumps:
        B, Bd, Bdd = _bump_basis(tau, n_bumps)
        cols = n_poses + k[:, None] * n_bumps + np.arange(n_bumps)[None, :]
        Phi[r[:, None], cols] = B
        Phid[r[:, None], cols] = Bd / T[:, None]
        Phidd[r[:, None], cols] = Bdd / T[:, None] ** 2
    return Phi, Phid, Phidd


@dataclass(frozen=True)
class ZetaProfile:
    """A rest-to-rest slider profile on a path's time base (see the module docstring).

    ``knots`` (n_poses, 3) m: zeta at each pose of the path (held during its hold);
    ``bumps`` (n_moves, n_bumps, 3) m: bump coefficients per move; locked chains are all 0.
    """

    moves: tuple[tuple[float, float], ...]  #: (start time s, duration s) per move
    knots: np.ndarray
    bumps: np.ndarray

    @property
    def n_bumps(self) -> int:
        return int(self.bumps.shape[1]) if self.bumps.ndim == 3 else 0

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per time: move index k, tau in [0, 1], and the knot to hold outside the moves (-1 inside)."""
        t = np.asarray(t, dtype=float)
        if not self.moves:
            return np.zeros(t.shape, int), np.zeros(t.shape), np.zeros(t.shape, int)
        t0 = np.array([m[0] for m in self.moves])
        T = np.array([m[1] for m in self.moves])
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(self.moves) - 1)
        tau = (t - t0[k]) / T[k]
        hold = np.where(tau <= 0.0, k, np.where(tau >= 1.0, k + 1, -1))
        before = t < t0[0]
        hold = np.where(before, 0, hold)
        return k, np.clip(tau, 0.0, 1.0), hold

    def sample(self, ts: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised: zeta, zeta_d, zeta_dd (N, 3) (m, m/s, m/s^2) at the times ``ts`` (s)."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        if not np.all(np.isfinite(ts)):
            raise ValueError(f"parameter 't' has value {ts.tolist()!r}; valid: finite times (s)")
        n_poses = self.knots.shape[0]
        k, tau, hold = self._locate(ts)
        Phi, Phid, Phidd = _design(list(self.moves), n_poses, self.n_bumps, k, tau)
        coef = np.concatenate([self.knots, self.bumps.reshape(-1, 3)], axis=0)
        Z, Zd, Zdd = Phi @ coef, Phid @ coef, Phidd @ coef
        h = hold >= 0
        Z[h] = self.knots[hold[h]]  # exactly the knot during holds (no rounding of s(0), s(1))
        Zd[h] = 0.0
        Zdd[h] = 0.0
        return Z, Zd, Zdd

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """zeta, zeta_d, zeta_dd (3,) each (m, m/s, m/s^2) at time ``t`` (s)."""
        Z, Zd, Zdd = self.sample([t])
        return Z[0], Zd[0], Zdd[0]


@dataclass(frozen=True)
class OptimizationResult:
    """Result of :func:`optimize_zeta_profile`; metrics on the dense grid unless said otherwise."""

    profile: ZetaProfile
    robot: str
    branches: tuple[int, int, int]
    options: OptimizerOptions
    start_zeta: tuple[float, float, float] | None  #: m, the imposed start, or None (optimised)
    min_margin: float  #: min over the dense grid of |det(A)|/(l3^3 h)
    t_min_margin: float  #: s
    min_margin_samples: float  #: the same on the optimisation's sample grid
    min_leg_reach: float  #: min over the dense grid and the active chains of |sin(beta_i - theta_i)|
    peak_acceleration: float  #: m/s^2, max |zeta_dd| over the active chains (dense grid)
    peak_velocity: float  #: m/s, max |zeta_d|
    feasible: bool  #: every constraint holds (to 1e-6 in its own units) on the dense grid
    start: str  #: which starting point the result came from
    best_constant_zeta: tuple[float, float, float]  #: m, the best constant zeta of the start grid
    best_constant_margin: float  #: its min margin on the sample grid
    message: str  #: SLSQP's message for the chosen start
    n_iterations: int
    wall_time_s: float  #: s, time of the optimisation (0 when loaded from the disk cache)
    from_cache: str = ""  #: "", "memory" or "disk"
    history: dict = field(default_factory=dict)  #: per start: margin before / after, SLSQP status
    min_deflected_margin: float = math.nan  #: min over the dense grid of the deflected states' margin (the design wrench)

    def summary(self) -> dict[str, Any]:
        """JSON-ready metrics."""
        return {
            "robot": self.robot, "min_margin": self.min_margin, "t_min_margin_s": self.t_min_margin,
            "min_margin_samples": self.min_margin_samples, "min_leg_reach": self.min_leg_reach,
            "peak_zeta_acceleration_m_s2": self.peak_acceleration, "peak_zeta_velocity_m_s": self.peak_velocity,
            "feasible": self.feasible, "start": self.start, "best_constant_zeta_m": list(self.best_constant_zeta),
            "best_constant_margin": self.best_constant_margin, "message": self.message,
            "n_iterations": self.n_iterations, "wall_time_s": self.wall_time_s,
            "min_deflected_margin": self.min_deflected_margin,
            "knots_m": self.profile.knots.tolist(), "bumps_m": self.profile.bumps.tolist(),
        }


# =========================================================================== kinematics along the samples
class _Samples:
    """Poses along the path at (move k, tau) samples and the kinematic constraint values: by the compiled
    kernels of :mod:`pkm_sim.fast_profile` where numba imports (:meth:`evaluate_numpy` is the readable
    reference they are tested against), the deflected margins of ``opts.design_wrench`` too."""

    def __init__(self, robot: RobotDescription, path: PosePath, branches, moves, dt: float,
                 opts: OptimizerOptions | None = None) -> None:
        self.robot = robot
        self.branches = branches
        self.opts = opts or OptimizerOptions()
        self._kernels = _profile_kernels(robot, branches, self.opts)
        ks, taus = [], []
        for k, (_t0, T) in enumerate(moves):
            n = max(2, int(math.ceil(T / dt - 1e-9)) + 1)
            ks.append(np.full(n, k))
            taus.append(np.linspace(0.0, 1.0, n))
        if moves:
            self.k = np.concatenate(ks)
            self.tau = np.concatenate(taus)
            t0 = np.array([m[0] for m in moves])
            T = np.array([m[1] for m in moves])
            self.t = t0[self.k] + self.tau * T[self.k]
            self.t[self.tau == 1.0] = (t0 + T)[self.k[self.tau == 1.0]]
        else:
            self.k = np.zeros(1, int)
            self.tau = np.zeros(1)
            self.t = np.array([path.start_time])
        X = path.sample(self.t)[0]
        if moves:  # the end of each move: the next pose exactly (path.evaluate holds it there too)
            end = self.tau == 1.0
            X[end] = path.poses[self.k[end] + 1]
        self.X = X

    def with_poses(self, X: np.ndarray) -> "_Samples":
        """The same evaluation at other poses X (N, 3)."""
        out = _Samples.__new__(_Samples)
        out.robot, out.branches, out.opts, out._kernels = self.robot, self.branches, self.opts, self._kernels
        out.X = np.ascontiguousarray(X, dtype=float)
        return out

    def evaluate(self, Z: np.ndarray, gradient: bool = True):
        """margin (N,), d margin / d zeta (N, 3), sin^2(beta - theta) (N, 3), its zeta-derivative (N, 3), reachable."""
        if self._kernels is None:
            return self.evaluate_numpy(Z, gradient)
        kinematics, _, w, b, _, _ = self._kernels
        n = self.X.shape[0]
        margin, dm, sin2, ds2, ok = np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n, bool)
        kinematics(w, self.X, np.ascontiguousarray(Z, dtype=float), b, bool(gradient), margin, dm, sin2, ds2, ok)
        return margin, (dm if gradient else None), sin2, (ds2 if gradient else None), ok

    def deflected(self, Z: np.ndarray, gradient: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The margins (N, 2) of the statically deflected states under the design wrench and its opposite
        (:func:`pkm_sim.kinematics.deflected_margin`), and their zeta-gradients (N, 2, 3)."""
        n = self.X.shape[0]
        m, dm = np.empty((n, 2)), np.zeros((n, 2, 3))
        if self._kernels is None:
            o = self.opts
            for j in range(n):
                m[j] = K.deflected_margin(self.robot, self.X[j], Z[j], self.branches, o.design_stiffness, o.design_wrench)
            return m, dm  # no gradient without the compiled kernels: SLSQP then meets the floor by the starts alone
        _, deflected, w, b, kinv, wrench = self._kernels
        deflected(w, self.X, np.ascontiguousarray(Z, dtype=float), b, kinv, wrench,
                  np.asarray(self.robot.prismatic_active, dtype=bool), 1e-6, bool(gradient), m, dm)
        return m, dm

    def evaluate_numpy(self, Z: np.ndarray, gradient: bool = True):
        """:meth:`evaluate` by the readable vectorised functions of :mod:`pkm_sim.kinematics`."""
        r = self.robot
        ev = K.evaluate_grid(r, self.X, Z, self.branches, check_stroke=False)
        ok = ev.reachable
        margin = np.where(ok, np.abs(np.nan_to_num(ev.det_A_normalized)), -1.0)
        _, sin2, dsin2 = K.elbow_cosine(r, K.rho(r, self.X, Z, check_stroke=False))
        if not gradient:
            return margin, None, sin2, None, ok
        dm = np.zeros_like(Z)
        if np.any(ok):
            th, be = ev.theta[ok], ev.beta[ok]
            alpha = self.X[ok, 2:3]
            rows = K.normalized_A_rows(r, alpha, be)  # (M, 3, 3), eq. 7
            drows = K.normalized_A_rows_dbeta(r, alpha, be)
            dbeta = np.where(np.abs(np.sin(be - th)) > 1e-9, K.beta_rate_by_zeta(r, th, be), 0.0)
            sign = np.sign(ev.det_A_normalized[ok])
            out = np.empty((th.shape[0], 3))
            for i in range(3):
                Ri = rows.copy()
                Ri[:, i, :] = drows[:, i, :]
                out[:, i] = np.linalg.det(Ri) * dbeta[:, i]
            dm[ok] = sign[:, None] * out
        return margin, dm, sin2, dsin2, ok


def _profile_kernels(robot: RobotDescription, branches, opts: OptimizerOptions) -> tuple | None:
    """(profile_kinematics, profile_deflected, a workspace, the branch signs, the actuators' compliance
    (6,), the design wrench (3,)) of :mod:`pkm_sim.fast_profile`; None where numba cannot be imported."""
    try:
        from pkm_sim.compiled import profile as fast_profile
        from pkm_sim.compiled.layout import pack_params
    except ImportError:
        return None
    k_rot, k_lin = opts.design_stiffness
    kinv = np.r_[np.full(3, 1.0 / k_rot), np.where(robot.prismatic_active, 1.0 / k_lin, 0.0)]
    return (fast_profile.profile_kinematics, fast_profile.profile_deflected, pack_params(robot),
            np.asarray(branches, dtype=float), kinv, np.asarray(opts.design_wrench, dtype=float))


# =========================================================================== the optimiser
def default_cache_dir() -> Path | None:
    """``$PKM_CACHE_DIR`` if set (empty: no disk cache), else ``<sys.prefix>/cache/redundant_pkm`` inside a
    virtual environment, else None.  Never inside the source tree."""
    env = os.environ.get("PKM_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    if sys.prefix != getattr(sys, "base_prefix", sys.prefix):
        return Path(sys.prefix) / "cache" / "redundant_pkm"
    return None


def clear_cache() -> None:
    """Forget the in-memory results (the disk cache is left alone)."""
    _MEMORY_CACHE.clear()


def _cache_key(robot: RobotDescription, path: PosePath, branches, opts: OptimizerOptions, start) -> str:
    rdesc = {}
    for f in fields(robot):
        if f.name in ("description", "source"):
            continue
        v = getattr(robot, f.name)
        rdesc[f.name] = np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
    doc = {"robot": rdesc, "path": path.to_params(), "branches": list(branches), "options": asdict(opts),
           "start": None if start is None else [float(v) for v in start], "source": _SOURCE_HASH}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def optimize_zeta_profile(
    robot: RobotDescription | str,
    path: PosePath,
    *,
    branches: Sequence[int] | None = None,
    options: OptimizerOptions | None = None,
    start_zeta: Sequence[float] | None = None,
    cache_dir: str | os.PathLike | None | bool = True,
) -> OptimizationResult:
    """The slider profile that maximises the minimum type-II margin along ``path`` (see the module doc).

    ``robot``: a description or a bundled name; it needs at least one active slider
    (ConfigError otherwise: the 3RRR has nothing to plan).  ``branches``: IK working mode,
    default the robot's.  ``start_zeta`` (m): impose zeta at the path's first pose (e.g. where
    the robot is); default None, optimised.  ``cache_dir``: True for :func:`default_cache_dir`,
    a folder, or None/False for no disk cache (the in-memory cache is always used).

    Raises :class:`~pkm_sim.errors.UnreachablePoseError` if no profile found keeps every sample
    of the path reachable.  A profile that is reachable but violates another constraint (e.g. the
    leg reach bound on a path that cannot satisfy it) is returned with ``feasible = False`` and a
    RuntimeWarning.
    """
    robot = load_robot(robot)
    if not isinstance(path, PosePath):
        raise ConfigError(f"parameter 'path' has type {type(path).__name__}; valid: a pkm_planner.trajectory.PosePath")
    opts = (options or OptimizerOptions()).validate()
    s = tuple(int(v) for v in (robot.default_branches if branches is None else branches))
    if len(s) != 3 or any(v not in (1, -1) for v in s):
        raise ConfigError(f"parameter 'branches' has value {branches!r}; valid: three signs, each +1 or -1")
    active = np.asarray(robot.prismatic_active, dtype=bool)
    if not active.any():
        raise ConfigError(
            f"strategy 'optimized' is not applicable to robot {robot.name!r}: it has no active slider "
            "(every zeta is locked at 0); use strategy 'none'"
        )
    start = None if start_zeta is None else check_zeta(robot, "start_zeta", start_zeta)
    half = 0.5 * robot.stroke
    if start is not None and np.any(np.abs(start[active]) > half - opts.stroke_clearance + 1e-15):
        raise ConfigError(
            f"parameter 'start_zeta' has value {start.tolist()!r} m; valid: within the stroke minus the clearance, "
            f"|zeta_i| <= {half - opts.stroke_clearance!r} m"
        )
    key = _cache_key(robot, path, s, opts, start)
    if key in _MEMORY_CACHE:
        _MEMORY_CACHE.move_to_end(key)
        res = _MEMORY_CACHE[key]
        return res if res.from_cache == "memory" else _replace(res, from_cache="memory")
    cdir = default_cache_dir() if cache_dir is True else (Path(cache_dir) if cache_dir else None)
    if cdir is not None:
        res = _load(cdir, key, robot, path, s, opts, start)
        if res is not None:
            _MEMORY_CACHE[key] = res
            return res
    res = _optimize(robot, path, s, opts, start)
    _MEMORY_CACHE[key] = res
    while len(_MEMORY_CACHE) > _MEMORY_CACHE_SIZE:
        _MEMORY_CACHE.popitem(last=False)
    if cdir is not None:
        _store(cdir, key, res)
    return res


ROBUST_GRID = 9  #: values per active slider of the robust attempt's grid of constant positions


def _robust_constant(smp: _Samples, s1_eff: np.ndarray, act: np.ndarray, zlim: float, start) -> tuple:
    """(zeta (3,), its deflected margin, its margin): of the constant slider positions on a grid of
    :data:`ROBUST_GRID` values per active slider (within +-zlim; only ``start`` where one is imposed), the
    one that keeps the largest deflected margin over the samples, the legs' reach bound s1_eff (N, 1) kept
    (a position that misses it scores -1 - the miss)."""
    if start is not None:
        combos = np.asarray(start, dtype=float)[act][None, :]
    else:
        vals = zlim * np.linspace(-1.0, 1.0, ROBUST_GRID)
        vals[np.abs(vals) < 1e-15] = 0.0
        combos = np.array(list(itertools.product(vals, repeat=act.size)))
    C, Ns = combos.shape[0], smp.X.shape[0]
    Zc = np.zeros((C, 3))
    Zc[:, act] = combos
    big = smp.with_poses(np.repeat(smp.X, C, axis=0))
    Zt = np.tile(Zc, (Ns, 1))
    mg, _, s2, _, _ = big.evaluate(Zt, gradient=False)
    md = big.deflected(Zt, gradient=False)[0].min(axis=1).reshape(Ns, C)
    viol = np.maximum(s1_eff[:, :, None] - s2[:, act].reshape(Ns, C, act.size), 0.0).sum(axis=-1)
    score = np.where(viol > 0.0, -1.0 - viol, md).min(axis=0)
    j = int(np.argmax(score))
    return Zc[j], float(score[j]), float(mg.reshape(Ns, C)[:, j].min())


def _replace(res: OptimizationResult, **kw) -> OptimizationResult:
    d = {f.name: getattr(res, f.name) for f in fields(res)}
    d.update(kw)
    return OptimizationResult(**d)


def _slsqp(fun, jac, x0: np.ndarray, bounds: list, constraints: list, opts: OptimizerOptions):
    """scipy's SLSQP from ``x0`` (its RuntimeWarnings silenced): (the solution clipped to ``bounds``, the result)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = minimize(fun, x0, jac=jac, method="SLSQP", bounds=bounds, constraints=constraints,
                     options={"maxiter": opts.maxiter, "ftol": opts.ftol})
    return np.clip(r.x, [b[0] for b in bounds], [b[1] for b in bounds]), r


def _optimize(robot: RobotDescription, path: PosePath, s, opts: OptimizerOptions, start) -> OptimizationResult:
    wall0 = time.perf_counter()
    active = np.asarray(robot.prismatic_active, dtype=bool)
    act = np.flatnonzero(active)
    na = act.size
    half = 0.5 * robot.stroke
    zlim = half - opts.stroke_clearance  # m
    moves = _path_moves(path)
    n_poses = path.poses.shape[0]
    nb = opts.n_bumps if moves else 0
    n_par = n_poses + len(moves) * nb
    s1sq = opts.leg_reach_threshold**2
    amax = opts.max_acceleration
    vmax = opts.max_velocity
    robust_possible = any(v != 0.0 for v in opts.design_wrench)
    stage = {"robust": False}  # the deflected-margin constraints are added only where the nominal optimum misses them

    smp = _Samples(robot, path, s, moves, opts.sample_dt, opts)
    N = smp.X.shape[0]
    # per-sample lower bound on sin^2(beta - theta): s1^2, lowered below where the start grid shows
    # it cannot be met (set with the starting points; keeps the SLSQP subproblems consistent)
    s1_eff = np.full((N, 1), s1sq)
    Phi, _, _ = _design(moves, n_poses, nb, smp.k, smp.tau)
    # The linear constraints use the sample grid too: between samples dt apart a polynomial
    # profile overshoots a sampled bound by at most dt^2/8 max|f''| (about 6e-5 m for the stroke at
    # 20 m/s^2 and 5 ms, taken off the stroke bound; a few hundredths of m/s^2 for the acceleration);
    # the result is checked on the dense grid.
    lin_rows = np.flatnonzero((smp.tau > 0.0) & (smp.tau < 1.0))  # the knots have variable bounds
    if lin_rows.size == 0:
        lin_rows = np.arange(smp.tau.size)
    PhiD, PhiDd, PhiDdd = _design(moves, n_poses, nb, smp.k[lin_rows], smp.tau[lin_rows])

    # variables x = [u (n_par, na) row-major, t]; zeta_active = half * Phi @ u
    nx = n_par * na + 1

    def unpack(x: np.ndarray) -> np.ndarray:
        return x[:-1].reshape(n_par, na)

    def zeta_of(u: np.ndarray, M: np.ndarray) -> np.ndarray:
        Z = np.zeros((M.shape[0], 3))
        Z[:, act] = half * (M @ u)
        return Z

    cache: dict[str, Any] = {}

    def kin(x: np.ndarray):
        """margin, its gradient, sin^2, its gradient, reachable (and the deflected margins) at every sample."""
        if cache.get("x") is None or not np.array_equal(cache["x"], x):
            cache["x"] = x.copy()
            cache["Z"] = zeta_of(unpack(x), Phi)
            cache["val"] = smp.evaluate(cache["Z"])
            cache["defl"] = None
        if stage["robust"] and cache["defl"] is None:
            cache["defl"] = smp.deflected(cache["Z"])
        return cache["val"]

    a_ref = amax
    wsm = opts.smoothing / (PhiDdd.shape[0] * na)

    def objective(x):
        u = unpack(x)
        acc = half * (PhiDdd @ u) / a_ref
        return -x[-1] + wsm * float(np.sum(acc * acc))

    def objective_grad(x):
        u = unpack(x)
        acc = half * (PhiDdd @ u) / a_ref
        g = np.zeros(nx)
        g[:-1] = (2.0 * wsm * half / a_ref * (PhiDdd.T @ acc)).ravel()
        g[-1] = -1.0
        return g

    def linear(M: np.ndarray, bound: float):
        """bound - |half M u| >= 0 as two stacked linear constraints (A x + b >= 0), and each row's sample."""
        nM = M.shape[0]
        A = np.zeros((2 * nM * na, nx))
        for c in range(na):
            blk = np.zeros((nM, n_par, na))
            blk[:, :, c] = half * M
            A[c * nM:(c + 1) * nM, :-1] = -blk.reshape(nM, -1)
            A[(na + c) * nM:(na + c + 1) * nM, :-1] = blk.reshape(nM, -1)
        return A, np.full(2 * nM * na, bound), np.tile(lin_rows, 2 * na)

    lin_A, lin_b, lin_j = [], [], []
    if moves:  # knots are bounded by the variable bounds; the bumps need the dense stroke check
        # on the samples the stroke less the clearance, or less the most a profile with |zeta''| <= amax overshoots
        # between samples dt apart, dt^2 amax / 8, where that is more (6e-5 m at 5 ms: inside the 1e-4 m
        # clearance; 2.5e-4 m at 10 ms: not)
        z_samples = half - max(opts.stroke_clearance, opts.sample_dt ** 2 * amax / 8.0)
        for M, bound in ((PhiD, z_samples), (PhiDdd, 0.995 * amax)) + (((PhiDd, 0.995 * vmax),) if vmax > 0.0 else ()):
            A, b, j = linear(M, bound)  # 0.5 % for the peaks between the samples
            lin_A.append(A), lin_b.append(b), lin_j.append(j)
    LA = np.vstack(lin_A) if lin_A else np.zeros((0, nx))
    Lb = np.concatenate(lin_b) if lin_b else np.zeros(0)
    Lj = np.concatenate(lin_j) if lin_j else np.zeros(0, dtype=int)
    floor = opts.deflected_margin

    def _all_kinds(rows: np.ndarray) -> dict[str, np.ndarray]:
        return {k: rows for k in ("margin", "reach", "deflected", "linear")}

    def constraints_at(sets: dict[str, np.ndarray]) -> list[dict]:
        """The constraints of the samples in ``sets`` (per kind: the active set, see ``solve``)."""
        out = []
        Rm, Rr, Rd = sets["margin"], sets["reach"], sets["deflected"]
        if Rm.size:
            Pm = Phi[Rm]

            def c_margin(x):
                return kin(x)[0][Rm] - x[-1]

            def c_margin_jac(x):
                dm = kin(x)[1][Rm]
                J = np.zeros((Rm.size, nx))
                J[:, :-1] = (half * Pm[:, :, None] * dm[:, None, act]).reshape(Rm.size, -1)
                J[:, -1] = -1.0
                return J

            out.append({"type": "ineq", "fun": c_margin, "jac": c_margin_jac})
        if Rr.size:
            Pr = Phi[Rr]

            def c_reach(x):
                return (kin(x)[2][Rr][:, act] - s1_eff[Rr]).ravel()

            def c_reach_jac(x):
                ds2 = kin(x)[3][Rr]
                J = np.zeros((Rr.size, na, n_par, na))
                for c in range(na):
                    J[:, c, :, c] = half * Pr * ds2[:, act[c], None]
                jac = np.zeros((Rr.size * na, nx))
                jac[:, :-1] = J.reshape(Rr.size * na, -1)
                return jac

            out.append({"type": "ineq", "fun": c_reach, "jac": c_reach_jac})
        if stage["robust"] and Rd.size:
            Pd = Phi[Rd]

            def c_defl(x):
                kin(x)
                return cache["defl"][0][Rd].ravel() - floor

            def c_defl_jac(x):
                kin(x)
                dmd = cache["defl"][1][Rd]  # (R, 2, 3)
                J = np.zeros((Rd.size, 2, nx))
                for k in range(2):
                    J[:, k, :-1] = (half * Pd[:, :, None] * dmd[:, k][:, None, act]).reshape(Rd.size, -1)
                return J.reshape(2 * Rd.size, nx)

            out.append({"type": "ineq", "fun": c_defl, "jac": c_defl_jac})
        sel = np.isin(Lj, sets["linear"])
        if sel.any():
            A, b = LA[sel], Lb[sel]
            out.append({"type": "ineq", "fun": lambda x: A @ x + b, "jac": lambda x: A})
        return out

    def violated(x: np.ndarray) -> np.ndarray:
        """The samples at which x violates a constraint (to 1e-9, 1e-12 for the linear ones)."""
        m, _, s2, _, ok = kin(x)
        bad = (m < x[-1] - 1e-9) | np.any(s2[:, act] < s1_eff - 1e-9, axis=1) | ~ok
        if stage["robust"]:
            bad |= np.any(cache["defl"][0] < floor - 1e-9, axis=1)
        if Lj.size:
            bad[Lj[(LA @ x + Lb) < -1e-12]] = True
        return np.flatnonzero(bad)

    # the active set: every coarse sample (about 12 per move) and the ends of the moves, grown by the
    # samples a solution violates, so that SLSQP's subproblems hold a fraction of the constraints (its
    # cost per iteration grows with their number, ~7 us each)
    coarse = np.unique(np.r_[np.arange(0, N, max(1, N // (12 * max(1, len(moves))))),
                             np.flatnonzero((smp.tau == 0.0) | (smp.tau == 1.0)), N - 1])

    def solve(fun, jac, x0, bounds, rounds: int = 6, run_opts: OptimizerOptions = opts):
        """SLSQP on the active set, grown until no sample is violated; the whole set where it never settles
        (after ``rounds`` rounds; none with fewer than 6: a capped attempt).  Where SLSQP finds the
        constraints incompatible (status 4) more rows cannot help: it stops there."""
        rows = np.union1d(coarse, violated(x0))
        x, r, nit = x0, None, 0
        for _ in range(rounds):
            x, r = _slsqp(fun, jac, x, bounds, constraints_at(_all_kinds(rows)), run_opts)
            nit += int(r.nit)
            bad = violated(x)
            if bad.size == 0 or np.isin(bad, rows).all() or r.status == 4:
                return x, r, nit
            rows = np.union1d(rows, np.clip(np.r_[bad - 1, bad, bad + 1], 0, N - 1))
        if rounds < 6:
            return x, r, nit
        x, r = _slsqp(fun, jac, x, bounds, constraints_at(_all_kinds(np.arange(N))), run_opts)
        return x, r, nit + int(r.nit)

    u_knot = zlim / half
    bounds = []
    for p in range(n_par):
        for c in range(na):
            if p == 0 and start is not None:
                v = float(start[act[c]]) / half
                bounds.append((v, v))
            elif p < n_poses:
                bounds.append((-u_knot, u_knot))
            else:
                bounds.append((-2.0, 2.0))
    bounds.append((-2.0, 1e3))

    # ---- starting points: best constant zeta of a grid, and the per-pose best -----------------
    vals = zlim * np.linspace(-1.0, 1.0, opts.n_start) if opts.n_start > 1 else np.zeros(1)
    vals[np.abs(vals) < 1e-15] = 0.0
    combos = np.array(list(itertools.product(vals, repeat=na)))  # (C, na)
    if start is not None:
        combos = np.vstack([combos, start[act][None, :]])
    C = combos.shape[0]
    Zc = np.zeros((C, 3))
    Zc[:, act] = combos
    Ns = smp.X.shape[0]
    big = smp.with_poses(np.repeat(smp.X, C, axis=0))
    mg, _, s2, _, _ = big.evaluate(np.tile(Zc, (Ns, 1)), gradient=False)
    mg = mg.reshape(Ns, C)
    s2c = s2[:, act].reshape(Ns, C, na)
    reach_s2 = np.max(np.min(s2c, axis=-1), axis=1)  # (Ns,) best min-over-chains sin^2 on the grid
    lowered = reach_s2 < s1sq
    if np.any(lowered):  # the leg reach bound cannot be met there (at least on the grid): ask for 98 % of the best
        s1_eff[lowered, 0] = np.maximum(0.98 * reach_s2[lowered], 1e-6)
    viol = np.maximum(s1_eff[:, :, None] - s2c, 0.0).sum(axis=-1)
    score_pose = np.where(viol > 0.0, -1.0 - viol, mg)  # (Ns, C): per sample
    score_const = score_pose.min(axis=0)
    if start is not None:  # constant profiles must start at the imposed zeta
        keep = np.all(np.abs(combos - start[act][None, :]) < 1e-15, axis=1)
        score_const = np.where(keep, score_const, -np.inf)
    jbest = int(np.argmax(score_const))
    best_const = Zc[jbest]

    def x_from(knots_act: np.ndarray, t_init: float) -> np.ndarray:
        u = np.zeros((n_par, na))
        u[:n_poses] = knots_act / half
        return np.append(u.ravel(), t_init)

    starts: list[tuple[str, np.ndarray]] = []
    starts.append(("best_constant", x_from(np.repeat(best_const[act][None, :], n_poses, axis=0), score_const[jbest])))
    # the per-pose best of the grid at each pose of the path (the samples at tau = 0 and 1)
    pose_rows = []
    for kp in range(n_poses):
        if moves:
            j = np.flatnonzero((smp.k == min(kp, len(moves) - 1)) & (smp.tau == (0.0 if kp < len(moves) else 1.0)))[0]
        else:
            j = 0
        pose_rows.append(j)
    kn = combos[np.argmax(score_pose[pose_rows], axis=1)]
    if start is not None:
        kn[0] = start[act]
    if not np.allclose(kn, best_const[act][None, :]):
        starts.append(("per_pose_best", x_from(kn, 0.0)))
    # greedy quintic: from the first knot (imposed, else the best constant), move by move the grid
    # end knot whose plain quintic transition keeps the best minimum margin (within the acceleration bound)
    if moves:
        kg = np.zeros((n_poses, na))
        kg[0] = start[act] if start is not None else best_const[act]
        for k, (_, T) in enumerate(moves):
            rows = np.flatnonzero(smp.k == k)
            sq = quintic(smp.tau[rows])[0]
            Zk = np.zeros((rows.size * C, 3))
            Zk[:, act] = (kg[k][None, None, :] + (combos[None, :, :] - kg[k][None, None, :]) * sq[:, None, None]).reshape(-1, na)
            mk, _, s2k, _, _ = smp.with_poses(np.repeat(smp.X[rows], C, axis=0)).evaluate(Zk, gradient=False)
            vk = np.maximum(s1_eff[rows][:, :, None] - s2k[:, act].reshape(rows.size, C, na), 0.0).sum(axis=-1)
            sc = np.where(vk > 0.0, -1.0 - vk, mk.reshape(rows.size, C)).min(axis=0)
            quintic_peak = 10.0 / math.sqrt(3.0) * np.max(np.abs(combos - kg[k][None, :]), axis=1) / T**2
            sc = np.where(quintic_peak <= 0.995 * amax, sc, -np.inf)
            kg[k + 1] = combos[int(np.argmax(sc))]
        if not any(np.allclose(unpack(x0)[:n_poses] * half, kg) for _, x0 in starts):
            starts.append(("greedy_quintic", x_from(kg, 0.0)))

    def metrics(x: np.ndarray) -> tuple[float, bool, float]:
        """(min margin on the samples, feasible, worst violation) of x (the deflected margins' floor included
        once the nominal optimum missed it)."""
        m, _, s2, _, ok = kin(x)
        v = max(0.0, float(np.max(s1_eff - s2[:, act])))
        if Lj.size:
            v = max(v, float(np.max(-(LA @ x + Lb))))
        if stage["robust"]:
            v = max(v, float(np.max(floor - cache["defl"][0])))
        if not np.all(ok):
            v = max(v, 1.0 + float(np.mean(~ok)))
        return float(np.min(m)), v <= 1e-6, v

    def score(feasible: bool, margin: float, violation: float) -> tuple[int, float]:
        """Feasible beats infeasible; then the larger margin, or the smaller violation."""
        return (1, margin) if feasible else (0, -violation)

    history: dict[str, Any] = {}
    if np.any(lowered):
        history["leg_reach_bound_lowered"] = {"n_samples": int(lowered.sum()),
                                              "min_bound": float(np.sqrt(s1_eff.min())),
                                              "t_s": [float(smp.t[j]) for j in np.flatnonzero(lowered)[:5]]}

    def refine(points: list[tuple[str, np.ndarray]], rounds: int = 6, run_opts: OptimizerOptions = opts) -> tuple:
        best: tuple | None = None  # (score, feasible, margin, name, x, msg, nit)
        for name, x0 in points:
            x0 = x0.copy()
            m0, f0, v0 = metrics(x0)
            x0[-1] = min(m0, bounds[-1][1]) if m0 > bounds[-1][0] else bounds[-1][0]
            cand = [(score(f0, m0, v0), f0, m0, name, x0, "start point", 0)]
            x1, r, nit1 = solve(objective, objective_grad, x0, bounds, rounds, run_opts)
            m1, f1, v1 = metrics(x1)
            cand.append((score(f1, m1, v1), f1, m1, name + "+slsqp", x1, str(r.message), nit1))
            history[name + ("+deflected" if stage["robust"] else "")] = {
                "start_margin": m0, "start_feasible": f0, "margin": m1, "feasible": f1, "violation": v1,
                "status": int(r.status), "message": str(r.message), "nit": nit1}
            for c in cand:  # a better score by more than rounding (1e-7 relative) replaces the best
                if best is None or c[0][0] > best[0][0] or (
                        c[0][0] == best[0][0] and c[0][1] > best[0][1] + 1e-7 * max(1.0, abs(best[0][1]))):
                    best = c
        assert best is not None
        return best

    refined = starts
    if opts.refine_starts:  # the best-scoring starting points only (ties in their order)
        scores = [score(*metrics(x0)) for _, x0 in starts]
        refined = [starts[i] for i in sorted(range(len(starts)), key=lambda i: scores[i], reverse=True)[:opts.refine_starts]]
    best = refine(refined)
    if robust_possible and best[1]:
        stage["robust"] = True  # the deflected states of the nominal optimum: at the floor already, or not
        m_def = float(np.min(smp.deflected(zeta_of(unpack(best[4]), Phi), gradient=False)[0]))
        history["deflected_margin_nominal"] = m_def
        if m_def < floor:  # robustness costs margin here: the floor imposed, from the start grid's most robust point
            nominal = best
            zr, m_r, margin_r = _robust_constant(smp, s1_eff, act, zlim, start)
            history["robust_constant"] = {"zeta": zr.tolist(), "deflected_margin": m_r, "margin": margin_r}
            if m_r > 0.0:  # else no constant position keeps the deflected states off type II: no attempt
                x_r = x_from(np.repeat(zr[act][None, :], n_poses, axis=0), max(0.0, margin_r))
                best = refine([("robust_constant", x_r)], rounds=2,
                              run_opts=replace(opts, maxiter=min(opts.maxiter, 30)))
            if not best[1] or best is nominal:  # no profile found keeps the floor: the nominal one, said so (feasible False)
                history["deflected_floor_unmet"] = {"floor": floor, "deflected_margin": m_def}
                best = nominal
                stage["robust"] = False
    _, feasible_s, margin_s, chosen, xb, msg, nit = best

    # ---- phase 2: the gentlest profile that keeps (1 - relax) of the best minimum margin ---------
    if opts.relax > 0.0 and feasible_s and moves and margin_s > 0.0:
        target = (1.0 - opts.relax) * margin_s
        bounds2 = bounds[:-1] + [(target, target)]
        x0 = xb.copy()
        x0[-1] = target

        def energy(x):
            acc = half * (PhiDdd @ unpack(x)) / a_ref
            return float(np.sum(acc * acc)) / acc.size

        def energy_grad(x):
            acc = half * (PhiDdd @ unpack(x)) / a_ref
            g = np.zeros(nx)
            g[:-1] = (2.0 * half / a_ref / acc.size * (PhiDdd.T @ acc)).ravel()
            return g

        x2, r, nit2 = solve(energy, energy_grad, x0, bounds2)
        m2, f2, v2 = metrics(x2)
        history["relax"] = {"target": target, "margin": m2, "feasible": f2, "violation": v2,
                            "energy_before": energy(xb), "energy_after": energy(x2), "status": int(r.status),
                            "message": str(r.message), "nit": nit2}
        if f2 and m2 >= target - 1e-6 and energy(x2) < energy(xb):
            margin_s, chosen, xb, msg, nit = m2, chosen + "+relax", x2, str(r.message), nit + nit2

    u = unpack(xb)
    knots = np.zeros((n_poses, 3))
    knots[:, act] = half * u[:n_poses]
    bumps = np.zeros((len(moves), nb, 3))
    if nb:
        bumps[:, :, act] = half * u[n_poses:].reshape(len(moves), nb, na)
    if start is not None:
        knots[0] = start
    profile = ZetaProfile(tuple(moves), knots, bumps)

    # ---- report on the dense grid ------------------------------------------------------------
    dn = _Samples(robot, path, s, moves, opts.dense_dt, opts)
    Zd, Zdd_v, Zdd_a = profile.sample(dn.t)
    md, _, s2d, _, okd = dn.evaluate(Zd, gradient=False)
    if not np.all(okd):
        j = int(np.flatnonzero(~okd)[0])
        raise UnreachablePoseError(
            f"strategy 'optimized': no slider profile found keeps the path reachable for robot {robot.name!r}: at "
            f"t = {float(dn.t[j])!r} s the pose {dn.X[j].tolist()!r} (m, m, rad) is unreachable with zeta = "
            f"{Zd[j].tolist()!r} m (best of {len(starts)} start(s): {chosen}; SLSQP: {msg})"
        )
    jmin = int(np.argmin(md))
    reach = np.sqrt(np.maximum(s2d[:, act], 0.0))
    defl = dn.deflected(Zd, gradient=False)[0].min(axis=1) if robust_possible else md
    feas = bool(
        np.all(np.abs(Zd[:, act]) <= half + 1e-12)
        and float(np.max(np.abs(Zdd_a[:, act]))) <= amax * (1 + 1e-3)
        and (vmax <= 0.0 or float(np.max(np.abs(Zdd_v[:, act]))) <= vmax * (1 + 1e-3))
        and float(reach.min()) >= 0.99 * opts.leg_reach_threshold  # imposed on the samples: 1 % dip between them
        and (not robust_possible or float(defl.min()) >= 0.99 * floor)
    )
    if np.any(np.abs(Zd[:, act]) > half):
        raise RuntimeError(f"optimized profile leaves the stroke (|zeta| max {np.abs(Zd).max()!r} m > {half!r} m)")
    if not feas:
        warnings.warn(
            f"strategy 'optimized' on robot {robot.name!r}: the best profile found violates a constraint "
            f"(min |sin(beta - theta)| = {float(reach.min()):.3g} vs {opts.leg_reach_threshold}, peak |zeta_dd| = "
            f"{float(np.abs(Zdd_a[:, act]).max()):.3g} vs {amax} m/s^2"
            + (f", deflected margin {float(defl.min()):.3g} vs {floor}" if robust_possible else "") + ")"
            + (f"; the leg reach bound cannot be met at {history['leg_reach_bound_lowered']['n_samples']} sample(s) and "
               f"was lowered there to {history['leg_reach_bound_lowered']['min_bound']:.3g}"
               if "leg_reach_bound_lowered" in history else ""), RuntimeWarning, stacklevel=3)
    return OptimizationResult(
        profile=profile, robot=robot.name, branches=tuple(s), options=opts,
        start_zeta=None if start is None else tuple(float(v) for v in start),
        min_margin=float(md[jmin]), t_min_margin=float(dn.t[jmin]), min_margin_samples=float(margin_s),
        min_leg_reach=float(reach.min()), peak_acceleration=float(np.abs(Zdd_a[:, act]).max()),
        peak_velocity=float(np.abs(Zdd_v[:, act]).max()), feasible=feas, start=chosen,
        best_constant_zeta=tuple(float(v) for v in best_const), best_constant_margin=float(score_const[jbest]),
        message=msg, n_iterations=nit, wall_time_s=time.perf_counter() - wall0, history=history,
        min_deflected_margin=float(defl.min()),
    )


# --------------------------------------------------------------------------- disk cache
def _store(cdir: Path, key: str, res: OptimizationResult) -> None:
    try:
        cdir.mkdir(parents=True, exist_ok=True)
        meta = {f.name: getattr(res, f.name) for f in fields(res) if f.name not in ("profile", "options")}
        meta["moves"] = [list(m) for m in res.profile.moves]
        tmp = cdir / f".optimized_{key[:32]}.{os.getpid()}.tmp.npz"
        np.savez(tmp, knots=res.profile.knots, bumps=res.profile.bumps, meta=json.dumps(meta))
        os.replace(tmp, cdir / f"optimized_{key[:32]}.npz")
    except OSError as exc:  # a read-only or full disk must not break planning
        warnings.warn(f"strategy 'optimized': could not write the cache in {str(cdir)!r}: {exc}", RuntimeWarning,
                      stacklevel=1)


def _load(cdir: Path, key: str, robot, path, s, opts, start) -> OptimizationResult | None:
    f = cdir / f"optimized_{key[:32]}.npz"
    if not f.is_file():
        return None
    try:
        with np.load(f, allow_pickle=False) as d:
            knots, bumps, meta = d["knots"], d["bumps"], json.loads(str(d["meta"]))
        moves = tuple(tuple(float(v) for v in m) for m in meta.pop("moves"))
        meta["branches"] = tuple(meta["branches"])
        meta["best_constant_zeta"] = tuple(meta["best_constant_zeta"])
        if meta["start_zeta"] is not None:
            meta["start_zeta"] = tuple(meta["start_zeta"])
        meta.update(from_cache="disk", wall_time_s=0.0)
        return OptimizationResult(profile=ZetaProfile(moves, knots, bumps), options=opts, **meta)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"strategy 'optimized': ignoring an unreadable cache file {str(f)!r}: {exc}", RuntimeWarning,
                      stacklevel=1)
        return None


# =========================================================================== the strategy
@register_strategy("optimized")
class OptimizedProfile(RedundancyStrategy):
    """Offline-optimised, rest-to-rest slider profile for the whole path (see :mod:`pkm_planner.optimized`).

    Parameters: the fields of :class:`OptimizerOptions` (``sample_dt``, ``dense_dt``, ``n_bumps``,
    ``max_acceleration``, ``max_velocity``, ``leg_reach_threshold``, ``stroke_clearance``, ``smoothing``,
    ``n_start``, ``maxiter``, ``ftol``, ``relax``), ``start_zeta`` (m, (3,), or None / [] to optimise
    it) and ``cache_dir`` (a folder, "" for no disk cache, "default" for :func:`default_cache_dir`).
    The profile is computed when the strategy is built (a few seconds at most, then cached).

    ``reset(t0, zeta0)``: the profile is open loop on the path's time base; a ``zeta0`` that differs
    from the profile at t0 re-plans with ``start_zeta = zeta0`` (allowed before the first move
    starts), and ``zeta_d0`` must be 0 there (the profile starts at rest).
    """

    def __init__(self, robot, path, branches=None, **params: Any) -> None:
        super().__init__(robot, path, branches)
        valid = {f.name for f in fields(OptimizerOptions)} | {"start_zeta", "cache_dir"}
        unknown = set(params) - valid
        if unknown:
            raise ConfigError(f"strategy 'optimized': unknown parameter(s) {sorted(unknown)}; valid: {sorted(valid)}")
        if not self.active.any():
            raise ConfigError(
                f"strategy 'optimized' is not applicable to robot {self.robot.name!r}: it has no active slider "
                "(every zeta is locked at 0); use strategy 'none'"
            )
        opt_kw = {k: v for k, v in params.items() if k not in ("start_zeta", "cache_dir")}
        for k in ("n_bumps", "n_start", "maxiter"):  # ROS parameters may arrive as floats
            if isinstance(opt_kw.get(k), float) and float(opt_kw[k]).is_integer():
                opt_kw[k] = int(opt_kw[k])
        self.options = OptimizerOptions(**opt_kw).validate()
        sz = params.get("start_zeta")
        self._start = None if sz is None or (hasattr(sz, "__len__") and len(sz) == 0) else \
            check_zeta(self.robot, "start_zeta", sz)
        cd = params.get("cache_dir", "default")
        if cd is True or cd is None or cd == "default":
            self._cache_dir: Any = True
        elif cd is False or cd == "":
            self._cache_dir = None
        elif isinstance(cd, (str, os.PathLike)):
            self._cache_dir = Path(cd)
        else:
            raise ConfigError(f"parameter 'cache_dir' has value {cd!r}; valid: 'default', '' (no disk cache) or a folder")
        self._p = dict(params)
        self.result = self._plan(self._start)
        self.profile = self.result.profile
        self._t0 = path.start_time

    def _plan(self, start) -> OptimizationResult:
        return optimize_zeta_profile(self.robot, self.path, branches=self.branches, options=self.options, start_zeta=start,
                                     cache_dir=self._cache_dir)

    def params(self) -> dict[str, Any]:
        out = asdict(self.options)
        out["start_zeta"] = None if self._start is None else [float(v) for v in self._start]
        out["cache_dir"] = "default" if self._cache_dir is True else ("" if self._cache_dir is None else str(self._cache_dir))
        return out

    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        """Start at t0 (s); see the class docstring for ``zeta0`` (m) and ``zeta_d0`` (m/s)."""
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ConfigError(f"parameter 't0' has value {t0!r}; valid: a finite time (s)")
        z_here, v_here, _ = self.profile.evaluate(t0)
        if zeta_d0 is not None:
            v = np.array(zeta_d0, dtype=float).reshape(3)
            v[~self.active] = 0.0
            if not np.all(np.isfinite(v)) or np.max(np.abs(v - v_here)) > 1e-9:
                raise ConfigError(
                    f"parameter 'zeta_d0' has value {np.asarray(zeta_d0).tolist()!r} m/s; valid: the profile's rate "
                    f"{v_here.tolist()!r} m/s at t0 = {t0!r} s (the optimised profile is planned offline from rest)"
                )
        if zeta0 is not None:
            z = check_zeta(self.robot, "zeta0", zeta0)
            if np.max(np.abs(z - z_here)) > 1e-9:
                moves = self.profile.moves
                if moves and t0 > moves[0][0]:
                    raise ConfigError(
                        f"parameter 'zeta0' has value {z.tolist()!r} m at t0 = {t0!r} s; valid: the optimised profile's "
                        f"{z_here.tolist()!r} m (re-planning from another start is possible only before the first move, "
                        f"t0 <= {moves[0][0]!r} s)"
                    )
                self._start = z
                self.result = self._plan(z)
                self.profile = self.result.profile
        self._t0 = t0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        return self.profile.evaluate(float(t))

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The profile at all of ``ts`` (s) in one evaluation of its design matrix."""
        return self.profile.sample(ts)
