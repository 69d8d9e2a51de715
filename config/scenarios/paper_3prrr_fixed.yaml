# 3PRRR with the sliders held at zeta = (0.100, -0.050, 0.020) m (docs/model.md baseline:
# |det A|/(l3^3 h) >= 1.06 along the path).  Table 3 PID at 0.2 ms, 0.2 N m torque for
# the whole run.  SI units, radians.
/**:
  ros__parameters:
    robot: 3prrr
    control_period: 0.0002
/**/simulator:
  ros__parameters:
    initial_pose: [0.150, 0.000, 0.4363323129985824]
    initial_zeta: [0.100, -0.050, 0.020]   # = planner fixed.zeta
    branches: [1, 1, 1]
    end_time: 1.2
    disturbance:
      wrench: [0.0, 0.0, 0.2]
      start_time: 0.0
      duration: -1.0
/**/planner:
  ros__parameters:
    strategy: fixed
    fixed:
      zeta: [0.100, -0.050, 0.020]
    branches: [1, 1, 1]
/**/controller:
  ros__parameters:
    feedforward: true
