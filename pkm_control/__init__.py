"""pkm_control: the ROS-free controller core, and its ROS adapter in :mod:`.ros`.

* :mod:`.pid`: a vectorised discrete PID with control_toolbox semantics.
* :mod:`.controller`: per-actuator PID with Table 3 gains, angle wrapping, optional
  inverse-dynamics feed-forward and effort saturation.
* :mod:`.answer_policy`: how a state is answered (the active setpoint source, the setpoint limited
  to the robot, no non-finite effort), what the controller node wraps.
* :mod:`.trajectory_input`: trajectory_msgs/JointTrajectory sampled on the control grid (the
  controller's setpoints from a planner of your own).
"""
from .controller import (
    DEFAULT_CONTROL_PERIOD,
    STABLE_1KHZ_GAINS,
    TABLE3_LINEAR,
    TABLE3_ROTARY,
    ActuatorGains,
    Controller,
    ControllerConfig,
    ControllerDiagnostics,
    load_controller_config,
    wrap_angle,
)
from .pid import ANTIWINDUP_STRATEGIES, PidGains, VectorPid

__all__ = [
    "ANTIWINDUP_STRATEGIES", "ActuatorGains", "Controller", "ControllerConfig", "ControllerDiagnostics",
    "DEFAULT_CONTROL_PERIOD", "PidGains", "STABLE_1KHZ_GAINS", "TABLE3_LINEAR", "TABLE3_ROTARY",
    "VectorPid", "load_controller_config", "wrap_angle",
]
