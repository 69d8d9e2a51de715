# Simulator node parameters (pkm_sim.ros.node), ROS 2 parameter-file format.
# SI units, radians.  These are the node's defaults (tests/ros/test_ros_nodes.py checks that
# they match the code).  A scenario (config/scenarios/*.yaml) overrides some of them.
# "/**/simulator" matches a node named simulator in any namespace (pkm launch --namespace).
/**/simulator:
  ros__parameters:
    robot: 3prrr                 # robot description name (config/robots/<name>.yaml) or path
    integrator: kkt_rk4          # kkt_rk4 | bdf2 | bdf1 (pkm_sim.INTEGRATORS)
    substeps: 1                  # integrator steps per control period
    backend: fast                # fast (compiled, pkm_sim.compiled) | numpy (the readable reference)
    control_period: 0.0002       # s, one simulator step = one PID period (Table 3 gains need <= 0.5 ms)
    mode: lockstep               # lockstep (deterministic, waits for the efforts) | realtime (wall clock)
    realtime_factor: 1.0         # realtime: sim seconds per wall second
    realtime_priority: 0         # SCHED_FIFO priority of the stepping thread (0 = normal scheduling)
    initial_pose: [0.150, 0.000, 0.4363323129985824]   # [x m, y m, alpha rad], at rest (the paper path's start)
    initial_zeta: [0.0, 0.0, 0.0]   # m, slider positions from mid-stroke (locked chains 0)
    branches: [1, 1, 1]          # IK working mode per chain (sign of the root of eq. 4)
    margin_measure: det          # type-II margin: det = |det A|/(l3^3 h) | sigma = sigma_min of normalised A
    type2_threshold: 0.05        # unit-free: margin below this -> classification near_type_2
    type1_threshold: 0.05        # unit-free: min |sin(beta_i - theta_i)| below this -> near_type_1
    state_decimation: 1          # publish pose and kinematic state every N control periods
    marker_rate: 30.0            # Hz of sim time for pkm/markers (0 = off)
    tf_decimation: 5             # /tf every N control periods (5: 1 kHz of sim time; 0 = off)
    frame_id: world              # frame of the base
    effort_timeout: 0.5          # s (wall): lockstep warns and re-publishes; realtime applies zero efforts
    effort_max_age: 3            # control periods: realtime ignores older answers, zeroes older held efforts
    lockstep_timeout_action: wait   # wait | hold (step with the last efforts at each watchdog check)
    wait_for_subscribers: true   # first state (and the clock) only once controller and planner are connected
    wait_for_planner: true       # false: the controller alone (it follows pkm/joint_trajectory; pkm launch --no-planner)
    start_paused: false          # start paused (pkm/set_simulation_state to play)
    end_time: 0.0                # s of sim time at which to stop (0 = never)
    qos_depth: 100               # keep-last depth of the published topics
    max_force: 1000.0            # N, largest |(Fx, Fy)| a disturbance request may ask for
    max_torque: 100.0            # N m, largest |Mz| a disturbance request may ask for
    disturbance:                 # a disturbance scheduled at start-up and after every reset
      wrench: [0.0, 0.0, 0.0]    # [Fx N, Fy N, Mz N m]; all zero = none
      start_time: 0.0            # s of sim time
      duration: -1.0             # s at full value; < 0 = until cleared
      ramp: 0.0                  # s, linear ramp in and out
