"""The optimised profile's cost and margin under its default options and under the study's.

    python bench/bench_optimizer.py                       # 16 moves of random_moves.yaml, the 3PRRR
    python bench/bench_optimizer.py --configuration 2prrr_rrr --moves 30

Each move's profile is optimised with every option set below, its caches off, and the process CPU
time per optimisation, SLSQP's iterations, and the minimum margin on the 1 ms grid over that of the
defaults are printed (median and smallest over the moves), with the median peak carriage
acceleration.  ``study``: the options of config/studies/random_moves.yaml.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
os.environ["PKM_CACHE_DIR"] = ""

VARIANTS = {
    "defaults": {},
    "one start, 10 ms samples": dict(refine_starts=1, sample_dt=0.01),
    "... and no relax phase": dict(refine_starts=1, sample_dt=0.01, relax=0.0),
    "... and ftol 1e-6": dict(refine_starts=1, sample_dt=0.01, relax=0.0, ftol=1e-6),
    "study (... a 5-value start grid, 50 iterations)": dict(refine_starts=1, sample_dt=0.01, relax=0.0, ftol=1e-6,
                                                           n_start=5, maxiter=50),
}


def main(argv: list[str] | None = None) -> dict:
    from pkm_planner import optimized as O
    from pkm_planner.trajectory import PosePath
    from pkm_sim.robot import load_robot
    from pkm_tools.sweep.study import load_study

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configuration", default="3prrr")
    ap.add_argument("--moves", type=int, default=16)
    ap.add_argument("--first", type=int, default=40, help="the first sample (move) of random_moves.yaml")
    a = ap.parse_args(argv)
    st = load_study(HERE.parent / "config/studies/random_moves.yaml")
    paths = [PosePath([m[0], m[1]], [m[2]], [0.0, st.move["hold"]])
             for m in (st.draws(s)["move"] for s in range(a.first, a.first + a.moves))]
    robot = load_robot(a.configuration)
    O.optimize_zeta_profile(robot, paths[0], cache_dir=None)  # the kernels loaded before the clock starts
    O.clear_cache()
    out, base = {}, None
    print(f"The optimised profile of {a.configuration}, moves {a.first}..{a.first + a.moves - 1} of random_moves.yaml "
          f"(load average {os.getloadavg()[0]:.2f}):")
    print("| options | CPU s / optimisation | SLSQP iterations (mean) | min margin / defaults' (median, smallest) | "
          "median peak carriage acc. [m/s^2] |")
    print("|---|---|---|---|---|")
    for name, kw in VARIANTS.items():
        opts = O.OptimizerOptions(**kw)
        t = time.process_time()
        res = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for p in paths:
                res.append(O.optimize_zeta_profile(robot, p, options=opts, cache_dir=None))
        cpu = (time.process_time() - t) / len(paths)
        O.clear_cache()
        m = np.array([r.min_margin for r in res])
        base = m if base is None else base
        ratio = m / base
        out[name] = {"cpu_s": cpu, "ratio_median": float(np.median(ratio)), "ratio_min": float(ratio.min())}
        print(f"| {name} | {cpu:.3f} | {np.mean([r.n_iterations for r in res]):.1f} | {np.median(ratio):.3f}, "
              f"{ratio.min():.3f} | {np.median([r.peak_acceleration for r in res]):.2f} |")
    return out


if __name__ == "__main__":
    main()
