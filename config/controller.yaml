# Controller core parameters (pkm_control.controller.ControllerConfig), ROS 2 parameter-file
# format; "/**/controller" matches a node named controller in any namespace.  SI units, radians.  Load in Python with
# pkm_control.load_controller_config("config/controller.yaml").
#
# Per-actuator PID with control_toolbox semantics and, per group, control_toolbox's PidROS
# parameter names (<group>.p, .i, .d, .i_clamp_*, .u_clamp_*, .antiwindup_strategy,
# .tracking_time_constant, .error_deadband; docs/ros.md maps the rest).  See
# pkm_control/pid.py for the discretisation.  Error = setpoint - measured actuator position, wrapped to (-pi, pi]
# for the rotary actuators.  Gains: paper Table 3.
#
# Sampling: the Table 3 rotary D = 12.3 N m s/rad is UNSTABLE sampled at 1 kHz (the lightest
# rotary mode, about 5e-3 kg m^2, gives a per-sample factor 1 - D dt / J = -1.46); it is
# stable at 0.5 ms and shorter, hence control_period = 0.2 ms (5 kHz).
# Gains stable at 1 kHz (control_period = 0.001, used by the ROS realtime mode):
#   rotary: p 113.4, i 46.7, d 3.0   (D dt / J = 0.6 on 5e-3 kg m^2)
#   linear: p 3360.0, i 8774.0, d 218.0   (Table 3; D dt / m = 0.36 on the 0.6 kg carriage)
# (also pkm_control.STABLE_1KHZ_GAINS).
/**/controller:
  ros__parameters:
    robot: 3prrr                 # robot description name (config/robots/<name>.yaml) or path
    control_period: 0.0002       # s, PID sampling period (5 kHz); see above before raising it
    feedforward: false           # add inverse dynamics of the planned (q, qd, qdd), no external wrench
    derivative_source: velocity  # velocity: D acts on (setpoint - measured) velocity; difference: on (e_k - e_{k-1}) / dt
    rotary:                      # theta_1..3
      p: 113.4                   # N m / rad
      i: 46.7                    # N m / (rad s)
      d: 12.3                    # N m s / rad
      i_clamp_min: -.inf         # N m, bounds of the integral term
      i_clamp_max: .inf          # N m
      u_clamp_min: -.inf         # N m, PID command bounds (the total is also clamped to the robot's effort limits)
      u_clamp_max: .inf          # N m
      tracking_time_constant: 0.0           # s, back-calculation; 0 = sqrt(d / i)
      derivative_filter_time_constant: 0.0  # s, first-order filter on the derivative; 0 = none
      error_deadband: 0.0        # rad, smaller errors do not integrate; 0 = off
      antiwindup_strategy: conditional_integration  # none | back_calculation | conditional_integration (freeze the integral while saturated and pushing on)
    linear:                      # zeta_1..3 (locked sliders output 0)
      p: 3360.0                  # N / m
      i: 8774.0                  # N / (m s)
      d: 218.0                   # N s / m
      i_clamp_min: -.inf         # N
      i_clamp_max: .inf          # N
      u_clamp_min: -.inf         # N
      u_clamp_max: .inf          # N
      tracking_time_constant: 0.0           # s
      derivative_filter_time_constant: 0.0  # s
      error_deadband: 0.0        # m
      antiwindup_strategy: conditional_integration
