"""The run matrix of the paper experiment and the settings shared by every run.

A :class:`RunSpec` names one simulation: a robot configuration, a redundancy
planner, with or without inverse-dynamics feed-forward, on the pick-and-place
path of ``docs/model.md`` (0.3 s move, held until 1.2 s), under the PID
of Table 3 sampled every ``control_period`` (default 0.2 ms), with the
disturbance torque Mz on the end effector.

Disturbance (paper section 4 gives the magnitude, 0.2 N m, not the timing):
by default it acts over the whole run, ``disturbance_start = 0`` s and
``disturbance_duration = None`` (until the end).  The wrench held over control
period k (from t_k to t_k+1) is the one scheduled at t_k
(``disturbance_start <= t_k < disturbance_start + disturbance_duration``), the
same zero-order hold as the efforts.
"""
from __future__ import annotations

import fnmatch
import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Sequence

from pkm_sim.disturbance import Disturbance
from pkm_sim.sim_time import seconds_to_ns
from pkm_sim.errors import ConfigError

__all__ = [
    "CONFIGURATIONS", "REDUNDANT_PLANNERS", "FIXED_ZETA", "RunSpec", "run_matrix", "select_runs",
    "split_run_name",
]

#: Robot configurations of the experiment, in the order of the tables.
CONFIGURATIONS: tuple[str, ...] = ("3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr")
#: Planners for the redundant configurations, in the order of the tables ("optimized" when available).
REDUNDANT_PLANNERS: tuple[str, ...] = ("fixed", "gradient", "optimized")
#: m, the constant slider positions of docs/model.md for the 3PRRR; a locked chain keeps 0.
FIXED_ZETA: tuple[float, float, float] = (0.10, -0.05, 0.02)


@dataclass(frozen=True)
class RunSpec:
    """One run of the experiment (SI units).

    configuration: robot description name (``3rrr``, ``prrr_2rrr``, ``2prrr_rrr``, ``3prrr``);
    planner: ``none`` (the 3RRR; on a redundant robot its sliders held at zero), ``fixed``, ``gradient`` or
    ``optimized``;
    feedforward: inverse-dynamics feed-forward of the planned motion in the controller;
    duration: s, simulated time (the paper: 1.2 s);
    control_period: s, PID period = simulator step (default 0.2 ms, see config/controller.yaml);
    disturbance_wrench: [Fx, Fy, Mz] (N, N, N m) on the end effector at its centre;
    disturbance_start: s; disturbance_duration: s, ``None`` = until the end of the run;
    fixed_zeta: m, slider positions of the ``fixed`` planner (locked chains are set to 0);
    integrator: simulator integrator name (``pkm_sim.INTEGRATORS``; ``None`` = the default);
    id_time_step: s, grid of the inverse dynamics along the plan (docs/model.md, item 8).
    """

    configuration: str
    planner: str
    feedforward: bool
    duration: float = 1.2
    control_period: float = 2e-4
    disturbance_wrench: tuple[float, float, float] = (0.0, 0.0, 0.2)
    disturbance_start: float = 0.0
    disturbance_duration: float | None = None
    fixed_zeta: tuple[float, float, float] = FIXED_ZETA
    integrator: str | None = None
    id_time_step: float = 1e-3

    def __post_init__(self) -> None:
        if self.configuration not in CONFIGURATIONS:
            raise ConfigError(
                f"run: configuration {self.configuration!r} is not valid; valid: {list(CONFIGURATIONS)}"
            )
        # "none" on a redundant robot: its sliders held at zero (the 3RRR's geometry with the carriages' mass)
        valid = ("none",) if self.configuration == "3rrr" else ("none",) + REDUNDANT_PLANNERS
        if self.planner not in valid:
            raise ConfigError(
                f"run {self.configuration}: planner {self.planner!r} is not valid; valid: {list(valid)}"
            )
        for name in ("duration", "control_period", "id_time_step"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"run: parameter {name!r} has value {v!r}; valid: a finite time > 0 s")
        if self.id_time_step < self.control_period or not _is_multiple(self.id_time_step, self.control_period):
            raise ConfigError(
                f"run: parameter 'id_time_step' has value {self.id_time_step!r}; valid: a whole multiple "
                f"(>= 1) of control_period = {self.control_period!r} s"
            )
        if not _is_multiple(self.duration, self.control_period):
            raise ConfigError(
                f"run: parameter 'duration' has value {self.duration!r}; valid: a whole multiple of "
                f"control_period = {self.control_period!r} s"
            )
        if len(self.disturbance_wrench) != 3 or not all(math.isfinite(float(w)) for w in self.disturbance_wrench):
            raise ConfigError(
                f"run: parameter 'disturbance_wrench' has value {self.disturbance_wrench!r}; valid: "
                "3 finite numbers [Fx, Fy, Mz] (N, N, N m)"
            )
        if not math.isfinite(self.disturbance_start) or self.disturbance_start < 0:
            raise ConfigError(
                f"run: parameter 'disturbance_start' has value {self.disturbance_start!r}; valid: a time >= 0 s"
            )
        d = self.disturbance_duration
        if d is not None and not (math.isfinite(d) and d > 0):
            raise ConfigError(
                f"run: parameter 'disturbance_duration' has value {d!r}; valid: a time > 0 s or None (until the end)"
            )

    @property
    def name(self) -> str:
        """Run name, e.g. ``3prrr_gradient_ff`` / ``3rrr_none_noff`` (also the bag folder name)."""
        return f"{self.configuration}_{self.planner}_{'ff' if self.feedforward else 'noff'}"

    @property
    def n_steps(self) -> int:
        """Number of control periods in the run."""
        return int(round(self.duration / self.control_period))

    @property
    def id_stride(self) -> int:
        """Control periods per inverse-dynamics grid step."""
        return int(round(self.id_time_step / self.control_period))

    def disturbance_at(self, t: float) -> tuple[float, float, float]:
        """Wrench [Fx, Fy, Mz] (N, N, N m) over the control period from ``t`` (s): the step of
        :mod:`pkm_sim.disturbance` in integer ns, as in the simulator node (0.1 s + 0.2 s ends at 0.3 s)."""
        d = Disturbance.from_seconds(0, self.disturbance_wrench, self.disturbance_start, self.disturbance_duration)
        f = d.factor(seconds_to_ns(t))
        return tuple(float(f * w) for w in d.wrench) if f else (0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["disturbance_wrench"] = list(self.disturbance_wrench)
        d["fixed_zeta"] = list(self.fixed_zeta)
        d["name"] = self.name
        return d


def _is_multiple(x: float, base: float) -> bool:
    n = round(x / base)
    return n >= 1 and abs(n * base - x) <= 1e-9 * max(abs(x), base)


def run_matrix(
    *,
    planners: Sequence[str] = REDUNDANT_PLANNERS,
    configurations: Sequence[str] = CONFIGURATIONS,
    feedforward: Iterable[bool] = (False, True),
    **settings: Any,
) -> list[RunSpec]:
    """Every run of the experiment: 3rrr/none, and each redundant configuration with each of ``planners``;
    each with and without feed-forward.  ``settings`` (duration, control_period, disturbance_*,
    ...) apply to every run."""
    ffs = tuple(feedforward)
    runs: list[RunSpec] = []
    for cfg in configurations:
        for pl in (("none",) if cfg == "3rrr" else planners):
            for ff in ffs:
                runs.append(RunSpec(cfg, pl, bool(ff), **settings))
    return runs


def select_runs(runs: Sequence[RunSpec], patterns: str | Sequence[str] | None) -> list[RunSpec]:
    """Runs whose name matches any of the shell patterns (comma-separated string or a list)."""
    if not patterns:
        return list(runs)
    if isinstance(patterns, str):
        patterns = [p.strip() for p in patterns.split(",") if p.strip()]
    out = [r for r in runs if any(fnmatch.fnmatchcase(r.name, p) for p in patterns)]
    if not out:
        raise ConfigError(
            f"--runs {','.join(patterns)!r} matches no run; valid names: {[r.name for r in runs]}"
        )
    return out


def split_run_name(run: str) -> tuple[str, tuple[str, str]]:
    """``(configuration, (planner, "ff" or "noff"))`` of a :attr:`RunSpec.name`, e.g.
    ``("prrr_2rrr", ("gradient", "ff"))`` for ``prrr_2rrr_gradient_ff``."""
    parts = run.split("_")
    return "_".join(parts[:-2]), (parts[-2], parts[-1])
