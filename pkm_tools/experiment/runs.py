"""One run of the experiment, on the ROS-free core (``--no-ros``) or through the node set.

The ROS-free loop mirrors the lockstep protocol of ``docs/architecture.md`` step
by step, so that both modes call the same cores with the same arguments in the
same order (the nodes must not change the physics):

1. the simulator holds the state at t_k;
2. the planner gives the setpoint for t_k;
3. the controller, with the state and the setpoint of t_k, gives the efforts of t_k;
4. the simulator steps to t_k+1 under those efforts (held) and the wrench scheduled at t_k.
"""
from __future__ import annotations

import copy
import functools
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from pkm_control.controller import Controller, load_controller_config
from pkm_planner.setpoints import GridSetpoints, Planner, load_planner_params
from pkm_sim.errors import ConvergenceError, SingularConfigurationError, UnreachablePoseError
from pkm_sim.robot import RobotDescription, load_robot, robots_dir
from pkm_sim.sim_time import period_ns
from pkm_sim.simulator import Simulator

from .record import RunRecord
from .spec import RunSpec

__all__ = ["run_core", "make_planner", "make_controller", "make_simulator", "Progress"]

Progress = Callable[[str], None]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def planner_config_path() -> Path:
    """``config/planner.yaml``: the planner node's default parameters, used by both modes."""
    return robots_dir().parent / "planner.yaml"


@functools.lru_cache(maxsize=None)
def _default_planner_params(path: str) -> dict[str, Any]:
    return load_planner_params(path)


@functools.lru_cache(maxsize=None)
def default_controller_config(path: str | None = None):
    """``config/controller.yaml`` (the controller node's defaults: Table 3 gains), parsed once per process."""
    cfg, _ = load_controller_config(path or robots_dir().parent / "controller.yaml")
    return cfg


def planner_parameters(spec: RunSpec, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The planner parameters of the run: ``config/planner.yaml`` (the node's defaults) with the
    run's robot, strategy and fixed zeta (locked chains ignore their entry), then ``overrides``
    (flat keys such as ``path.poses``, as :meth:`Planner.from_params` takes them)."""
    params = copy.deepcopy(_default_planner_params(str(planner_config_path())))
    params["robot"] = spec.configuration
    params["strategy"] = spec.planner
    params["fixed.zeta"] = [float(z) for z in spec.fixed_zeta]
    params.update(overrides or {})
    return params


def make_planner(spec: RunSpec, robot: RobotDescription, overrides: Mapping[str, Any] | None = None) -> Planner:
    """The planner core of the run (what the planner node wraps), reset at the path's start."""
    ensure_strategies()
    return Planner.from_params(planner_parameters(spec, overrides), robot=robot)


def ensure_strategies() -> list[str]:
    """Register every strategy the planner package provides (``optimized`` lives in its own
    module) and return the registered names."""
    from pkm_planner import redundancy

    try:
        import pkm_planner.optimized  # noqa: F401  (registers "optimized")
    except ImportError:
        pass
    return redundancy.strategy_names()


def make_controller(spec: RunSpec, robot: RobotDescription, overrides: Mapping[str, Any] | None = None) -> Controller:
    """The controller core with ``config/controller.yaml`` (the node's defaults: Table 3 gains), the
    run's period and feed-forward, then ``overrides`` (flat keys such as ``rotary.p``)."""
    cfg = default_controller_config().with_params(
        {"feedforward": bool(spec.feedforward), "control_period": float(spec.control_period), **(overrides or {})})
    return Controller(robot, cfg)


def make_simulator(spec: RunSpec, robot: RobotDescription) -> Simulator:
    """The simulator core as the simulator node builds it (step = control_period in whole ns)."""
    kw = {} if spec.integrator is None else {"integrator": spec.integrator}
    return Simulator(robot, dt=period_ns("control_period", spec.control_period) * 1e-9, **kw)


class _Buffers:
    def __init__(self, n: int) -> None:
        self.t = np.full(n + 1, np.nan)
        self.q = np.full((n + 1, 12), np.nan)
        self.qd = np.full((n + 1, 12), np.nan)
        self.margin = np.full(n + 1, np.nan)
        self.det = np.full(n + 1, np.nan)
        self.res = np.full(n + 1, np.nan)
        self.sp_pos = np.full((n, 6), np.nan)
        self.sp_vel = np.full((n, 6), np.nan)
        self.sp_acc = np.full((n, 6), np.nan)
        self.pq = np.full((n, 12), np.nan)
        self.pqd = np.full((n, 12), np.nan)
        self.pqdd = np.full((n, 12), np.nan)
        self.effort = np.full((n, 6), np.nan)
        self.wrench = np.full((n, 3), np.nan)
        self.sat = np.zeros((n, 6), dtype=bool)

    def state(self, k: int, t: float, s) -> None:
        self.t[k] = t
        self.q[k] = s.q
        self.qd[k] = s.qd
        self.margin[k] = s.type2_margin
        self.det[k] = s.det_A_normalized
        self.res[k] = s.constraint_residual

    def record(self, name: str, mode: str, n_states: int, path, completed: bool, error: str, wall: float,
               notes: list[str]) -> RunRecord:
        ns, nc = n_states, max(n_states - 1, 0)
        t = self.t[:ns]
        pose_d = np.array([path.evaluate(float(tk))[0] for tk in t]).reshape(ns, 3)
        return RunRecord(
            name=name, mode=mode, t=t, q=self.q[:ns], qd=self.qd[:ns], pose=self.q[:ns, 9:12].copy(),
            pose_desired=pose_d, type2_margin=self.margin[:ns], det_A_normalized=self.det[:ns],
            constraint_residual=self.res[:ns], setpoint_position=self.sp_pos[:nc], setpoint_velocity=self.sp_vel[:nc],
            setpoint_acceleration=self.sp_acc[:nc], plan_q=self.pq[:nc], plan_qd=self.pqd[:nc],
            plan_qdd=self.pqdd[:nc], effort=self.effort[:nc], wrench=self.wrench[:nc], saturated=self.sat[:nc],
            completed=completed, error=error, wall_time_s=wall, notes=notes,
        )


def run_core(spec: RunSpec, *, progress: Progress | None = _stderr, robot: RobotDescription | None = None,
             sim_robot: RobotDescription | None = None, planner_params: Mapping[str, Any] | None = None,
             controller_params: Mapping[str, Any] | None = None) -> RunRecord:
    """Run ``spec`` on the ROS-free cores (simulator, planner, controller) in lockstep order.

    Times as the nodes have them: the step is ``dt_ns`` integer nanoseconds (the simulator
    node's ``control_period``), state k is stamped ``k dt_ns`` and the planner is asked for
    ``t = k dt_ns 1e-9`` s; the wrench is the one scheduled at that stamp.

    For design studies (``pkm sweep``): ``robot`` is the model of planner and controller (default
    the bundled description of ``spec.configuration``), ``sim_robot`` the simulated robot (default
    the same: a perturbed copy models a model error); ``planner_params`` / ``controller_params``
    override the nodes' default parameters (e.g. ``path.poses``, ``rotary.p``).
    """
    t_wall = time.perf_counter()
    robot = load_robot(spec.configuration) if robot is None else robot
    planner = make_planner(spec, robot, planner_params)
    path = planner.path
    controller = make_controller(spec, robot, controller_params)
    sim = make_simulator(spec, robot if sim_robot is None else sim_robot)
    dt_ns = period_ns("control_period", spec.control_period)
    n = spec.n_steps
    buf = _Buffers(n)
    sp = planner.setpoint(path.start_time)
    state = sim.reset(sp.pose, sp.zeta, planner.branches)
    buf.state(0, 0.0, state)
    completed, error, k = True, "", 0
    n_invalid, first_invalid = 0, None
    report_every = max(n // 4, 1)
    grid = GridSetpoints(planner, dt_ns)  # the planner node's batches, so both modes get the same floats
    try:
        for k in range(n):
            t_ns = k * dt_ns
            t_k = t_ns * 1e-9
            sp = grid.get(k)
            effort = controller.step(sp.position, sp.velocity, state.actuator_position, state.actuator_velocity,
                                     sp.q, sp.qd, sp.qdd)
            wrench = spec.disturbance_at(t_k)
            buf.sp_pos[k], buf.sp_vel[k], buf.sp_acc[k] = sp.position, sp.velocity, sp.acceleration
            buf.pq[k], buf.pqd[k], buf.pqdd[k] = sp.q, sp.qd, sp.qdd
            buf.effort[k], buf.wrench[k] = effort, wrench
            buf.sat[k] = controller.diagnostics.saturated
            if not sp.valid:
                n_invalid += 1
                first_invalid = t_k if first_invalid is None else first_invalid
            state = sim.step(effort, wrench)
            buf.state(k + 1, (k + 1) * dt_ns * 1e-9, state)
            if progress and (k + 1) % report_every == 0:
                progress(f"  {spec.name} [core] t = {state.t:.3f} s ({time.perf_counter() - t_wall:.1f} s wall)")
        k = n
    except (ConvergenceError, UnreachablePoseError, SingularConfigurationError, ValueError, FloatingPointError,
            np.linalg.LinAlgError) as exc:
        completed, error = False, f"{type(exc).__name__} at t = {k * dt_ns * 1e-9:.6f} s: {exc}"
        if progress:
            progress(f"  {spec.name} [core] stopped: {error[:200]}")
    notes = planner_notes(planner, n_invalid, first_invalid, spec.control_period)
    rec = buf.record(spec.name, "core", k + 1, path, completed, error, time.perf_counter() - t_wall, notes)
    rec.planner_params = dict(planner.strategy.params())
    return rec


def planner_notes(planner: Planner, n_invalid: int, first_invalid: float | None, dt: float) -> list[str]:
    """What the planner had to give up on, in words (for the summary); ``first_invalid`` in s."""
    notes = []
    if n_invalid:
        notes.append(f"planner: the planned pose was unreachable (or type-I singular) for {n_invalid} control "
                     f"periods ({n_invalid * dt:.4f} s) from t = {first_invalid:.6f} s; the last valid setpoint "
                     "was held")
    hits = getattr(planner.strategy, "stroke_hits", 0)
    if hits:
        notes.append(f"planner: a slider reached the end of its stroke in {hits} integration steps")
    return notes
