# The paper's experiment on the non-redundant 3RRR (every slider locked at mid-stroke):
# the same path crosses a type-II singularity near t = 0.26 s.  Table 3 PID at 0.2 ms,
# 0.2 N m torque on the end effector for the whole run.  SI units, radians.
/**:
  ros__parameters:
    robot: 3rrr
    control_period: 0.0002
/**/simulator:
  ros__parameters:
    initial_pose: [0.150, 0.000, 0.4363323129985824]
    initial_zeta: [0.0, 0.0, 0.0]
    branches: [1, 1, 1]
    end_time: 1.2
    disturbance:
      wrench: [0.0, 0.0, 0.2]
      start_time: 0.0
      duration: -1.0
/**/planner:
  ros__parameters:
    strategy: none
    branches: [1, 1, 1]
/**/controller:
  ros__parameters:
    feedforward: false
