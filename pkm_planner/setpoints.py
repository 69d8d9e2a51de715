"""Actuator setpoints from the planned pose and slider motion, and the :class:`Planner`
that the ROS planner node wraps.

Actuator order (eq. 8): ``[theta1 theta2 theta3 zeta1 zeta2 zeta3]`` (rad, m); the full
state q (eq. 14): ``[zeta1 theta1 beta1 | zeta2 theta2 beta2 | zeta3 theta3 beta3 | x y alpha]``.
Positions come from inverse kinematics (eq. 4-5), rates and accelerations from the
velocity and acceleration loop constraints (eq. 7-8 and their time derivative), via
:func:`pkm_sim.dynamics.complete_state`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pkm_sim.errors import ConfigError, SingularConfigurationError, UnreachablePoseError
from pkm_sim.robot import ACTUATOR_IDX, RobotDescription, load_robot

from .redundancy import RedundancyStrategy, make_strategy, strategy_names
from .trajectory import PosePath, paper_path

__all__ = ["Setpoint", "actuator_setpoints", "Planner", "load_planner_params", "UnreachablePoseError"]


@dataclass(frozen=True)
class Setpoint:
    """The plan at time ``t`` (s).

    position/velocity/acceleration: (6,) actuator order (rad, m; /s; /s^2);
    pose, pose_d, pose_dd: (3,) planned X (m, m, rad and rates);
    zeta, zeta_d, zeta_dd: (3,) slider plan (m, m/s, m/s^2);
    q, qd, qdd: (12,) full state (eq. 14 order) for the inverse-dynamics feed-forward;
    valid: False when the planned pose was unreachable and the last valid setpoint is held
    (then velocity and acceleration are zero and ``error`` says why).
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    pose: np.ndarray
    pose_d: np.ndarray
    pose_dd: np.ndarray
    zeta: np.ndarray
    zeta_d: np.ndarray
    zeta_dd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    valid: bool = True
    error: str | None = None


def actuator_setpoints(
    robot: RobotDescription,
    X: Sequence[float], Xd: Sequence[float], Xdd: Sequence[float],
    zeta: Sequence[float], zeta_d: Sequence[float], zeta_dd: Sequence[float],
    branches: Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration) in actuator order (6,) each, and (q, qd, qdd) (12,) each.

    X, Xd, Xdd: pose [x, y, alpha] (m, m, rad) and its rates; zeta, zeta_d, zeta_dd: (3,) m and rates.
    Raises :class:`~pkm_sim.errors.UnreachablePoseError` if a chain cannot reach the pose and
    :class:`~pkm_sim.errors.SingularConfigurationError` at a type-I singularity (joint rates undefined).
    """
    from pkm_sim.dynamics import complete_state

    q, qd, qdd = complete_state(robot, X, Xd, Xdd, zeta, zeta_d, zeta_dd, branches)
    return q[ACTUATOR_IDX], qd[ACTUATOR_IDX], qdd[ACTUATOR_IDX], q, qd, qdd


class Planner:
    """Path + redundancy strategy + working mode: ``setpoint(t)`` gives a :class:`Setpoint`.

    ``setpoint`` is meant for non-decreasing t (the gradient flow integrates forward).  When the
    planned pose is unreachable (or at a type-I singularity) the last valid setpoint is held
    with zero rates, ``valid = False`` and the reason in ``error`` (also in :attr:`last_error`);
    if there is no valid setpoint yet, the error is raised.
    """

    def __init__(
        self,
        robot: RobotDescription | str,
        path: PosePath | None = None,
        strategy: RedundancyStrategy | str = "none",
        branches: Sequence[int] | None = None,
        strategy_params: Mapping[str, Any] | None = None,
    ) -> None:
        self.robot = robot if isinstance(robot, RobotDescription) else load_robot(robot)
        self.path = paper_path() if path is None else path
        b = self.robot.default_branches if branches is None else tuple(int(v) for v in branches)
        if len(b) != 3 or any(v not in (1, -1) for v in b):
            raise ConfigError(f"parameter 'branches' has value {branches!r}; valid: three signs, each +1 or -1")
        self.branches = b
        if isinstance(strategy, str):
            strategy = make_strategy(strategy, self.robot, self.path, self.branches, **dict(strategy_params or {}))
        elif strategy_params:
            raise ConfigError("strategy_params are only used with a strategy name")
        self.strategy = strategy
        self.last_valid: Setpoint | None = None
        self.last_error: str | None = None
        self.reset(self.path.start_time)

    @property
    def strategy_name(self) -> str:
        return self.strategy.name

    def reset(self, t0: float | None = None) -> None:
        """Restart the plan (the strategy) at t0 (s; default the path's start time)."""
        self.strategy.reset(self.path.start_time if t0 is None else t0)
        self.last_valid = None
        self.last_error = None

    def setpoint(self, t: float) -> Setpoint:
        """The setpoint at time t (s)."""
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        X, Xd, Xdd = self.path.evaluate(t)
        z, zd, zdd = self.strategy.sample(t)
        try:
            pos, vel, acc, q, qd, qdd = actuator_setpoints(self.robot, X, Xd, Xdd, z, zd, zdd, self.branches)
        except (UnreachablePoseError, SingularConfigurationError) as exc:
            self.last_error = f"t = {t:.6f} s: {exc}"
            if self.last_valid is None:
                raise
            lv = self.last_valid
            zero6, zero12 = np.zeros(6), np.zeros(12)
            return Setpoint(
                t=float(t), position=lv.position.copy(), velocity=zero6, acceleration=zero6.copy(),
                pose=lv.pose.copy(), pose_d=np.zeros(3), pose_dd=np.zeros(3),
                zeta=lv.zeta.copy(), zeta_d=np.zeros(3), zeta_dd=np.zeros(3),
                q=lv.q.copy(), qd=zero12, qdd=zero12.copy(), valid=False, error=self.last_error,
            )
        sp = Setpoint(float(t), pos, vel, acc, X, Xd, Xdd, z, zd, zdd, q, qd, qdd)
        self.last_valid = sp
        return sp

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) (12,) at the start of the plan: where the simulator should start (at rest if the
        path starts at rest)."""
        sp = self._peek(self.path.start_time)
        return sp.q.copy(), sp.qd.copy()

    def _peek(self, t: float) -> Setpoint:
        X, Xd, Xdd = self.path.evaluate(t)
        z, zd, zdd = self.strategy.sample(t)
        pos, vel, acc, q, qd, qdd = actuator_setpoints(self.robot, X, Xd, Xdd, z, zd, zdd, self.branches)
        return Setpoint(float(t), pos, vel, acc, X, Xd, Xdd, z, zd, zdd, q, qd, qdd)

    # --- parameters -----------------------------------------------------------
    @classmethod
    def from_params(cls, params: Mapping[str, Any], robot: RobotDescription | str | None = None,
                    ignore: Sequence[str] = ()) -> "Planner":
        """Build from flat (``path.poses``) or nested parameters as in ``config/planner.yaml``.

        Keys: ``robot``, ``branches`` (empty = the robot's default), ``path.poses`` (flat
        [x0 y0 alpha0 x1 ...], m and rad), ``path.durations`` (s), ``path.holds`` (s),
        ``path.start_time`` (s), ``strategy`` (a registered name), and ``<strategy>.<param>``
        for the strategy's parameters (only the selected strategy's are used).  Keys in ``ignore``
        (and ``use_sim_time``) are skipped, e.g. a node's own publishing parameters; any other
        unknown key is a ConfigError.
        """
        flat = _flatten(params)
        rb = robot if robot is not None else flat.pop("robot", None)
        flat.pop("robot", None)
        if rb is None:
            raise ConfigError("planner parameters: 'robot' is required (a robot description name or path)")
        path_params = {k[5:]: v for k, v in flat.items() if k.startswith("path.")}
        path = PosePath.from_params(path_params) if path_params else paper_path()
        name = flat.get("strategy", "none")
        if name not in strategy_names():
            raise ConfigError(f"parameter 'strategy' has value {name!r}; valid: one of {strategy_names()}")
        sp = {k[len(name) + 1:]: _plain(v) for k, v in flat.items() if k.startswith(name + ".")}
        branches = flat.get("branches")
        if branches is not None and len(branches) == 0:
            branches = None
        known_prefixes = tuple(f"{n}." for n in strategy_names()) + ("path.",)
        skip = {"strategy", "branches", "use_sim_time", *ignore}
        unknown = [k for k in flat if not k.startswith(known_prefixes) and k not in skip]
        if unknown:
            raise ConfigError(f"planner parameters: unknown key(s) {sorted(unknown)}")
        return cls(rb, path, name, branches, sp)


def _plain(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in v]
    return v


def _flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in params.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_planner_params(path: str | Path) -> dict[str, Any]:
    """The ``ros__parameters`` of a planner parameter file (``config/planner.yaml``), flattened."""
    import yaml

    p = Path(path)
    data = yaml.safe_load(p.read_text())
    if isinstance(data, Mapping):
        for v in data.values():
            if isinstance(v, Mapping) and "ros__parameters" in v:
                return _flatten(v["ros__parameters"])
        return _flatten(data)
    raise ConfigError(f"{p}: expected a mapping of parameters")
