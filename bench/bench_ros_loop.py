"""The ROS 2 closed loop as three processes in lockstep: control periods per wall second,
and where the time goes in each node (issue 6, item 4).

    python bench/bench_ros_loop.py                       # paper 3PRRR scenario, 0.3 s of sim time
    python bench/bench_ros_loop.py --scenario paper_3prrr_fixed --until 0.6 --repeat 3
    python bench/bench_ros_loop.py --decimate 10         # pose/kinematic/controller state every 10 periods
    python bench/bench_ros_loop.py --realtime --until 1.2  # realtime_1khz: period-start lateness (jitter)

Each run is ``pkm launch SCENARIO --until T`` (simulator, planner, controller as processes
over Fast DDS); the rate is the simulator's own count of control periods per wall second
from its first step to end_time (start-up excluded).  Each node logs, at shutdown, the work
per message of its fast loop and how much of it was the ROS-free core (sim.step,
planner.setpoints, controller.step); the rest is serialization, DDS and the loop.

``--realtime`` runs the ``realtime_1khz`` scenario instead (wall-clock mode, 1 kHz period,
the rotary gains that are stable at 1 kHz) and reports the simulator's lateness of the
period starts against the wall-clock schedule (median, p99, max) and its overruns.
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def run_once(scenario: str, until: float, decimate: int, domain_id: int | None) -> dict:
    from pkm_sim.tools.launch import launch

    overrides = {}
    if decimate > 1:
        overrides = {"simulator": {"state_decimation": decimate, "marker_rate": 0.0},
                     "controller": {"state_decimation": decimate}}
    with tempfile.TemporaryDirectory() as tmp:
        r = launch(scenario, until=until, overrides=overrides, domain_id=domain_id, log_dir=Path(tmp) / "logs",
                   progress=lambda m: None, timeout=600.0)
        logs = {n: (Path(tmp) / "logs" / f"{n}.log").read_text(errors="replace") for n in ("simulator", "planner", "controller")}
    m = re.search(r"([0-9.]+) control periods per wall s", r.message)
    out = {"rate": float(m.group(1)) if m else float("nan"), "steps": r.steps, "finished": r.finished}
    j = re.search(r"lateness over the last (\d+) periods: median ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms; "
                  r"(\d+) overruns", r.message + logs["simulator"])
    if j:
        out["jitter"] = {"periods": int(j.group(1)), "p50_ms": float(j.group(2)), "p99_ms": float(j.group(3)),
                         "max_ms": float(j.group(4)), "overruns": int(j.group(5))}
    for n, text in logs.items():
        f = re.search(r"fast loop: (\d+) messages, ([0-9.]+) us of work per message \(([0-9.]+) us CPU, "
                      r"([0-9.]+) us CPU of it in the core\)", text)
        if f:
            msgs, work, cpu, core = int(f.group(1)), float(f.group(2)), float(f.group(3)), float(f.group(4))
            per_step = msgs / max(r.steps, 1)
            out[n] = {"work_us_per_period": work * per_step, "cpu_us_per_period": cpu * per_step,
                      "core_us_per_period": core * per_step, "messages_per_period": per_step}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper_3prrr")
    ap.add_argument("--until", type=float, default=0.3, help="s of sim time per run (default 0.3)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--decimate", type=int, default=1, help="publish pose, kinematic and controller state every N periods")
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--realtime", action="store_true",
                    help="run realtime_1khz (1 kHz wall-clock period) and report the period-start lateness")
    a = ap.parse_args(argv)
    if a.realtime:
        a.scenario = "realtime_1khz"
    runs = [run_once(a.scenario, a.until, a.decimate, a.domain_id) for _ in range(a.repeat)]
    rates = [r["rate"] for r in runs]
    load = os.getloadavg()[0]
    if a.realtime:
        js = [r["jitter"] for r in runs if "jitter" in r]
        print(f"ROS loop, {a.scenario}, realtime 1 kHz, 3 processes, {time.strftime('%Y-%m-%d')}, load average "
              f"{load:.2f}: period-start lateness (ms) per run:")
        print("| run | periods | p50 ms | p99 ms | max ms | overruns |\n|---|---|---|---|---|---|")
        for i, jj in enumerate(js):
            print(f"| {i + 1} | {jj['periods']} | {jj['p50_ms']:.3f} | {jj['p99_ms']:.3f} | {jj['max_ms']:.3f} | "
                  f"{jj['overruns']} |")
        if not js:
            print("no lateness figures in the simulator's log (not the fast path?)")
        return 0 if js and all(r["finished"] for r in runs) else 1
    print(f"ROS loop, {a.scenario}, lockstep, 3 processes, {time.strftime('%Y-%m-%d')}, load average {load:.2f}, "
          f"decimation {a.decimate}: median {statistics.median(rates):.0f} control periods per wall s "
          f"(runs: {', '.join(f'{x:.0f}' for x in rates)})")
    last = runs[-1]
    print("| node | messages / period | wall us / period | CPU us / period | of which core (CPU us) | "
          "ROS: serialization, DDS, loop (CPU us) |\n|---|---|---|---|---|---|")
    for n in ("simulator", "planner", "controller"):
        if n in last:
            d = last[n]
            print(f"| {n} | {d['messages_per_period']:.2f} | {d['work_us_per_period']:.0f} | {d['cpu_us_per_period']:.0f} | "
                  f"{d['core_us_per_period']:.0f} | {d['cpu_us_per_period'] - d['core_us_per_period']:.0f} |")
    return 0 if all(r["finished"] for r in runs) else 1


if __name__ == "__main__":
    raise SystemExit(main())
