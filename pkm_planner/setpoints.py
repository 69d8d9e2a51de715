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
from pkm_sim.params import flatten_params, load_node_parameters
from pkm_sim.robot import ACTUATOR_IDX, BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription, load_robot

from .redundancy import RedundancyStrategy, make_strategy, strategy_names
from .trajectory import PosePath, finite_times, paper_path

__all__ = ["Setpoint", "actuator_setpoints", "complete_states", "Planner", "GridSetpoints", "GRID_CHUNK",
           "load_planner_params", "unreachable_reason", "unreachable_chains", "stroke_samples", "strategy_parameters",
           "UnreachablePoseError"]

#: grid points per batch of :meth:`Planner.setpoints` on the control grid (:class:`GridSetpoints`): the
#: planner node and the ROS-free loop both compute the grid in these aligned chunks, so they get
#: the same floats whatever the look-ahead or the order in which clocks arrive.
GRID_CHUNK = 16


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
    """(position, velocity, acceleration) (6,) in actuator order and (q, qd, qdd) (12,) of the pose
    [x m, y m, alpha rad] and sliders (3,) m with their rates; UnreachablePoseError, or
    SingularConfigurationError at a type-I singularity."""
    from pkm_sim.dynamics import complete_state

    q, qd, qdd = complete_state(robot, X, Xd, Xdd, zeta, zeta_d, zeta_dd, branches)
    return q[ACTUATOR_IDX], qd[ACTUATOR_IDX], qdd[ACTUATOR_IDX], q, qd, qdd


def complete_states(
    robot: RobotDescription,
    X: np.ndarray, Xd: np.ndarray, Xdd: np.ndarray,
    Z: np.ndarray, Zd: np.ndarray, Zdd: np.ndarray,
    branches: Sequence[int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Batched :func:`pkm_sim.dynamics.complete_state` over N times: (q, qd, qdd) (N, 12) and ok (N,).

    X, Xd, Xdd: (N, 3) poses (m, m, rad) and rates; Z, Zd, Zdd: (N, 3) slider positions (m) and
    rates.  Positions by eq. 4-5 (branch signs ``branches``), rates from G qd = 0 and
    accelerations from G qdd = -Gdot qd (eq. 7-8 and their derivative), per chain a 2x2 system
    solved by Cramer's rule.  ``ok[n]`` is False where a chain cannot reach the pose (D < 0) or
    is at a type-I singularity; those rows hold finite placeholders.  Agrees with the scalar
    function to rounding (not bit for bit: it solves with LAPACK).
    """
    from pkm_sim import kinematics as kin

    n = X.shape[0]
    l2, l3, h = robot.l2, robot.l3, robot.h
    gam = np.asarray(robot.gamma, dtype=float)  # (3,)
    r = kin.rho(robot, X, Z)  # (N, 3, 2); checks the stroke as the scalar path does
    e1, e2, e3 = kin.ik_coefficients(robot, r)
    disc = kin.ik_discriminant(e1, e2, e3)
    ok = np.all(disc >= 0.0, axis=1)
    s = np.asarray(branches, dtype=float)
    theta = kin.theta_eq4(e1, e2, e3, np.maximum(disc, 0.0), s)
    beta = kin.beta_eq5(robot, r, theta)
    st, ct, sb, cb = np.sin(theta), np.cos(theta), np.sin(beta), np.cos(beta)
    sing = np.abs(l2 * l3 * np.sin(beta - theta)) <= 1e-12 * l2 * l3
    ok &= ~np.any(sing, axis=1)
    phi = X[:, 2:3] + gam + 0.5 * math.pi  # (N, 3)
    sp, cp = np.sin(phi), np.cos(phi)
    # chain rows: x: cg zd - l2 st thd - l3 sb bd - xd + h sp ad = 0;  y: sg zd + l2 ct thd + l3 cb bd - yd - h cp ad = 0
    a11, a12, a21, a22 = -l2 * st, -l3 * sb, l2 * ct, l3 * cb
    det = a11 * a22 - a12 * a21
    det = np.where(sing, 1.0, det)
    cg, sg = np.cos(gam), np.sin(gam)

    def solve(r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (r1 * a22 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det

    ad = Xd[:, 2:3]
    thd, bd = solve(-(cg * Zd - Xd[:, 0:1] + h * sp * ad), -(sg * Zd - Xd[:, 1:2] - h * cp * ad))
    add = Xdd[:, 2:3]
    ad2 = ad * ad
    bias_x = -l2 * ct * thd**2 - l3 * cb * bd**2 + h * cp * ad2
    bias_y = -l2 * st * thd**2 - l3 * sb * bd**2 + h * sp * ad2
    thdd, bdd = solve(-(cg * Zdd - Xdd[:, 0:1] + h * sp * add) - bias_x,
                      -(sg * Zdd - Xdd[:, 1:2] - h * cp * add) - bias_y)
    q = np.empty((n, 12))
    qd = np.empty((n, 12))
    qdd = np.empty((n, 12))
    for arr, parts in ((q, (Z, theta, beta, X)), (qd, (Zd, thd, bd, Xd)), (qdd, (Zdd, thdd, bdd, Xdd))):
        arr[:, ZETA_IDX], arr[:, THETA_IDX], arr[:, BETA_IDX], arr[:, POSE_IDX] = parts
    return q, qd, qdd, ok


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
        self._kernel = _compiled_setpoints(self.robot)
        self._rows: tuple | None = None  # (path, its rows for the compiled kernel, the branch signs)
        self.reset(self.path.start_time)
        if self._kernel is not None:  # the kernel loaded now (numba: from its cache, some ms), not in a period
            self._compiled_batch(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))

    @property
    def strategy_name(self) -> str:
        return self.strategy.name

    def reset(self, t0: float | None = None) -> None:
        """Restart the plan (the strategy) at t0 (s; default the path's start time)."""
        self.strategy.reset(self.path.start_time if t0 is None else t0)
        self.last_valid = None
        self.last_error = None

    def setpoint(self, t: float) -> Setpoint:
        """The setpoint at time t (s).

        Example: the paper's path starts at rest at (0.150 m, 0 m, 25 deg); half way through
        its 0.3 s move the pose is the midpoint of start and end (quintic(0.5) = 1/2), and the
        actuator positions are those of inverse kinematics there:

        >>> from pkm_sim.kinematics import inverse_kinematics
        >>> from pkm_sim.robot import PAPER_END, PAPER_START
        >>> p = Planner("3rrr")
        >>> sp = p.setpoint(0.0)
        >>> sp.valid, np.round(sp.pose, 12).tolist() == np.round(PAPER_START, 12).tolist(), float(abs(sp.velocity).max())
        (True, True, 0.0)
        >>> sp = p.setpoint(0.15)
        >>> np.round(sp.pose, 12).tolist() == np.round((np.add(PAPER_START, PAPER_END)) / 2, 12).tolist()
        True
        >>> bool(np.allclose(sp.position[:3], inverse_kinematics(p.robot, sp.pose, sp.zeta)[0], rtol=0, atol=1e-12))
        True
        """
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        X, Xd, Xdd = self.path.evaluate(t)
        z, zd, zdd = self.strategy.sample(t)
        sp = self._scalar_or_hold(t, X, Xd, Xdd, z, zd, zdd)
        if sp.valid:
            self.last_valid = sp
        return sp

    def setpoints(self, ts: Sequence[float] | np.ndarray) -> list[Setpoint]:
        """The setpoints at the non-decreasing times ``ts`` (s), in one batch.

        The strategy is sampled over the batch (:meth:`RedundancyStrategy.sample_many`), then the path,
        inverse kinematics and the rate and acceleration completion run in one compiled call
        (:func:`pkm_sim.compiled.study_loop.plan_setpoints`, the study loop's), or, where numba cannot be
        imported, vectorised over the batch (:meth:`PosePath.sample`, :func:`complete_states`, the
        readable reference it is tested against).  An unreachable or type-I singular time holds the
        last valid setpoint as :meth:`setpoint` does (its reason from the scalar path); with no valid
        one yet the error is raised.  Equal to ``[setpoint(t) for t in ts]`` to rounding.
        """
        tv = finite_times(ts)
        n = tv.size
        if n == 0:
            return []
        Z, Zd, Zdd = self.strategy.sample_many(tv)
        X = None
        if self._kernel is not None:
            X, Xd, Xdd, q, qd, qdd, ok = self._compiled_batch(tv, Z, Zd, Zdd)
        if X is None:
            X, Xd, Xdd = self.path.sample(tv)
            q, qd, qdd, ok = complete_states(self.robot, X, Xd, Xdd, Z, Zd, Zdd, self.branches)
        pos, vel, acc = q[:, ACTUATOR_IDX], qd[:, ACTUATOR_IDX], qdd[:, ACTUATOR_IDX]
        out: list[Setpoint] = []
        new = object.__new__
        for j, t in enumerate(tv.tolist()):
            if ok[j]:
                # the fields set as Setpoint's own __init__ sets them, without its frozen setattr per field
                # (a third of the planner node's CPU per period)
                sp = new(Setpoint)
                sp.__dict__.update(t=t, position=pos[j], velocity=vel[j], acceleration=acc[j], pose=X[j], pose_d=Xd[j],
                                   pose_dd=Xdd[j], zeta=Z[j], zeta_d=Zd[j], zeta_dd=Zdd[j], q=q[j], qd=qd[j],
                                   qdd=qdd[j], valid=True, error=None)
            else:
                sp = self._scalar_or_hold(t, X[j], Xd[j], Xdd[j], Z[j], Zd[j], Zdd[j])
                if not sp.valid:
                    out.append(sp)
                    continue
            self.last_valid = sp
            out.append(sp)
        return out

    def _compiled_batch(self, tv: np.ndarray, Z: np.ndarray, Zd: np.ndarray, Zdd: np.ndarray):
        """(X, Xd, Xdd, q, qd, qdd, ok) of the batch by the compiled kernel; X is None where a slider
        position leaves the stroke (the readable path then says so)."""
        plan_setpoints, w, lo, hi = self._kernel
        if self._rows is None or self._rows[0] is not self.path:
            p = self.path
            self._rows = (p, p.compiled_rows(), np.asarray(self.branches, dtype=float))
        n = tv.size
        P = np.empty((n, 9))
        q, qd, qdd = np.empty((n, 12)), np.empty((n, 12)), np.empty((n, 12))
        ok = np.empty(n, dtype=bool)
        c = np.ascontiguousarray
        if plan_setpoints(w, self._rows[1], self._rows[2], lo, hi, c(tv), c(Z, dtype=float), c(Zd, dtype=float),
                          c(Zdd, dtype=float), P, q, qd, qdd, ok) >= 0:
            return (None,) * 7
        return P[:, 0:3], P[:, 3:6], P[:, 6:9], q, qd, qdd, ok

    def _scalar_or_hold(self, t: float, X, Xd, Xdd, z, zd, zdd) -> Setpoint:
        """The scalar path at a time the batch flagged (its error message, or its result on a
        borderline pose), else the held last valid setpoint."""
        try:
            pos, vel, acc, q, qd, qdd = actuator_setpoints(self.robot, X, Xd, Xdd, z, zd, zdd, self.branches)
        except (ValueError, SingularConfigurationError) as exc:  # unreachable, beyond the stroke
            self.last_error = f"t = {t:.6f} s: {exc}"
            if self.last_valid is None:
                raise
            return self._hold(t)
        return Setpoint(float(t), pos, vel, acc, X, Xd, Xdd, z, zd, zdd, q, qd, qdd)

    def _hold(self, t: float) -> Setpoint:
        lv = self.last_valid
        assert lv is not None
        zero6, zero12 = np.zeros(6), np.zeros(12)
        return Setpoint(
            t=float(t), position=lv.position.copy(), velocity=zero6, acceleration=zero6.copy(),
            pose=lv.pose.copy(), pose_d=np.zeros(3), pose_dd=np.zeros(3),
            zeta=lv.zeta.copy(), zeta_d=np.zeros(3), zeta_dd=np.zeros(3),
            q=lv.q.copy(), qd=zero12, qdd=zero12.copy(), valid=False, error=self.last_error,
        )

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
        for the strategy's parameters (only the selected strategy's are used); ``goal.*`` (the settings
        of goals, :class:`pkm_planner.goals.GoalSettings`) are not the plan's and are skipped.  Keys in ``ignore``
        (and ``use_sim_time``) are skipped, e.g. a node's own publishing parameters; any other
        unknown key is a ConfigError.
        """
        flat = flatten_params(params)
        rb = robot if robot is not None else flat.pop("robot", None)
        flat.pop("robot", None)
        if rb is None:
            raise ConfigError("planner parameters: 'robot' is required (a robot description name or path)")
        path_params = {k[5:]: v for k, v in flat.items() if k.startswith("path.")}
        path = PosePath.from_params(path_params) if path_params else paper_path()
        name = flat.get("strategy", "none")
        if name not in strategy_names():
            raise ConfigError(f"parameter 'strategy' has value {name!r}; valid: one of {strategy_names()}")
        sp = strategy_parameters(flat, name)
        branches = flat.get("branches")
        if branches is not None and len(branches) == 0:
            branches = None
        known_prefixes = tuple(f"{n}." for n in strategy_names()) + ("path.", "goal.")  # goal.*: pkm_planner.goals
        skip = {"strategy", "branches", "use_sim_time", *ignore}
        unknown = [k for k in flat if not k.startswith(known_prefixes) and k not in skip]
        if unknown:
            raise ConfigError(f"planner parameters: unknown key(s) {sorted(unknown)}")
        return cls(rb, path, name, branches, sp)


def _compiled_setpoints(robot: RobotDescription) -> tuple | None:
    """(pkm_sim.compiled.study_loop.plan_setpoints, a workspace of ``robot``, the stroke's lower and upper ends)
    for :meth:`Planner.setpoints`; None where numba cannot be imported."""
    try:
        from pkm_sim.compiled import study_loop as fast_loop
        from pkm_sim.compiled.layout import pack_params
    except ImportError:
        return None
    lim = np.asarray(robot.zeta_limits, dtype=float)
    return (fast_loop.plan_setpoints, pack_params(robot), np.ascontiguousarray(lim[:, 0]),
            np.ascontiguousarray(lim[:, 1]))


class GridSetpoints:
    """The plan on the control grid t_k = k ``dt_ns`` 1e-9 s, computed in aligned chunks
    [j GRID_CHUNK, (j + 1) GRID_CHUNK) by :meth:`Planner.setpoints` and kept until passed.

    The planner node and the ROS-free loop (:mod:`pkm_tools.experiment.runs`) both take their
    setpoints from here, so both get the same floats bit for bit.  Ask for non-decreasing k
    (the strategy integrates forward); :meth:`clear` after a reset of the planner.
    """

    def __init__(self, planner: Planner, dt_ns: int, chunk: int = GRID_CHUNK) -> None:
        if int(dt_ns) < 1:
            raise ValueError(f"parameter 'dt_ns' has value {dt_ns!r}; valid: a period >= 1 ns")
        if int(chunk) < 1:
            raise ValueError(f"parameter 'chunk' has value {chunk!r}; valid: >= 1 grid points")
        self.planner = planner
        self.dt_ns = int(dt_ns)
        self.chunk = int(chunk)
        self._sp: dict[int, Setpoint] = {}
        self._first = -1  # a plan changed here (replan_from): its chunk is computed from here

    def clear(self) -> None:
        self._sp.clear()
        self._first = -1

    def replan_from(self, k: int) -> None:
        """The plan changed from grid index ``k`` on: forget the setpoints computed from there; the
        chunk holding k is computed again from k (the points before it stay as they were), later
        chunks whole."""
        for j in [j for j in self._sp if j >= k]:
            del self._sp[j]
        self._first = int(k)

    def chunk_end(self, k: int) -> int:
        """The last grid index of the chunk holding k."""
        return (k // self.chunk + 1) * self.chunk - 1

    def get(self, k: int) -> Setpoint:
        """The setpoint of grid index k (its chunk computed on first use)."""
        sp = self._sp.get(k)
        if sp is None:
            k0 = (k // self.chunk) * self.chunk
            if k0 <= self._first <= k:
                k0 = self._first
            ks = range(k0, (k // self.chunk + 1) * self.chunk)
            sps = self.planner.setpoints([kk * self.dt_ns * 1e-9 for kk in ks])
            for j in [j for j in self._sp if j < k0]:
                del self._sp[j]
            self._sp.update(zip(ks, sps))
            sp = self._sp[k]
        return sp


def unreachable_reason(planner: Planner, samples_per_move: int = 25, zeta_samples: int = 33) -> str | None:
    """Why the planned path leaves the workspace (None if every sampled pose is reachable).

    Poses are sampled along every move (straight lines in (x, y, alpha)), ``samples_per_move`` per
    move.  With strategy ``none`` or ``fixed`` the chains use that zeta; otherwise a chain passes if
    some slider position within its stroke (``zeta_samples`` of them) reaches the pose (the chains
    are independent given the pose): the discriminant of eq. 4 (:func:`pkm_sim.kinematics.ik_discriminant`)
    is >= 0 there.
    The planner node checks a configured or changed plan with it.
    """
    robot = planner.robot
    path = planner.path
    P = path.poses
    poses = [P[0]]
    for k in range(P.shape[0] - 1):
        s = np.linspace(0.0, 1.0, samples_per_move)[1:]
        poses.extend(P[k] + si * (P[k + 1] - P[k]) for si in s)
    X = np.array(poses)  # (N, 3)
    strat = planner.strategy
    if planner.strategy_name in ("none", "fixed"):
        zs = np.asarray(getattr(strat, "zeta", np.zeros(3)), dtype=float)[None, :]  # (1, 3)
    else:
        zs = stroke_samples(robot, zeta_samples)
    bad = unreachable_chains(robot, X, zs)
    if not bad.any():
        return None
    n, i = np.argwhere(bad)[0]
    x = X[n]
    how = "with zeta = " + str(zs[0].tolist()) + " m" if zs.shape[0] == 1 else "at any slider position in its stroke"
    return (f"the planned pose (x = {x[0]:.4f} m, y = {x[1]:.4f} m, alpha = {x[2]:.4f} rad) is unreachable for chain "
            f"{i + 1} {how} ({int(bad.any(axis=1).sum())} of {X.shape[0]} sampled poses of the path are)")


def stroke_samples(robot: RobotDescription, n: int = 33) -> np.ndarray:
    """(n, 3) m: slider positions spread over each chain's stroke (the candidates of a reach check)."""
    lim = robot.zeta_limits
    return np.stack([np.linspace(lim[i, 0], lim[i, 1], n) for i in range(3)], axis=1)


def unreachable_chains(robot: RobotDescription, X: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """(N, 3) bool: chain i cannot reach pose X[n] ((N, 3), m, m, rad) at any of the slider vectors
    ``zs`` ((Z, 3) m): the discriminant of eq. 4 (:func:`pkm_sim.kinematics.ik_discriminant`) is
    negative at every one of them (the chains are independent given the pose)."""
    from pkm_sim import kinematics as kin

    ok_any = np.zeros((X.shape[0], 3), dtype=bool)
    for z in zs:
        rho = kin.rho(robot, X, np.broadcast_to(z, X.shape), check_stroke=False)  # (N, 3, 2)
        ok_any |= kin.ik_discriminant(*kin.ik_coefficients(robot, rho)) >= 0.0  # eq. 4 has a root
    return ~ok_any


def strategy_parameters(flat: Mapping[str, Any], name: str) -> dict[str, Any]:
    """The parameters of strategy ``name`` among flat planner parameters (``gradient.gain`` -> ``gain``)."""
    return {k[len(name) + 1:]: _plain(v) for k, v in flat.items() if k.startswith(name + ".")}


def _plain(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return [float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else x for x in v]
    return v


def load_planner_params(path: str | Path, node: str = "/planner") -> dict[str, Any]:
    """The parameters of a planner parameter file (``config/planner.yaml``) for node ``node``, flattened."""
    return load_node_parameters(path, node, "planner parameter file")
