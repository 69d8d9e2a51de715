"""Why an optimised profile can keep its margin on paper and lose it in motion, and what the deflected
margin changes: plan and motion side by side, with the closed loop's static deflection.

    python bench/optimized_in_motion.py              # samples 5 and 15 of random_moves.yaml, the 3PRRR
    python bench/optimized_in_motion.py --samples 0 5 15 --configuration 2prrr_rrr

For each move the optimised profile is planned twice: nominal (``design_wrench`` 0: the margin of the
plan alone, the profile of the study before it was made robust) and robust (the study's: the margin of
the statically deflected states under the run's disturbance and P gains kept at ``deflected_margin``).
Each is run in the compiled closed loop of the study (Table 3 PID, Mz = 0.2 N m).  Printed per move and
profile: the plan's minimum margin, the minimum over the plan of the deflected margin
(:func:`pkm_sim.kinematics.deflected_margin`), the largest static deflection of the orientation
(:func:`~pkm_sim.kinematics.static_deflection`), and the motion's minimum margin, type-II crossing and
peak orientation error; and where the nominal profile misses the floor, the deflected margin of the
most robust constant slider position of a 9-value grid per slider (the robust attempt's start; none is
made where it is not positive), with the legs' reach bound and without it.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
os.environ.setdefault("PKM_CACHE_DIR", "")


def main(argv: list[str] | None = None) -> list[dict]:
    from pkm_planner.optimized.basis import path_moves
    from pkm_planner.optimized.samples import ProfileSamples
    from pkm_planner.optimized.solver import robust_constant
    from pkm_sim import kinematics as kin
    from pkm_tools.sweep import runner
    from pkm_tools.sweep.study import load_study, nominal_robot

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, nargs="+", default=[5, 15])
    ap.add_argument("--configuration", default="3prrr")
    a = ap.parse_args(argv)
    st = load_study(HERE.parent / "config/studies/random_moves.yaml")
    out = []
    print(f"The optimised profile of {a.configuration} on moves of config/studies/random_moves.yaml, in the study's "
          "compiled closed loop (Table 3 PID, Mz = 0.2 N m):")
    print("| sample | profile | plan: min margin | plan: min deflected margin | plan: max static deflection of "
          "alpha [rad] | robust start: deflected margin | ... without the legs' reach bound | motion: min margin | "
          "motion crosses type II at [s] | motion: peak orient. err. [rad] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    combo = next(i for i, c in enumerate(st.combinations) if c["configuration"] == a.configuration
                 and c["planner"] == "optimized")
    for s in a.samples:
        p = st.run(s * len(st.combinations) + combo)
        for label, extra in (("nominal", {"optimized.design_wrench": [0.0, 0.0, 0.0]}), ("robust", {})):
            st.planner_params.update(extra)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    row = runner.run_one(st, p, "compiled")
                    from pkm_tools.experiment.runs import make_planner

                    planner = make_planner(st.spec(p), nominal_robot(p.configuration),
                                           runner.planner_overrides(st, p))
            finally:
                for k in extra:
                    st.planner_params.pop(k)
            res = planner.strategy.result
            robot = planner.robot
            ts = np.linspace(0.0, p.move_time, 201)
            X, _, _ = planner.path.sample(ts)
            Z, _, _ = res.profile.sample(ts)
            opts = res.options
            stiff = tuple(runner.controller_overrides(st, 1.0).get(k, v) for k, v in
                          (("rotary.p", 113.4), ("linear.p", 3360.0)))
            dmax, defl = 0.0, np.inf
            for x, z in zip(X, Z):
                th, be = kin.inverse_kinematics(robot, x, z, check_stroke=False)
                dX, _ = kin.static_deflection(robot, x, th, be, stiff, p.wrench)
                dmax = max(dmax, abs(float(dX[2])))
                defl = min(defl, kin.deflected_margin(robot, x, z, None, stiff, p.wrench))
            cross = row["t_type2_crossing_s"]
            rc = res.history.get("robust_constant", {}).get("deflected_margin")
            rc_free = None
            if rc is not None:  # the same grid of constant positions, the legs' reach bound dropped
                smp = ProfileSamples(robot, planner.path, planner.branches, path_moves(planner.path), opts.sample_dt, opts)
                rc_free = robust_constant(smp, np.zeros((smp.X.shape[0], 1)), np.flatnonzero(robot.prismatic_active),
                                             0.5 * robot.stroke - opts.stroke_clearance, None)[1]
            print(f"| {s} | {label} | {res.min_margin:.3f} | {defl:.3f} | {dmax:.3f} | {'-' if rc is None else f'{rc:.3f}'} | "
                  f"{'-' if rc_free is None else f'{rc_free:.3f}'} | "
                  f"{row['min_type2_margin']:.3g} | "
                  f"{'-' if cross is None else f'{cross:.3f}'} | {row['peak_orientation_error_rad']:.3g} |")
            out.append({"sample": s, "profile": label, "plan_min_margin": res.min_margin, "plan_min_deflected": defl,
                        "max_deflection_alpha_rad": dmax, "motion_min_margin": row["min_type2_margin"],
                        "motion_crossing_s": cross, "feasible": res.feasible, "options": str(opts)})
    return out


if __name__ == "__main__":
    main()
