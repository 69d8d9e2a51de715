"""The controller node's parameter table (data: :class:`~pkm_ros.param_spec.ParamSpec` rows),
its defaults from config/controller.yaml."""
from __future__ import annotations

from pkm_ros.param_spec import REALTIME_PRIORITY, ParamSpec

from ..answer_policy import SETPOINT_SOURCES
from ..controller import DERIVATIVE_SOURCES, ControllerConfig
from ..pid import ANTIWINDUP_STRATEGIES

__all__ = ["CONTROLLER_PARAMETERS", "NODE_PARAMETERS"]

_GAIN_DOC = {
    "p": ("N m/rad", "N/m", "proportional gain"),
    "i": ("N m/(rad s)", "N/(m s)", "integral gain"),
    "d": ("N m s/rad", "N s/m", "derivative gain"),
    "i_clamp_min": ("N m", "N", "lower bound of the integral term"),
    "i_clamp_max": ("N m", "N", "upper bound of the integral term"),
    "u_clamp_min": ("N m", "N", "lower bound of the PID command (the total is also clamped to the robot's limits)"),
    "u_clamp_max": ("N m", "N", "upper bound of the PID command"),
    "tracking_time_constant": ("s", "s", "back-calculation anti-windup time constant (0 = sqrt(d / i))"),
    "derivative_filter_time_constant": ("s", "s", "first-order filter on the derivative term (0 = none)"),
    "error_deadband": ("rad", "m", "errors smaller in magnitude do not integrate (the integral term is held; 0 = off)"),
}


def _default_config() -> ControllerConfig:
    """config/controller.yaml (the node's defaults), or the core's defaults where it is not installed."""
    try:
        from pkm_sim.robot import robots_dir

        from ..controller import load_controller_config

        f = robots_dir().parent / "controller.yaml"
        if f.exists():
            return load_controller_config(f)[0]
    except Exception:  # noqa: BLE001
        pass
    return ControllerConfig()


def _controller_specs() -> tuple[ParamSpec, ...]:
    d = _default_config()
    specs = [
        ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
                  names_file=True),
        ParamSpec("control_period", d.control_period, "s, PID sampling period = the simulator's control period "
                  "(Table 3 gains need <= 0.5 ms); a whole number of ns", lo=1e-6, hi=0.1),
        ParamSpec("feedforward", bool(d.feedforward), "add the inverse dynamics of the planned (q, qd, qdd) "
                  "(no external wrench)", dynamic=True),
        ParamSpec("derivative_source", d.derivative_source, "velocity: D on (setpoint - measured) velocity; "
                  "difference: on (e_k - e_k-1) / dt", choices=tuple(DERIVATIVE_SOURCES), dynamic=True),
        ParamSpec("qos_depth", 100, "keep-last depth of the published topics", lo=1, hi=100000),
        ParamSpec("state_decimation", 1, "publish pkm/controller_state every N steps", lo=1, hi=1000000, dynamic=True),
        ParamSpec("setpoint_source", "planner", "planner: the setpoints of pkm/setpoints; trajectory: a "
                  "trajectory_msgs/JointTrajectory on pkm/joint_trajectory (the six actuators), interpolated on the "
                  "control grid", choices=SETPOINT_SOURCES, dynamic=True),
        REALTIME_PRIORITY,
    ]
    for kind, g in (("rotary", d.rotary), ("linear", d.linear)):
        for key, (ur, ul, what) in _GAIN_DOC.items():
            unit = ur if kind == "rotary" else ul
            who = "theta_1..3" if kind == "rotary" else "zeta_1..3"
            clamp = key.endswith(("_min", "_max"))
            specs.append(ParamSpec(f"{kind}.{key}", float(getattr(g, key)), f"{unit}, {what} ({who})",
                                   lo=None if clamp else 0.0, hi=None if clamp else 1e9, dynamic=True,
                                   finite=not clamp))
        specs.append(ParamSpec(f"{kind}.antiwindup_strategy", g.antiwindup_strategy,
                               f"anti-windup strategy ({'theta_1..3' if kind == 'rotary' else 'zeta_1..3'})",
                               choices=tuple(ANTIWINDUP_STRATEGIES), dynamic=True))
    return tuple(specs)


#: Parameters of the controller node (defaults = config/controller.yaml).
CONTROLLER_PARAMETERS: tuple[ParamSpec, ...] = _controller_specs()
#: parameters of the node itself, not of the Controller
NODE_PARAMETERS = ("qos_depth", "state_decimation", "realtime_priority", "setpoint_source")
