# Model errors and disturbance on the paper's path: the simulated robot's masses,
# inertia and link lengths drawn within +-10 % (planner and controller keep the nominal model),
# and the disturbance torque Mz at 0, 0.2 (the paper's) and 0.4 N m.  How robust is each
# configuration's advantage?  4 draws x 3 torques x 7 (configuration, planner) = 84 runs of 1.2 s,
# sized with random_moves.yaml for `make study` (docs/scaling.md).  SI units, radians.
name: model_errors
description: masses, inertia and lengths +-10 % in the simulated robot, Mz 0 / 0.2 / 0.4 N m, paper path
seed: 20261218
samples: 4
configurations: [3rrr, prrr_2rrr, 2prrr_rrr, 3prrr]
planners: [fixed, gradient]
# every move starts at rest where its planner would be (random_moves.yaml): the flow settles 1 s at the start pose
planner_params: {gradient.settle_time: 1.0}
disturbance: {mz: [0.0, 0.2, 0.4]}
move: {type: paper, duration: 1.2}
model:
  scale:
    m1: {uniform: [0.9, 1.1]}
    m2: {uniform: [0.9, 1.1]}
    m3: {uniform: [0.9, 1.1]}
    mn: {uniform: [0.9, 1.1]}
    In: {uniform: [0.9, 1.1]}
    l2: {uniform: [0.9, 1.1]}
    l3: {uniform: [0.9, 1.1]}
