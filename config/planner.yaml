# Planner core parameters (pkm_planner.Planner.from_params), ROS 2 parameter-file format;
# "/**/planner" matches a node named planner in any namespace.  SI units, radians.  Load in Python with
# pkm_planner.load_planner_params("config/planner.yaml") -> Planner.from_params(...).
#
# Default: the paper's pick-and-place path (docs/model.md): (0.150 m, 0.000 m, 25 deg)
# -> (-0.190 m, 0.020 m, 37 deg) in 0.3 s, straight line in (x, y, alpha), rest-to-rest
# quintic, held until 1.2 s; branches (+1, +1, +1); 3PRRR with the gradient flow (eq. 22).
/**/planner:
  ros__parameters:
    robot: 3prrr                 # robot description name (config/robots/<name>.yaml) or path
    branches: [1, 1, 1]          # IK working mode per chain (sign of the root of eq. 4); [] = the robot's default
    path:
      poses: [0.150, 0.000, 0.4363323129985824, -0.190, 0.020, 0.6457718232379019]  # flat [x0 y0 alpha0 x1 y1 alpha1 ...], m, m, rad
      durations: [0.3]           # s, one per move
      holds: [0.0, 0.9]          # s, rest at each pose before the next move (the last: final hold)
      start_time: 0.0            # s, sim time at which the path starts
    strategy: gradient           # none | fixed | gradient (registered names; pkm_planner.strategy_names())
    fixed:
      zeta: [0.100, -0.050, 0.020]   # m, held slider positions (docs/model.md baseline); locked chains ignored
    gradient:                    # paper eq. 22: zeta'' = gain grad phi(zeta, t) + Gamma(zeta, zeta')
      measure: log_det           # det: |det A|/(l3^3 h); log_det: its log (a barrier, same maximisers); sigma: sigma_min of normalised A
      margin_target: 0.0         # unit-free; > 0: margin term only acts while the margin is below it (not with log_det)
      weight_type2: 1.0          # unit-free weight of the margin term
      weight_leg_reach: 1.0      # unit-free weight of the reach penalty (legs near stretched/folded)
      leg_reach_threshold: 0.3   # leg reach measure |sin(beta_i - theta_i)| below which the reach factor and penalty act
      preview_time: 0.15         # s, phi also looks at the planned pose this far ahead (phi depends on t)
      gain: 5.0                  # m^2/s^2, k_phi: zeta'' = k_phi grad phi (grad phi in 1/m)
      damping: 30.0              # 1/s, -c zeta'
      stroke_margin: 0.015       # m, end-of-stroke zone width at each end
      stroke_stiffness: 40000.0  # 1/s^2, spring in the end zone
      stroke_damping: 400.0      # 1/s, damper in the end zone
      max_acceleration: 80.0     # m/s^2, bound on |zeta''| (with a braking governor before the ends); 0 = none
      step: 0.0002               # s, fixed integration step (grid t0 + k step; quintic Hermite in between)
      gradient: analytic         # analytic | central_difference
      fd_step: 1.0e-6            # m, central-difference step
      initial_zeta: [0.0, 0.0, 0.0]  # m, start positions (the simulator should start here)
      settle_time: 0.0           # s, > 0: first run the flow at the frozen start pose, start at rest where it settles
    goal:                        # goals at run time (goal_pose, pkm/move_to; pkm_planner.goals): limits of a move
      linear_speed: 0.5          # m/s, peak |(x', y')|
      linear_acceleration: 5.0   # m/s^2, peak |(x'', y'')|
      angular_speed: 2.0         # rad/s, peak |alpha'|
      angular_acceleration: 20.0 # rad/s^2, peak |alpha''|
      stop_time: 0.3             # s, the longest a cancel takes to bring the platform to rest
      feedback_rate: 20.0        # Hz of sim time, feedback and pkm/goal_progress
      position_tolerance: 0.001  # m, a goal has succeeded once its plan ended and |(x, y)| error is below this ...
      orientation_tolerance: 0.01  # rad, ... and |alpha| error below this (the paper run: 0.5 mm, 6 mrad at 1.2 s)
      settle_time: 1.0           # s of sim time after the plan's end within which that must happen
      max_delay: 60.0            # s, a goal stamped further ahead of the sim time starts at once (a wall-clock stamp)
      measure_from_start: false  # read joint_states from the start (true: every goal sees its whole run); false: from the first goal
    optimized:                   # offline optimisation of the whole zeta(t) profile (pkm_planner.optimized)
      sample_dt: 0.005           # s, spacing of the margin / leg reach samples along each move
      dense_dt: 0.001            # s, spacing of the final checks and reported metrics
      n_bumps: 4                 # bump functions per move and active chain (0: a quintic between optimised knots)
      max_acceleration: 20.0     # m/s^2, bound on |zeta''| of every active slider
      max_velocity: 0.0          # m/s, bound on |zeta'| (0 = none)
      leg_reach_threshold: 0.2   # unit-free, lower bound on |sin(beta_i - theta_i)| of the active chains
      stroke_clearance: 0.0001   # m, kept from each end of the stroke
      smoothing: 0.001           # unit-free weight of the mean squared normalised zeta''
      relax: 0.02                # unit-free: phase 2 keeps (1 - relax) of the best margin, minimising zeta''
      n_start: 7                 # starting values per active chain (odd: includes 0)
      maxiter: 100               # SLSQP iterations per start
      refine_starts: 0           # SLSQP refines this many of the best-scoring starts (0: all)
      ftol: 1.0e-8               # SLSQP tolerance
      design_wrench: [0.0, 0.0, 0.2]     # N, N, N m: the wrench the closed loop holds (the paper's disturbance Mz)
      design_stiffness: [113.4, 3360.0]  # N m/rad, N/m: the actuators as springs (the P gains of Table 3)
      deflected_margin: 0.1      # unit-free floor of |det A|/(l3^3 h) where that wrench deflects the platform
      cache_dir: default         # "default" = <venv>/cache/redundant_pkm; "" = no disk cache; or a folder
