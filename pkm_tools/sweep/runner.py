"""One run and one task (a chunk of runs) of a study.

A run is the lockstep closed loop of the paper runs (planner, controller, simulator) with the run's
path, gains and simulated model, and its row is the experiment's per-run metrics
(:func:`pkm_tools.experiment.summary.run_summary`) next to the run's parameters.  Two loops give it
(:data:`LOOPS`):

* ``compiled`` (the default): :func:`pkm_tools.sweep.compiled.run_compiled`, the whole run and its
  metrics in one compiled call (:func:`pkm_sim.compiled.study_loop.study_loop`);
* ``python``: :func:`pkm_tools.experiment.runs.run_core`, the readable loop of the experiment
  (planner core, controller core, the compiled stepper one period at a time), then
  :func:`~pkm_tools.experiment.summary.run_summary` on its record: the reference the compiled loop
  is tested against (``tests/tools/test_sweep.py``).
"""
from __future__ import annotations

import math
import time
from typing import Any, Sequence

from pkm_sim.errors import ConfigError

from .study import RunParams, Study, nominal_robot, perturbed_robot

__all__ = ["METRIC_COLUMNS", "LOOPS", "run_one", "run_chunk", "controller_overrides", "planner_overrides"]

#: The loops that run a study's runs (``pkm sweep --loop``), the default first.
LOOPS: tuple[str, ...] = ("compiled", "python")

#: Per-run metrics kept from :func:`pkm_tools.experiment.summary.run_summary` (units in the names).  Of the
#: motion's singularity measures, ``min_type1_indicator`` is the type-I indicator from the rank of B
#: (:func:`pkm_sim.kinematics.type1_indicator`: zero where a row of B vanishes) and ``min_leg_reach`` the leg
#: reach measure min |sin(beta_i - theta_i)| (:func:`pkm_sim.kinematics.leg_reach_indicator`: zero where a
#: leg is stretched or folded; the same as the type-I indicator for a chain without an active slider).
METRIC_COLUMNS: tuple[str, ...] = (
    "completed", "peak_position_error_m", "peak_orientation_error_rad", "final_position_error_m",
    "final_orientation_error_rad", "peak_torque_Nm", "peak_force_N", "peak_id_torque_Nm", "peak_id_force_N",
    "min_type2_margin", "t_min_type2_margin_s", "final_type2_margin", "t_type2_crossing_s", "min_type2_margin_plan",
    "t_type2_crossing_plan_s", "final_actuator_error_rad", "final_actuator_error_m", "assembly_mode_changed",
    "min_type1_indicator", "min_leg_reach", "peak_carriage_speed_m_s", "peak_carriage_acceleration_m_s2", "zeta_min_m",
    "zeta_max_m", "saturated_steps", "max_constraint_residual_m", "duration_s", "control_period_s", "final_time_s", "n_steps",
    "error", "wall_time_s",
)
#: Derived columns: did the plan / the actual state cross a type-II singularity (det(A) changed sign)?
DERIVED_COLUMNS: tuple[str, ...] = ("crossed_plan", "crossed_actual")


def controller_overrides(study: Study, pid_scale: float) -> dict[str, Any]:
    """Controller parameters of a run: the study's ``pid.params`` then every P, I, D times ``pid_scale``."""
    from pkm_tools.experiment.runs import default_controller_config

    cfg = default_controller_config().with_params(study.pid_params)
    out = dict(study.pid_params)
    if pid_scale != 1.0:
        for kind in ("rotary", "linear"):
            g = getattr(cfg, kind)
            for k in ("p", "i", "d"):
                out[f"{kind}.{k}"] = getattr(g, k) * pid_scale
    return out


def planner_overrides(study: Study, p: RunParams) -> dict[str, Any]:
    """The planner parameters of a run: the study's, the run's move, and (for the optimised profile,
    unless the study sets them) the closed loop the profile is made robust to: the run's disturbance
    wrench and its P gains (:class:`pkm_planner.optimized.OptimizerOptions`, design_wrench and
    design_stiffness)."""
    out = dict(study.planner_params)
    if p.planner == "optimized":
        from pkm_tools.experiment.runs import default_controller_config

        cfg = default_controller_config().with_params(controller_overrides(study, p.pid_scale))
        out.setdefault("optimized.design_wrench", [float(v) for v in p.wrench])
        out.setdefault("optimized.design_stiffness", [float(cfg.rotary.p), float(cfg.linear.p)])
    if p.move_start is not None:
        out.update({"path.poses": [*p.move_start, *p.move_end], "path.durations": [p.move_time],
                    "path.holds": [0.0, p.hold], "path.start_time": 0.0})
    return out


def _python_loop(spec: Any, robot: Any, **kw: Any) -> dict[str, Any]:
    from pkm_tools.experiment.runs import run_core
    from pkm_tools.experiment.summary import run_summary

    return run_summary(spec, robot, run_core(spec, progress=None, robot=robot, **kw))


def run_one(study: Study, p: RunParams, loop: str = "compiled") -> dict[str, Any]:
    """The table row of one run: its parameters and its metrics (SI, rad; None where undefined), by
    the loop ``loop`` (:data:`LOOPS`)."""
    from .compiled import compiled_loop_available, run_compiled

    if loop not in LOOPS:
        raise ConfigError(f"parameter 'loop' has value {loop!r}; valid: one of {list(LOOPS)}")
    t0 = time.perf_counter()
    spec = study.spec(p)
    robot = nominal_robot(p.configuration)
    row = p.columns()
    if loop == "compiled" and not compiled_loop_available(spec):
        loop = "python"
    run = run_compiled if loop == "compiled" else _python_loop
    try:
        entry = run(spec, robot, sim_robot=perturbed_robot(robot, p), planner_params=planner_overrides(study, p),
                    controller_params=controller_overrides(study, p.pid_scale))
        for k in METRIC_COLUMNS:
            row[k] = entry.get(k)
    except (ConfigError, ValueError, ArithmeticError, RuntimeError) as exc:  # a planner that cannot start, say
        row.update({k: None for k in METRIC_COLUMNS})
        row["completed"] = False
        row["error"] = f"{type(exc).__name__}: {exc}"
    ran = row.get("n_steps") is not None  # None: the run could not start (no plan, no motion to judge)
    row["crossed_plan"] = row.get("t_type2_crossing_plan_s") is not None if ran else None
    row["crossed_actual"] = row.get("t_type2_crossing_s") is not None if ran else None
    row["error"] = row.get("error") or ""
    row["wall_time_s"] = time.perf_counter() - t0
    for k, v in row.items():  # no NaN in the table: None (null) where undefined
        if isinstance(v, float) and not math.isfinite(v):
            row[k] = None
    return row


def run_chunk(study: Study, runs: Sequence[int], loop: str = "compiled") -> list[dict[str, Any]]:
    """The rows of the runs ``runs`` (a task) by the loop ``loop``; the draws of a sample are made once
    per task."""
    rows, draws = [], {}
    for r in runs:
        sample = int(r) // len(study.combinations)
        if sample not in draws:
            draws = {sample: study.draws(sample)}
        rows.append(run_one(study, study.run(int(r), draws[sample]), loop))
    return rows
