# The 3PRRR at rest at the paper path's start, waiting for goals (docs/ros.md, "Commanding the
# robot"): no scripted path, the planner holds the start pose until a goal comes on goal_pose
# (RViz's "2D Goal Pose", Foxglove's publish tool) or pkm/move_to (pkm move X Y ALPHA); the
# gradient flow (eq. 22) moves the sliders; Table 3 PID at 0.2 ms; no disturbance (pkm disturb
# adds one); lockstep; it runs until stopped (end_time 0).  SI units, radians.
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
    end_time: 0.0
/**/planner:
  ros__parameters:
    strategy: gradient
    branches: [1, 1, 1]
    goal:
      measure_from_start: true         # the measured state from t = 0: a goal's feedback is the same run after run
    path:                              # the start pose held (a move of length 0 to itself): no scripted move
      poses: [0.150, 0.000, 0.4363323129985824, 0.150, 0.000, 0.4363323129985824]
      durations: [1.0]                 # (an empty list, [], is no value to rcl's parameter files)
      holds: [0.0, 0.0]
/**/controller:
  ros__parameters:
    feedforward: false
