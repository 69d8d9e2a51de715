"""One study run on the compiled closed loop (:func:`pkm_sim.compiled.study_loop.study_loop`): ``pkm sweep --loop
compiled``, the default.

The planner and the controller are built as :func:`pkm_tools.experiment.runs.run_core` builds them
(the nodes' defaults, the run's overrides); the sliders' plan is the strategy's own
(:meth:`~pkm_planner.redundancy.RedundancyStrategy.sample_many` on the control grid: the fixed
sliders, the compiled gradient flow, the optimised profile), the simulator starts where the Python
loop's does, and one compiled call runs the periods and returns the metrics of
:func:`pkm_tools.experiment.summary.run_summary`.  ``tests/tools/test_sweep.py`` runs a study both ways
and compares every metric.
"""
from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

from pkm_sim.robot import RobotDescription
from pkm_sim.sim_time import period_ns

__all__ = ["run_compiled", "compiled_loop_available"]


def compiled_loop_available(spec: Any) -> bool:
    """True if the compiled loop can run ``spec``: numba imports and the integrator has a compiled step."""
    from pkm_sim.compiled.layout import COMPILED_INTEGRATORS

    try:
        from pkm_sim.compiled import study_loop  # noqa: F401
    except ImportError as exc:
        from pkm_sim.compiled.fallback import warn_numpy_fallback

        warn_numpy_fallback("study_loop", exc)
        return False
    return (spec.integrator or COMPILED_INTEGRATORS[0]) in COMPILED_INTEGRATORS


def _disturbance_factors(spec: Any, n: int, dt_ns: int) -> np.ndarray:
    """Per control period k, the factor of the disturbance wrench held over it (RunSpec.disturbance_at
    at t_k = k dt_ns 1e-9 s, in integer ns)."""
    from pkm_sim.disturbance import Disturbance

    d = Disturbance.from_seconds(0, spec.disturbance_wrench, spec.disturbance_start, spec.disturbance_duration)
    t_ns = np.round(np.arange(n) * dt_ns * 1e-9 * 1e9).astype(np.int64)
    on = t_ns >= d.start_ns
    if d.duration_ns is not None:
        on &= t_ns < d.start_ns + d.duration_ns
    return on.astype(float)


def _gains(controller: Any) -> tuple[np.ndarray, np.ndarray]:
    """The gains table of :func:`pkm_sim.compiled.study_loop.study_loop` (6, 10) and the anti-windup codes (6,)."""
    from pkm_control.pid import ANTIWINDUP_STRATEGIES
    from pkm_sim.compiled.study_loop import GAIN_FIELDS

    pid = controller.pid
    g = pid.gains
    cols = {"tracking_inverse": pid.tracking_inverse, "filter_factor": pid.filter_factor}
    table = np.column_stack([cols[f] if f in cols else getattr(g, f) for f in GAIN_FIELDS]).astype(float)
    return np.ascontiguousarray(table), np.array([ANTIWINDUP_STRATEGIES.index(a) for a in g.strategies()], dtype=np.int64)


def run_compiled(spec: Any, robot: RobotDescription, sim_robot: RobotDescription | None = None,
                 planner_params: Mapping[str, Any] | None = None,
                 controller_params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metrics of one run (the keys of :func:`pkm_tools.experiment.summary.run_summary`'s entry
    that a study keeps, :data:`pkm_tools.sweep.runner.METRIC_COLUMNS`), on the compiled loop.

    ``robot`` is the model of planner and controller, ``sim_robot`` the simulated robot (default the
    same); ``planner_params`` / ``controller_params`` override the nodes' defaults.  A planner that
    cannot start raises as in the Python loop (UnreachablePoseError, ConfigError)."""
    from pkm_sim import dynamics as dy
    from pkm_sim.compiled.layout import STATUS_TEXT, pack_params
    from pkm_sim.compiled.study_loop import DERIVATIVE_SOURCE_CODE, M_SIZE, METRICS, study_loop
    from pkm_sim.compiled.stepper import CompiledStepper, step_failure_message
    from pkm_tools.experiment.runs import make_controller, make_planner
    from pkm_tools.experiment.summary import assembly_mode_changed

    t_wall = time.perf_counter()
    sim_robot = robot if sim_robot is None else sim_robot
    planner = make_planner(spec, robot, planner_params)
    controller = make_controller(spec, robot, controller_params)
    path = planner.path
    dt_ns = period_ns("control_period", spec.control_period)
    n = spec.n_steps
    ts = np.arange(n) * dt_ns * 1e-9
    sp0 = planner.setpoint(path.start_time)  # raises where the plan cannot start, as run_core does
    Z, Zd, Zdd = (np.ascontiguousarray(a, dtype=float) for a in planner.strategy.sample_many(ts))
    stepper = CompiledStepper(sim_robot, spec.integrator or "kkt_rk4", dt_ns * 1e-9, 1)
    q0, qd0, _ = dy.complete_state(sim_robot, sp0.pose, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), sp0.zeta, (0.0, 0.0, 0.0),
                                   (0.0, 0.0, 0.0), planner.branches)
    stepper.reset(q0, qd0)
    ws = stepper.workspace()
    rows = path.compiled_rows()
    gains, aw = _gains(controller)
    cfg = controller.config
    active6 = controller.active.astype(float)
    m = np.zeros(M_SIZE)
    q_final = np.zeros(12)
    study_loop(pack_params(robot), ws, rows, np.asarray(planner.branches, dtype=float), Z, Zd, Zdd, n, dt_ns, gains, aw,
               DERIVATIVE_SOURCE_CODE[cfg.derivative_source], bool(cfg.feedforward), controller.limits.astype(float),
               active6, np.asarray(spec.disturbance_wrench, dtype=float), _disturbance_factors(spec, n, dt_ns),
               spec.id_stride, m, q_final)
    v = {name: float(m[i]) for i, name in enumerate(METRICS)}
    status = int(v["status"])
    done = int(v["n_steps"])
    error = ""
    if status:
        t_fail = done * dt_ns * 1e-9
        text = STATUS_TEXT.get(status, str(status)) if status != 7 else "no valid setpoint"
        error = f"ConvergenceError at t = {t_fail:.6f} s: " + step_failure_message(stepper, "step", t_fail, text)
    final_pose = q_final[9:12]
    desired = path.evaluate(done * dt_ns * 1e-9)[0]
    changed, _ = assembly_mode_changed(robot, q_final, final_pose, desired, count=False)
    out: dict[str, Any] = {k: (None if not math.isfinite(x) else x) for k, x in v.items()
                           if k not in ("status", "invalid_steps", "t_first_invalid_s")}
    out.update({
        "completed": status == 0, "n_steps": done, "saturated_steps": int(v["saturated_steps"]),
        "assembly_mode_changed": changed, "duration_s": float(spec.duration),
        "control_period_s": float(spec.control_period), "error": error,
        "invalid_steps": int(v["invalid_steps"]), "stroke_hits": int(getattr(planner.strategy, "stroke_hits", 0)),
        "wall_time_s": time.perf_counter() - t_wall,
    })
    return out
