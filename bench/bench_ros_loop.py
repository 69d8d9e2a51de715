"""The ROS 2 closed loop as three processes in lockstep: control periods per wall second,
and where the time goes in each node (issue 6, item 4).

    python bench/bench_ros_loop.py                       # paper 3PRRR scenario, 0.3 s of sim time
    python bench/bench_ros_loop.py --scenario paper_3prrr_fixed --until 0.6 --repeat 3
    python bench/bench_ros_loop.py --decimate 10         # pose/kinematic/controller state every 10 periods
    python bench/bench_ros_loop.py --tf-decimation 1     # /tf every period (default: the node's, 5)
    python bench/bench_ros_loop.py --realtime --until 1.2  # realtime_1khz: period-start lateness (jitter)

Each run is ``pkm launch SCENARIO --until T`` (simulator, planner, controller as processes
over Fast DDS); the rate is the simulator's own count of control periods per wall second
from its first step to end_time (start-up excluded).  Each node logs, at shutdown, the work
per message of its fast loop and how much of it was the ROS-free core (sim.step,
planner.setpoints, controller.step); the rest is serialization, DDS and the loop.

``--realtime`` runs the ``realtime_1khz`` scenario instead (wall-clock mode, 1 kHz period,
the rotary gains that are stable at 1 kHz; ``--priority 50`` puts the simulator's and the
controller's fast loops under SCHED_FIFO) and reports the simulator's lateness of the period starts against the wall-clock schedule
(median, p99, max) and its overruns, next to the same figures of a bare Python loop on
the same schedule and priority run just before (what this machine allows any process).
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


def run_once(scenario: str, until: float, decimate: int, domain_id: int | None, priority: int | None = None,
             tf_decimation: int | None = None) -> dict:
    from pkm_tools.launch import launch

    overrides: dict[str, dict] = {"simulator": {}, "controller": {}}
    if decimate > 1:
        overrides = {"simulator": {"state_decimation": decimate, "marker_rate": 0.0},
                     "controller": {"state_decimation": decimate}}
    if tf_decimation is not None:
        overrides["simulator"]["tf_decimation"] = tf_decimation
    if priority is not None:  # the two fast loops of the control cycle
        overrides["simulator"]["realtime_priority"] = priority
        overrides["controller"]["realtime_priority"] = priority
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


# The machine's own floor, measured side by side with each realtime run: a bare Python loop that
# sleeps to a 1 kHz schedule, does ~0.15 ms of work per period (the simulator's step and publish
# take ~0.15-0.3 ms) and catches up late periods the way the simulator node does.
_BARE_LOOP = """
import os, sys, time
prio, n, period = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
if prio > 0:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except OSError:
        pass
late, overruns = [], 0
nxt = time.monotonic_ns() + period
while len(late) < n:
    now = time.monotonic_ns()
    if nxt > now:
        time.sleep((nxt - now) * 1e-9)
    now = time.monotonic_ns()
    late.append(now - nxt)
    nxt += period
    if now - nxt > 10 * period:
        overruns += 1
        nxt = now + period
    x = 0
    for i in range(3000):
        x += i
late.sort()
print(late[len(late) // 2] * 1e-6, late[int(0.99 * len(late))] * 1e-6, late[-1] * 1e-6, overruns)
"""


def bare_loop(periods: int, priority: int, period_ns: int = 1_000_000) -> dict:
    """Period-start lateness (ms) of :data:`_BARE_LOOP` run in a fresh process at ``priority``."""
    import subprocess

    out = subprocess.run([sys.executable, "-c", _BARE_LOOP, str(priority), str(periods), str(period_ns)],
                         capture_output=True, text=True, check=True, timeout=120).stdout.split()
    return {"p50_ms": float(out[0]), "p99_ms": float(out[1]), "max_ms": float(out[2]), "overruns": int(out[3])}


def _scenario_priority(scenario: str) -> int:
    """The simulator's realtime_priority in a bundled scenario (0 if it sets none)."""
    from pkm_sim.params import load_node_parameters
    from pkm_tools.launch import scenario_path

    return int(load_node_parameters(scenario_path(scenario), "/simulator").get("realtime_priority", 0))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="paper_3prrr")
    ap.add_argument("--until", type=float, default=0.3, help="s of sim time per run (default 0.3)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--decimate", type=int, default=1, help="publish pose, kinematic and controller state every N periods")
    ap.add_argument("--tf-decimation", type=int, default=None,
                    help="the simulator's tf_decimation (/tf every N periods, 0 = none; default: the node's)")
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--priority", type=int, default=None,
                    help="realtime_priority of the simulator and the controller (SCHED_FIFO 1-99, 0 = normal "
                         "scheduling; default: the scenario's)")
    ap.add_argument("--realtime", action="store_true",
                    help="run realtime_1khz (1 kHz wall-clock period) and report the period-start lateness")
    a = ap.parse_args(argv)
    if a.realtime:
        a.scenario = "realtime_1khz"
    runs, bare = [], []
    for _ in range(a.repeat):
        if a.realtime:  # the floor first, then the node set, alternately
            prio = a.priority if a.priority is not None else _scenario_priority(a.scenario)
            bare.append(bare_loop(int(round(a.until * 1000)), prio))
        runs.append(run_once(a.scenario, a.until, a.decimate, a.domain_id, a.priority, a.tf_decimation))
    rates = [r["rate"] for r in runs]
    load = os.getloadavg()[0]
    if a.realtime:
        js = [r["jitter"] for r in runs if "jitter" in r]
        prio = a.priority if a.priority is not None else _scenario_priority(a.scenario)
        print(f"ROS loop, {a.scenario}, realtime 1 kHz, 3 processes, simulator and controller realtime_priority {prio}, "
              f"{time.strftime('%Y-%m-%d')}, load average {load:.2f}: period-start lateness (ms) per run, and that "
              "of a bare Python 1 kHz loop at the same priority run just before it (the machine's floor):")
        print("| run | periods | p50 ms | p99 ms | max ms | overruns | bare loop p50 ms | bare loop p99 ms | "
              "bare loop max ms |\n|---|---|---|---|---|---|---|---|---|")
        for i, (jj, b) in enumerate(zip(js, bare)):
            print(f"| {i + 1} | {jj['periods']} | {jj['p50_ms']:.3f} | {jj['p99_ms']:.3f} | {jj['max_ms']:.3f} | "
                  f"{jj['overruns']} | {b['p50_ms']:.3f} | {b['p99_ms']:.3f} | {b['max_ms']:.3f} |")
        if not js:
            print("no lateness figures in the simulator's log (not the fast path?)")
        return 0 if js and all(r["finished"] for r in runs) else 1
    print(f"ROS loop, {a.scenario}, lockstep, 3 processes, {time.strftime('%Y-%m-%d')}, load average {load:.2f}, "
          f"decimation {a.decimate}"
          + (f", tf_decimation {a.tf_decimation}" if a.tf_decimation is not None else "")
          + f": median {statistics.median(rates):.0f} control periods per wall s "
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
