"""The optimiser's options and its result."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from pkm_sim.errors import ConfigError

from .basis import ZetaProfile

__all__ = ["OptimizerOptions", "OptimizationResult", "replace_fields"]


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


def replace_fields(res: OptimizationResult, **kw) -> OptimizationResult:
    d = {f.name: getattr(res, f.name) for f in fields(res)}
    d.update(kw)
    return OptimizationResult(**d)
