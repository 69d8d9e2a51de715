# The paper's experiment (section 4) on the 3PRRR: pick-and-place path of docs/model.md
# (0.150, 0.000, 25 deg) -> (-0.190, 0.020, 37 deg) in 0.3 s, held to 1.2 s; gradient
# flow (eq. 22) for the sliders; PID with Table 3 gains at 0.2 ms; a 0.2 N m torque on the
# end effector for the whole run.  The default scenario of `pkm launch`.
# Sections: "/**" for every node, then "/**/<node>" per node (any namespace).  SI units, radians.
/**:
  ros__parameters:
    robot: 3prrr
    control_period: 0.0002
/**/simulator:
  ros__parameters:
    mode: lockstep
    initial_pose: [0.150, 0.000, 0.4363323129985824]
    initial_zeta: [0.0, 0.0, 0.0]      # = planner gradient.initial_zeta
    branches: [1, 1, 1]
    end_time: 1.2
    disturbance:
      wrench: [0.0, 0.0, 0.2]          # N, N, N m
      start_time: 0.0
      duration: -1.0                   # the whole run
/**/planner:
  ros__parameters:
    strategy: gradient
    branches: [1, 1, 1]
/**/controller:
  ros__parameters:
    feedforward: false
