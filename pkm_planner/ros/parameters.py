"""The planner node's parameter table (data: :class:`~pkm_ros.param_spec.ParamSpec` rows), its
defaults from config/planner.yaml where it has them."""
from __future__ import annotations

import dataclasses
from typing import Any

from rcl_interfaces.msg import ParameterType

from pkm_ros.param_spec import ParamSpec

from ..goal_types import GoalSettings
from ..moves import MoveLimits
from ..gradient_flow import GradientFlow
from ..redundancy import strategy_names
from ..trajectory import paper_path

__all__ = ["planner_parameters"]

_DA = ParameterType.PARAMETER_DOUBLE_ARRAY
_IA = ParameterType.PARAMETER_INTEGER_ARRAY

_GRADIENT_DOC = {
    "measure": "type-II margin in phi: det = |det A|/(l3^3 h), log_det = its log (a barrier), sigma = sigma_min of "
               "normalised A (unit-free)",
    "margin_target": "unit-free; > 0: the margin term acts only while the margin is below it (not with log_det)",
    "weight_type2": "unit-free weight of the margin term of phi",
    "weight_leg_reach": "unit-free weight of the reach penalty (legs near stretched/folded)",
    "leg_reach_threshold": "unit-free leg reach measure |sin(beta_i - theta_i)| below which the reach factor and penalty act",
    "gain": "m^2/s^2, k_phi in zeta'' = k_phi grad phi + Gamma (eq. 22)",
    "damping": "1/s, Gamma damping -c zeta'",
    "stroke_margin": "m, width of the end-of-stroke zone at each end",
    "stroke_stiffness": "1/s^2, spring in the end-of-stroke zone",
    "stroke_damping": "1/s, damper in the end-of-stroke zone",
    "max_acceleration": "m/s^2, bound on |zeta''| (0 = none)",
    "step": "s, fixed integration step of eq. 22",
    "gradient": "analytic or central_difference",
    "fd_step": "m, central-difference step",
    "initial_zeta": "m, slider start positions (the simulator should start there)",
    "settle_time": "s, > 0: first run the flow at the frozen start pose and start where it settles",
    "preview_time": "s, phi also looks at the planned pose this far ahead",
}


def _yaml_defaults() -> dict[str, Any]:
    """config/planner.yaml flattened (the node's defaults), or {} where it is not installed."""
    try:
        from pkm_sim.robot import robots_dir

        from ..setpoints import load_planner_params

        f = robots_dir().parent / "planner.yaml"
        return load_planner_params(f) if f.exists() else {}
    except Exception:  # noqa: BLE001 - fall back to the core's defaults
        return {}


def _like(default: Any, value: Any) -> Any:
    """``value`` with the element type of ``default`` (a YAML 0 for a float parameter is 0.0)."""
    if isinstance(default, bool) or value is None:
        return value
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, (list, tuple)) and isinstance(value, (list, tuple)) and default:
        return [_like(default[0], v) for v in value]
    return value


def planner_parameters() -> tuple[ParamSpec, ...]:
    """Parameters of the planner node; defaults from config/planner.yaml where it has them."""
    specs = _planner_specs()
    y = _yaml_defaults()
    return tuple(dataclasses.replace(s, default=_like(s.default, y[s.name])) if s.name in y and y[s.name] is not None
                 and not (isinstance(y[s.name], list) and not y[s.name]) else s for s in specs)


def _planner_specs() -> tuple[ParamSpec, ...]:
    pp = paper_path().to_params()
    specs = [
        ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
                  names_file=True),
        ParamSpec("branches", [1, 1, 1], "IK working mode per chain (+1/-1); [] = the robot's default", lo=-1, hi=1,
                  ptype=_IA, dynamic=True),
        ParamSpec("path.poses", pp["poses"], "flat [x0 y0 alpha0 x1 y1 alpha1 ...] (m, m, rad): the poses of the "
                  "pick-and-place path", ptype=_DA, dynamic=True),
        ParamSpec("path.durations", pp["durations"], "s, one per move (rest-to-rest quintic, straight line in "
                  "(x, y, alpha))", ptype=_DA, dynamic=True),
        ParamSpec("path.holds", pp["holds"], "s, rest at each pose before the next move (the last: final hold)",
                  ptype=_DA, dynamic=True),
        ParamSpec("path.start_time", pp["start_time"], "s of sim time at which the path starts", lo=0.0, hi=1e9,
                  dynamic=True),
        ParamSpec("strategy", "gradient", "redundancy strategy for zeta(t)", choices=tuple(strategy_names()),
                  dynamic=True),
        ParamSpec("fixed.zeta", [0.100, -0.050, 0.020], "m, slider positions held by strategy 'fixed' "
                  "(locked chains ignored)", length=3, dynamic=True),
        ParamSpec("control_period", 0.0002, "s, the simulator's control period: setpoints are published on the "
                  "grid k * control_period; a whole number of ns", lo=1e-6, hi=0.1),
        ParamSpec("lookahead_steps", 20, "setpoints published ahead of the clock, in control periods", lo=0,
                  hi=10000),
        ParamSpec("frame_id", "world", "frame of the planned pose"),
        ParamSpec("qos_depth", 200, "keep-last depth of the published topics (>= lookahead_steps)", lo=1, hi=100000),
    ]
    lim, gs = MoveLimits(), GoalSettings()
    specs += [ParamSpec(f"goal.{name}", float(v), doc, lo=lo, hi=1e6, dynamic=True) for name, v, doc, lo in (
        ("linear_speed", lim.linear_speed, "m/s, peak |(x', y')| of a move planned for a goal", 1e-6),
        ("linear_acceleration", lim.linear_acceleration, "m/s^2, peak |(x'', y'')| of a goal's move", 1e-6),
        ("angular_speed", lim.angular_speed, "rad/s, peak |alpha'| of a goal's move", 1e-6),
        ("angular_acceleration", lim.angular_acceleration, "rad/s^2, peak |alpha''| of a goal's move", 1e-6),
        ("stop_time", lim.stop_time, "s, the longest a cancel takes to bring the platform to rest", 1e-3),
        ("feedback_rate", gs.feedback_rate, "Hz of sim time, goal feedback (pkm/move_to, pkm/goal_progress)", 1e-3),
        ("position_tolerance", gs.position_tolerance, "m, |(x, y)| error below which a goal has succeeded", 1e-9),
        ("orientation_tolerance", gs.orientation_tolerance, "rad, |alpha| error below which a goal has succeeded",
         1e-9),
        ("settle_time", gs.settle_time, "s of sim time after the planned end within which the pose must settle",
         1e-6),
        ("max_delay", gs.max_delay, "s, a goal stamped further ahead of the sim time starts at once (a wall-clock "
         "stamp)", 1e-3))]
    specs.append(ParamSpec("goal.measure_from_start", False, "read joint_states (the measured pose and margin of a "
                           "goal's feedback and result) from the start; false: from the first goal on (one reader less "
                           "per period until then; the first goal's feedback may miss the states before the reader is "
                           "matched)"))
    for k, v in GradientFlow.DEFAULTS.items():
        if isinstance(v, tuple):
            v = [float(x) for x in v]
        specs.append(ParamSpec(f"gradient.{k}", v, _GRADIENT_DOC.get(k, "see pkm_planner.gradient_flow.GradientFlow"),
                               choices=(("det", "log_det", "sigma") if k == "measure" else
                                        ("analytic", "central_difference") if k == "gradient" else None),
                               length=3 if k == "initial_zeta" else None, dynamic=True))
    try:
        from ..optimized import OptimizerOptions

        for f in dataclasses.fields(OptimizerOptions):
            doc = "see pkm_planner.optimized.OptimizerOptions (SI units)"
            default = [float(x) for x in f.default] if isinstance(f.default, tuple) else f.default
            specs.append(ParamSpec(f"optimized.{f.name}", default, doc, dynamic=True))
        specs.append(ParamSpec("optimized.start_zeta", None, "m, (3,) start of the optimised profile; unset/[]: "
                               "optimised too", ptype=_DA, dynamic=True))
        specs.append(ParamSpec("optimized.cache_dir", "default", "profile cache: 'default', '' (none) or a folder",
                               names_file=True))
    except ImportError:  # the optional strategy module is absent
        pass
    return tuple(specs)
