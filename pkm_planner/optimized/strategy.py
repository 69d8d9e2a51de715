"""The ``optimized`` redundancy strategy and :func:`optimize_zeta_profile`, its entry point (checks,
then the cache, then the solver)."""
from __future__ import annotations

import math
import os
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pkm_sim.errors import ConfigError
from pkm_sim.robot import RobotDescription, load_robot

from ..redundancy import RedundancyStrategy, check_zeta, register_strategy
from ..trajectory import PosePath
from .cache import MEMORY_CACHE, MEMORY_CACHE_SIZE, cache_key, default_cache_dir, load, store
from .options import OptimizationResult, OptimizerOptions, replace_fields
from .solver import optimize

__all__ = ["optimize_zeta_profile", "OptimizedProfile"]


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
    key = cache_key(robot, path, s, opts, start)
    if key in MEMORY_CACHE:
        MEMORY_CACHE.move_to_end(key)
        res = MEMORY_CACHE[key]
        return res if res.from_cache == "memory" else replace_fields(res, from_cache="memory")
    cdir = default_cache_dir() if cache_dir is True else (Path(cache_dir) if cache_dir else None)
    if cdir is not None:
        res = load(cdir, key, robot, path, s, opts, start)
        if res is not None:
            MEMORY_CACHE[key] = res
            return res
    res = optimize(robot, path, s, opts, start)
    MEMORY_CACHE[key] = res
    while len(MEMORY_CACHE) > MEMORY_CACHE_SIZE:
        MEMORY_CACHE.popitem(last=False)
    if cdir is not None:
        store(cdir, key, res)
    return res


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
