# The 3PRRR paper path in realtime mode at 1 kHz (wall clock), with gains that are stable
# sampled at 1 kHz (rotary D lowered to 3.0 N m s/rad, see config/controller.yaml).  The
# sliders are held at the docs/model.md baseline zeta (strategy fixed): the planner then
# costs one inverse kinematics per setpoint and keeps up with the wall clock.  The
# simulator applies zero efforts if the controller is silent for effort_timeout s.
# realtime_priority (simulator, controller) stays 0 here.  With 50 on both (SCHED_FIFO, and a
# 0.1 ms GIL switch interval) the period starts keep p99 ~0.3 ms instead of 1-3 ms
# (bench/bench_ros_loop.py --realtime --priority 50), but the recovery after a controller
# restart (tests/processes/test_ros_processes.py) then fails in about 2 of 5 runs, cause not found yet.
/**:
  ros__parameters:
    robot: 3prrr
    control_period: 0.001
/**/simulator:
  ros__parameters:
    mode: realtime
    initial_pose: [0.150, 0.000, 0.4363323129985824]
    initial_zeta: [0.100, -0.050, 0.020]   # = planner fixed.zeta
    effort_timeout: 0.05
    end_time: 1.2
/**/planner:
  ros__parameters:
    strategy: fixed
    fixed:
      zeta: [0.100, -0.050, 0.020]
    lookahead_steps: 50
/**/controller:
  ros__parameters:
    rotary:
      d: 3.0
