# Random rest-to-rest moves x the four configurations x the planners (issue 12), with the paper's
# PID (config/controller.yaml, Table 3) and disturbance (Mz = 0.2 N m over the whole run).
# The cluster-sized twin of random_moves.yaml (the same seed: its first 20 moves are those of
# random_moves.yaml); 10 000 runs: size the cluster with docs/scaling.md.  SI units, radians.
name: random_moves_cluster
description: random rest-to-rest moves in the working-mode workspace, every configuration and planner
seed: 20261217
samples: 1000
configurations: [3rrr, prrr_2rrr, 2prrr_rrr, 3prrr]
planners: [fixed, gradient, optimized]
feedforward: false
disturbance: {fx: 0.0, fy: 0.0, mz: 0.2}
# Moves: both rest poses reachable in the working mode at mid-stroke (zeta = 0) and away from type I
# and type II, the straight line between them reachable; the line is not filtered for singularities
# (that is what the study measures), nor for the fixed planner's sliders, which cannot reach about
# 11 % of the moves (docs/scaling.md).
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
