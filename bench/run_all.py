"""`make bench`: the issue-6 table, every row measured in this one run.

    python bench/run_all.py            # full table (about a minute or two)
    python bench/run_all.py --quick    # fewer repeats, smaller batch
    python bench/run_all.py --no-mujoco

Prints a markdown table (method, internal step, microseconds per 1 ms control period,
real-time factor, max deviation from the tight reference, constraint residual), then
the MuJoCo comparison at its defaults (2 ms steps, efforts held 2 ms, same path), the
closed-loop paper scenario and the batch throughput, with the date and the machine.
See bench/bench_sim.py for the definitions and bench/README.md for a recorded table.
"""
from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parent))

import bench_sim as B  # noqa: E402
import pkm_sim  # noqa: E402
from pkm_sim import fast  # noqa: E402

HEADER = ("| method | step h | us / period (median) | best run | real-time factor (median) | max deviation (m) | max residual (m) | note |\n"
          "|---|---|---|---|---|---|---|---|")


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _simulator_backends() -> list[str]:
    """Backends the public Simulator offers (``backend=`` once the fast hook is in)."""
    params = inspect.signature(pkm_sim.Simulator.__init__).parameters
    return ["fast", "numpy"] if "backend" in params else []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats and a smaller batch")
    ap.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo rows")
    args = ap.parse_args(argv)
    rep = 9 if args.quick else 41
    fast.warmup()
    m = B.machine()
    print(f"# pkm_sim simulation benchmark\n\n{m['date']}; {m['cpu']}, {m['cores']} cores "
          f"(load average {m['load']} at start); {m['versions']}\n")

    sc = B.paper_feedforward(T=1e-3)
    items = []
    backends = _simulator_backends()
    if backends:
        items.append(B.bench_simulator(sc, "kkt_rk4", 1, repeats=rep, label="pkm_sim.Simulator kkt_rk4 (default)"))
        items.append(B.bench_simulator(sc, "bdf2", 4, repeats=rep, label="pkm_sim.Simulator bdf2"))
    else:
        items.append(B.bench_simulator(sc, "kkt_rk4", 1, repeats=3, max_periods=100,
                                       label="pkm_sim.Simulator kkt_rk4 (default, numpy: fast hook not in yet)"))
    items.append(B.bench_fast(sc, "kkt_rk4", 1, rep))
    items.append(B.bench_fast(sc, "kkt_rk4", 2, rep))
    for n in (4, 10, 20):
        items.append(B.bench_fast(sc, "bdf2", n, rep))
    items.append(B.bench_fast(sc, "bdf1", 20, rep))
    if backends:
        items.append(B.bench_simulator(sc, "kkt_rk4", 1, repeats=3, max_periods=100, backend="numpy",
                                       label="plain numpy (Simulator backend=numpy) kkt_rk4"))
    items.append(B.bench_numpy(sc, "kkt_rk4", 1, max_periods=100, repeats=3))
    items.append(B.bench_numpy(sc, "bdf2", 4, max_periods=50, repeats=3))
    mujoco_ok = not args.no_mujoco and _has_mujoco()
    if mujoco_ok:
        items.append(B.bench_mujoco(sc, "MuJoCo tight (RK4, stiff solref, solimp 0.9999)", B.MUJOCO_TIGHT_SUBSTEPS,
                                    repeats=max(5, rep // 3), **B.MUJOCO_TIGHT))
    # at MuJoCo's defaults: 2 ms steps, so the efforts are held 2 ms (and the reference too)
    items2 = []
    if mujoco_ok:
        sc2 = B.paper_feedforward(T=2e-3, ref_substeps=64)
        items2 = [B.bench_fast(sc2, "kkt_rk4", 1, rep),
                  B.bench_mujoco(sc2, "MuJoCo defaults (Euler, 2 ms, default solref/solimp)", 1, repeats=rep)]
    rows_all = B.measure(items + items2)  # interleaved rounds: the load of other processes hits every row alike
    rows, r2 = rows_all[:len(items)], rows_all[len(items):]
    print("## Feed-forward of the paper path, efforts held 1 ms (3PRRR, zeta = (0.10, -0.05, 0.02) m, 0.45 s)\n")
    print(f"Reference: fast kkt_rk4 with 32 sub-steps per period. Its deviation from 64 sub-steps: "
          f"{B.reference_self_check(sc):.1e} m; from scipy's DOP853 (rtol 1e-12) on the numpy model: "
          f"{B.reference_vs_dop853(sc, periods=sc.K):.1e} m.\n")
    print(HEADER)
    for r in rows:
        print(B.fmt_row(r))
    if mujoco_ok:
        print("\n## At MuJoCo's defaults: the same path, efforts held 2 ms (one 2 ms step per period)\n")
        print(HEADER.replace("us / period", "us / 2 ms period"))
        for r in r2:
            print(B.fmt_row(r))
        tight, ours = rows[-1], (rows[0] if backends else rows[1])
        print(f"\nMatched accuracy (<= 1e-6 m): {ours.method} {ours.us_per_period:.2f} us vs MuJoCo tight "
              f"{tight.us_per_period:.1f} us per 1 ms period (medians): {tight.us_per_period / ours.us_per_period:.0f}x "
              f"faster (deviation {ours.deviation:.1e} m vs {tight.deviation:.1e} m).")
        print(f"MuJoCo defaults: ours {r2[0].us_per_period:.2f} us vs {r2[1].us_per_period:.1f} us per 2 ms period "
              f"({r2[1].us_per_period / r2[0].us_per_period:.1f}x faster), deviation {r2[0].deviation:.1e} m vs "
              f"{r2[1].deviation:.1e} m ({r2[1].deviation / max(r2[0].deviation, 1e-300):.0e}x more accurate).")
    elif not args.no_mujoco:
        print("\n(MuJoCo rows skipped: `pip install -r requirements-bench.txt` for mujoco)")

    cl = B.bench_closed_loop(repeats=2 if args.quick else 3)
    c, p = cl["compiled"], cl["python"]
    print(f"\n## Closed loop: the paper scenario (3PRRR, {cl['duration']:g} s, Table 3 PID at {cl['dt'] * 1e3:g} ms, "
          "0.2 N m disturbance on, constant zeta)\n")
    print("| loop | wall (s) | real-time factor | max position error (m) |\n|---|---|---|---|")
    print(f"| compiled PID + fast kkt_rk4 step (run_batch, N = 1) | {c['wall']:.3f} | {cl['duration'] / c['wall']:.0f}x "
          f"| {c['err']:.2e} |")
    print(f"| pkm_control.Controller + pkm_sim.Simulator (Python loop, {p['backend']}) | {p['wall']:.2f} | "
          f"{cl['duration'] / p['wall']:.1f}x | {p['err']:.2e} |")

    print("\n## Batch: gain sweep of the closed-loop scenario (gains x 0.5 .. 1.5), fast.run_batch\n")
    print("| simulations | threads | wall (s) | simulations / s | control periods / s |\n|---|---|---|---|---|")
    for b in B.bench_batch(n=16 if args.quick else 64):
        print(f"| {b['n']} x {b['duration']:g} s | {b['threads']} | {b['wall']:.2f} | {b['sims_per_second']:.1f} | "
              f"{b['steps_per_second']:,.0f} |")
    m2 = B.machine()
    print(f"\n(load average {m2['load']} at the end: other processes share the 2 cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
