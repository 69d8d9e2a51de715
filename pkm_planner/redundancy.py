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
* ``gradient``: the gradient flow of paper eq. 22, :class:`pkm_planner.gradient_flow.GradientFlow`
  over the objective phi of :mod:`pkm_planner.phi`;
* ``optimized``: the profile optimised offline, :mod:`pkm_planner.optimized`.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, Callable, Sequence

import numpy as np

from pkm_sim.errors import ConfigError
from pkm_sim.robot import RobotDescription, load_robot

from .trajectory import PosePath

__all__ = [
    "STRATEGIES", "register_strategy", "make_strategy", "strategy_names",
    "RedundancyStrategy", "NoRedundancy", "FixedZeta", "check_zeta",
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
        """Follow ``path`` from time ``t`` (s) on, samples before ``t`` unchanged (a move planned at run
        time); this default switches the path, right where zeta(t) does not depend on it."""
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
