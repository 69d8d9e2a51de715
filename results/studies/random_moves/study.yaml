# Random rest-to-rest moves x the four configurations x the planners, with the paper's PID
# (config/controller.yaml, Table 3) and disturbance (Mz = 0.2 N m over the whole run): over the moves a
# robot really makes, how often and how much does redundancy help, with which planner?  2000 moves x
# 13 runs, sized so that `make study` (this study, then model_errors.yaml) takes at most 10 minutes on
# an idle 2-core machine with the compiled loop (docs/scaling.md); config/studies/random_moves_cluster.yaml
# is the same study at 80 000 moves (10^6 runs).  SI units, radians.
name: random_moves
description: random rest-to-rest moves in the working-mode workspace, every configuration and planner
seed: 20261217
samples: 2000
configurations: [3rrr, prrr_2rrr, 2prrr_rrr, 3prrr]
# none on a redundant robot: its sliders held at zero (the 3RRR's geometry with the carriages' mass), so
# that the value of moving the sliders (gradient, optimized) is told from the value of placing them (fixed)
planners: [none, fixed, gradient, optimized]
feedforward: false
# fixed: the fixed-zeta baseline of docs/model.md, (0.10, -0.05, 0.02) m, chosen on the paper's path (not per move)
fixed_zeta: [0.10, -0.05, 0.02]
planner_params:
  # Every move starts at rest, where the planner would be at rest before it: the gradient flow first runs
  # 1 s at the frozen start pose (5000 steps of eq. 22) and starts where it settled (none and fixed start
  # at their sliders; the optimised profile at its first knot, which it optimises with the rest).
  gradient.settle_time: 1.0
  # The optimised profile at a fraction of the cost of its defaults (bench/bench_optimizer.py): SLSQP from
  # the best-scoring starting point of a 5-value grid per slider only, on 10 ms samples (its checks stay on
  # the 1 ms grid), to ftol 1e-6 or 50 iterations, without the phase that trades 2 % of the margin for
  # gentler accelerations.  It is made robust to the run's closed loop (the run's disturbance and P gains:
  # pkm_tools.sweep.runner.planner_overrides).
  optimized.refine_starts: 1
  optimized.sample_dt: 0.01
  optimized.relax: 0.0
  optimized.ftol: 1.0e-6
  optimized.n_start: 5
  optimized.maxiter: 50
disturbance: {fx: 0.0, fy: 0.0, mz: 0.2}
# Moves: both rest poses reachable in the working mode at mid-stroke (zeta = 0) with the legs away from
# their reach limit and a type-II margin, the straight line between them reachable; the line is not
# filtered for singularities (that is what the study measures), nor for the fixed planner's sliders,
# which cannot reach some of the moves (the report says how many).
move:
  type: random
  x: [-0.2, 0.2]        # m
  y: [-0.2, 0.2]        # m
  alpha: [0.2, 0.8]     # rad (11 to 46 deg)
  time: [0.25, 0.4]     # s, move time (quintic rest to rest)
  hold: 0.2             # s, at rest after the move
  min_distance: 0.1     # m, between the two positions
  min_margin: 0.05      # type-II margin at both rest poses, |det A| / (l3^3 h)
  min_leg_reach: 0.2    # leg reach measure |sin(beta_i - theta_i)| at both rest poses
