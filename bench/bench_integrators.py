"""Benchmark of the forward-dynamics integrators: prints a markdown table.

The run: the paper's pick-and-place path (docs/model.md: (0.150, 0.000, 25 deg) ->
(-0.190, 0.020, 37 deg), straight line, rest-to-rest quintic in 0.3 s, branches
+1), simulated to 0.45 s.  The efforts are the inverse dynamics of the plan
sampled at the middle of each control period and held over it (zero-order
hold, open loop), precomputed so the timing is the simulator's alone.
3PRRR: zeta held at (0.10, -0.05, 0.02) m; 3RRR: zeta = 0, which crosses the
type-II singularity near t = 0.26 s.

For each robot and integrator: microseconds per control step, real-time
factor (best of --repeat runs), max constraint residual max|g| (m), max
velocity residual max|G qd| (m/s), mean Newton iterations per step, and the
max pose deviation from a tight reference run of the same held efforts
(kkt_rk4 with 10x smaller internal steps, unless --ref-substeps says otherwise).

    .venv/bin/python bench/bench_integrators.py [--dt 1e-3] [--T 0.45] [--ref-substeps 10] [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
import warnings

import numpy as np

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim.simulator import Simulator

X0 = np.array([0.150, 0.000, math.radians(25.0)])
X1 = np.array([-0.190, 0.020, math.radians(37.0)])
T_MOVE = 0.3
ZETA = {"3prrr": (0.10, -0.05, 0.02), "3rrr": (0.0, 0.0, 0.0)}


def quintic(t: float, T: float = T_MOVE) -> tuple[float, float, float]:
    tau = min(max(t / T, 0.0), 1.0)
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T,
            (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2)


def planned_efforts(robot, zeta, dt: float, n: int) -> np.ndarray:
    """(n, 6) inverse-dynamics efforts at the period midpoints (k + 1/2) dt."""
    out = np.empty((n, 6))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dy.IllConditionedWarning)  # the 3RRR near its singularity
        for i in range(n):
            s, sd, sdd = quintic((i + 0.5) * dt)
            q, qd, qdd = dy.complete_state(robot, X0 + s * (X1 - X0), sd * (X1 - X0), sdd * (X1 - X0), zeta)
            out[i] = dy.inverse_dynamics(robot, q, qd, qdd)
    return out


def run(robot, integrator: str, dt: float, efforts: np.ndarray, substeps: int = 1):
    sim = Simulator(robot, dt=dt, integrator=integrator, substeps=substeps)
    sim.reset(X0, ZETA[robot.name])
    poses = np.empty((len(efforts), 3))
    res = vres = 0.0
    iters = 0
    t0 = time.perf_counter()
    for i, e in enumerate(efforts):
        st = sim.step(e)
        poses[i] = st.pose
        res = max(res, st.constraint_residual)
        vres = max(vres, st.velocity_residual)
        iters += st.newton_iterations
    wall = time.perf_counter() - t0
    return poses, wall, res, vres, iters / len(efforts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dt", type=float, default=1e-3, help="control period (s)")
    ap.add_argument("--T", type=float, default=0.45, help="simulated time (s)")
    ap.add_argument("--ref-substeps", type=int, default=10, help="internal steps per period of the reference run")
    ap.add_argument("--robots", default="3prrr,3rrr")
    ap.add_argument("--integrators", default=",".join(pkm_sim.INTEGRATORS))
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per row; the fastest counts (shared machines)")
    args = ap.parse_args(argv)
    n = int(round(args.T / args.dt))
    rows = []
    for name in args.robots.split(","):
        robot = pkm_sim.load_robot(name)
        eff = planned_efforts(robot, ZETA[name], args.dt, n)
        ref, *_ = run(robot, "kkt_rk4", args.dt, eff, substeps=args.ref_substeps)
        for integ in args.integrators.split(","):
            poses, wall, res, vres, it = run(robot, integ, args.dt, eff)
            for _ in range(args.repeat - 1):
                wall = min(wall, run(robot, integ, args.dt, eff)[1])
            dev_xy = np.abs(poses[:, :2] - ref[:, :2]).max()
            dev_a = np.abs(poses[:, 2] - ref[:, 2]).max()
            us = wall / n * 1e6
            rows.append((name, integ, args.dt, us, args.dt * n / wall, res, vres, it, dev_xy, dev_a))
            print(f"  {name} {integ}: {us:.0f} us/step", file=sys.stderr)
    print(f"\nFeed-forward run, paper path, {args.T} s, control period {args.dt:g} s, efforts held (ZOH); "
          f"reference: kkt_rk4 with {args.ref_substeps} substeps.\n")
    print("| robot | integrator | step (s) | us/step | real-time factor | max abs g (m) | max abs G qd (m/s) "
          "| Newton it./step | max xy dev. (m) | max alpha dev. (rad) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]:g} | {r[3]:.0f} | {r[4]:.2f} | {r[5]:.1e} | {r[6]:.1e} | {r[7]:.2f} "
              f"| {r[8]:.1e} | {r[9]:.1e} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
