"""The ROS 2 closed loop as three processes in lockstep: control periods per wall second,
and where the time goes in each node.

    python bench/bench_ros_loop.py                       # paper 3PRRR scenario, 0.3 s of sim time
    python bench/bench_ros_loop.py --scenario paper_3prrr_fixed --until 0.6 --repeat 3
    python bench/bench_ros_loop.py --decimate 10         # pose/kinematic/controller state every 10 periods
    python bench/bench_ros_loop.py --tf-decimation 1     # /tf every period (default: the node's, 5)
    python bench/bench_ros_loop.py --realtime --until 1.2  # realtime_1khz: period-start lateness (jitter)
    python bench/bench_ros_loop.py --record --repeat 3   # pkm launch --record: runs with and without, interleaved

Each run is ``pkm launch SCENARIO --until T`` (simulator, planner, controller as processes
over Fast DDS); the rate is the simulator's own count of control periods per wall second
from its first step to end_time (start-up excluded).  Each node logs, at shutdown, the work
per message of its fast loop and how much of it was the ROS-free core (sim.step,
planner.setpoints, controller.step); the rest is serialization, DDS and the loop.

``--realtime`` runs the ``realtime_1khz`` scenario instead (wall-clock mode, 1 kHz period,
the rotary gains that are stable at 1 kHz; ``--priority 50`` puts the simulator's and the
controller's fast loops under SCHED_FIFO) and reports the simulator's lateness of the period starts
against the wall-clock schedule (median, p99, max) and its overruns, next to the same figures of a bare Python loop on
the same schedule and priority run just before (what this machine allows any process).

``--record`` runs each repetition twice, without and with ``--record`` (interleaved, so the
load of other processes hits both alike), and reports for each the rate, the CPU time per
control period of every process (simulator, planner, controller, and the launcher, which
holds the recorder; from /proc, playing periods only: a loaded machine changes the wall rate
far more than the CPU per period), the part of it in each process's Fast DDS threads (a message
delivered to another process wakes that process's receive thread), the messages recorded per
period, and in realtime the periods stepped with zero efforts.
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


class _StatFile:
    """A /proc ``stat`` file kept open: each sample is one pread (opening the file costs ~80 us of
    CPU on this VM, and the sampler runs in the launcher process, beside the recorder).
    ``thread``: a thread's file; once the thread has ended, its last figure stands."""

    def __init__(self, path: str, thread: bool = False) -> None:
        self.thread, self.seen = thread, None
        try:
            self.fd: int | None = os.open(path, os.O_RDONLY)
        except OSError:
            self.fd = None

    def cpu_s(self) -> float | None:
        """utime + stime, s (None once the process is gone)."""
        try:
            text = os.pread(self.fd, 4096, 0).decode() if self.fd is not None else ""
        except OSError:
            text = ""
        if not text:
            return self.seen if self.thread else None
        f = text.rsplit(")", 1)[1].split()
        self.seen = (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
        return self.seen

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _dds_threads(pid: int) -> list[int]:
    """Thread ids of the Fast DDS threads of a process (named ``dds.*``: shared-memory and UDP
    receive, events; made when its participant starts)."""
    out = []
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            if Path(f"/proc/{pid}/task/{tid}/comm").read_text().startswith("dds."):
                out.append(int(tid))
        except OSError:  # a thread that just ended
            pass
    return out


#: appended to a process name: the key of :class:`_CpuSampler`'s figure for its Fast DDS threads
_DDS = " (DDS threads)"
_LAUNCHER = "launcher (recorder)"


class _CpuSampler:
    """CPU s of each node process and of this one (the launcher, with the recorder) between the
    first sample that sees the simulation stepping and the last one before it ends; and, under
    :data:`_DDS`, the part of each that Fast DDS's own threads used (a message delivered to
    another process wakes its receive thread: on a virtual machine each wake costs tens of us)."""

    def __init__(self, status) -> None:
        import threading

        self.status, self.first, self.last = status, None, None
        self.files: dict[str, list[_StatFile]] = {}  # {figure: the stat files it sums}
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def on_started(self, procs) -> None:
        pids = {n: p.pid for n, p in procs.procs.items()}
        pids[_LAUNCHER] = os.getpid()
        self.files = {n: [_StatFile(f"/proc/{p}/stat")] for n, p in pids.items()}
        self._pids = pids

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            k = self.status.steps
            if k <= 0 or not self.files:
                continue
            if not any(n.endswith(_DDS) for n in self.files):  # the nodes are up: their DDS threads exist
                tids = {n: _dds_threads(p) for n, p in self._pids.items()}
                if not all(tids.values()):  # not found in every process (yet): a 0 would be wrong, look again
                    continue
                self.files.update({n + _DDS: [_StatFile(f"/proc/{self._pids[n]}/task/{t}/stat", thread=True)
                                              for t in ts] for n, ts in tids.items()})
            cur = {n: [f.cpu_s() for f in fs] for n, fs in self.files.items()}
            if any(v is None for vs in cur.values() for v in vs):
                continue
            cur = {n: sum(vs) for n, vs in cur.items()}
            if self.first is None:
                self.first = (k, cur)
            elif k > (self.last or self.first)[0]:  # a new step: CPU after the last one (the drain) is not per period
                self.last = (k, cur)

    def per_period_us(self) -> dict[str, float]:
        self._stop.set()
        self._th.join()
        for fs in self.files.values():
            for f in fs:
                f.close()
        return {n: v for n, v in self._us().items() if not n.endswith(_DDS)}

    def dds_per_period_us(self) -> dict[str, float]:
        """{process: CPU us per period of its Fast DDS threads} (part of :meth:`per_period_us`)."""
        return {n[:-len(_DDS)]: v for n, v in self._us().items() if n.endswith(_DDS)}

    def _us(self) -> dict[str, float]:
        """Every figure in CPU us per control period ({} without two samples)."""
        if self.first is None or self.last is None:
            return {}
        (k0, c0), (k1, c1) = self.first, self.last
        return {n: 1e6 * (c1[n] - c0[n]) / (k1 - k0) for n in c1}


def run_once(scenario: str, until: float, decimate: int, domain_id: int | None, priority: int | None = None,
             tf_decimation: int | None = None, record: bool = False, realtime_factor: float | None = None) -> dict:
    from pkm_tools.launch import LaunchResult, launch

    overrides: dict[str, dict] = {"simulator": {}, "controller": {}}
    if decimate > 1:
        overrides = {"simulator": {"state_decimation": decimate, "marker_rate": 0.0},
                     "controller": {"state_decimation": decimate}}
    if tf_decimation is not None:
        overrides["simulator"]["tf_decimation"] = tf_decimation
    if realtime_factor is not None:  # realtime: sim s per wall s (0.5: a 2 ms wall period for 1 ms of sim)
        overrides["simulator"]["realtime_factor"] = realtime_factor
    if priority is not None:  # the two fast loops of the control cycle
        overrides["simulator"]["realtime_priority"] = priority
        overrides["controller"]["realtime_priority"] = priority
    status = LaunchResult()
    sampler = _CpuSampler(status)
    with tempfile.TemporaryDirectory() as tmp:
        r = launch(scenario, until=until, overrides=overrides, domain_id=domain_id, log_dir=Path(tmp) / "logs",
                   progress=lambda m: None, timeout=600.0, record=Path(tmp) / "bag" if record else None,
                   status=status, on_started=sampler.on_started)
        logs = {n: (Path(tmp) / "logs" / f"{n}.log").read_text(errors="replace") for n in ("simulator", "planner", "controller")}
    m = re.search(r"([0-9.]+) control periods per wall s", r.message)
    out = {"rate": float(m.group(1)) if m else float("nan"), "steps": r.steps, "finished": r.finished,
           "record": record, "cpu_us": sampler.per_period_us(), "dds_us": sampler.dds_per_period_us()}
    if record:
        out["counts"] = dict(r.counts)
        out["recorded_per_period"] = sum(r.counts.values()) / max(r.steps, 1)
    j = re.search(r"lateness over the last (\d+) periods: median ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms; "
                  r"(\d+) overruns(?:; (\d+) periods with zero efforts)?", r.message + logs["simulator"])
    if j:
        out["jitter"] = {"periods": int(j.group(1)), "p50_ms": float(j.group(2)), "p99_ms": float(j.group(3)),
                         "max_ms": float(j.group(4)), "overruns": int(j.group(5)),
                         "zero_periods": int(j.group(6)) if j.group(6) else -1}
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
    ap.add_argument("--realtime-factor", type=float, default=None,
                    help="with --realtime: the simulator's realtime_factor (sim s per wall s; default the "
                         "scenario's 1.0): below 1 gives a slower machine the headroom a faster one has at 1 kHz")
    ap.add_argument("--record", action="store_true",
                    help="each repetition without and with pkm launch --record (interleaved): rate, CPU per period "
                         "of every process, zero-effort periods")
    a = ap.parse_args(argv)
    if a.record:
        return _record_main(a)
    if a.realtime:
        a.scenario = "realtime_1khz"
    runs, bare = [], []
    for _ in range(a.repeat):
        if a.realtime:  # the floor first, then the node set, alternately
            prio = a.priority if a.priority is not None else _scenario_priority(a.scenario)
            f = 1.0 if a.realtime_factor is None else a.realtime_factor
            bare.append(bare_loop(int(round(a.until * 1000)), prio, int(round(1_000_000 / f))))
        runs.append(run_once(a.scenario, a.until, a.decimate, a.domain_id, a.priority, a.tf_decimation,
                             realtime_factor=a.realtime_factor))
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


#: runs of a --record comparison made at most, until one has its CPU figures (a short realtime run
#: can end before the launcher's first status answer: its sampler then sees no stepping window)
_CPU_ATTEMPTS = 3


def _median_of(xs: list[float | None]) -> float:
    """The median of the figures measured (None: a run without it); nan if none was."""
    got = [x for x in xs if x is not None and x == x]
    return statistics.median(got) if got else float("nan")


def _capacity(a: argparse.Namespace, runs: dict[bool, list[dict]], need: dict[bool, float]) -> None:
    """Realtime: the CPU the loop needs per wall period against what the machine's CPUs give in one.

    ``need``: the median total CPU us per period, unrecorded (False) and recorded (True).  A run
    that needs more than its CPUs give in a period cannot keep the schedule, whatever the
    placement; under the CPU layout the simulator and the controller also share one CPU."""
    from pkm_tools.launch import cpu_layout

    f = 1.0 if a.realtime_factor is None else a.realtime_factor
    period_us = 1000.0 / f  # realtime_1khz: 1 ms of sim time per period
    n = len(cpu_layout.allowed_cpus()) or (os.cpu_count() or 1)
    pair = {rec: _median_of([r["cpu_us"]["simulator"] + r["cpu_us"]["controller"]
                             if {"simulator", "controller"} <= set(r["cpu_us"]) else None for r in runs[rec]])
            for rec in (False, True)}
    line = (f"\nCPU needed per {period_us:g} us wall period, against the {n} CPUs' {n * period_us:.0f} us: "
            f"none {need[False]:.0f} us ({100 * need[False] / (n * period_us):.0f} %), --record {need[True]:.0f} us "
            f"({100 * need[True] / (n * period_us):.0f} %).  Simulator + controller: none {pair[False]:.0f} us, "
            f"--record {pair[True]:.0f} us")
    lay = cpu_layout.layout("auto", recording=True, realtime=True)
    if lay is not None:
        line += (f" ({100 * pair[True] / period_us:.0f} % of the one CPU they share under the CPU layout "
                 f"when recording: {cpu_layout.describe(lay)})")
    print(line + ".")


def _record_main(a: argparse.Namespace) -> int:
    """--record: the cost of recording, runs with and without it side by side."""
    if a.realtime:
        a.scenario = "realtime_1khz"
    runs: dict[bool, list[dict]] = {False: [], True: []}
    repeated = 0
    for _ in range(a.repeat):
        for rec in (False, True):
            for attempt in range(_CPU_ATTEMPTS):
                r = run_once(a.scenario, a.until, a.decimate, a.domain_id, a.priority, a.tf_decimation,
                             record=rec, realtime_factor=a.realtime_factor)
                if r["cpu_us"] or attempt == _CPU_ATTEMPTS - 1:
                    break
                repeated += 1  # the CPU window was not seen: run it again (a missing figure is not a 0)
            runs[rec].append(r)
    load = os.getloadavg()[0]
    procs = ("simulator", "planner", "controller", _LAUNCHER)
    med = statistics.median
    mode = "lockstep"
    if a.realtime:
        f = 1.0 if a.realtime_factor is None else a.realtime_factor
        mode = f"realtime {1.0 / f:g} ms wall period (realtime_factor {f:g})"
    if a.decimate > 1:
        mode += f", pose, kinematic and controller state every {a.decimate} periods (state_decimation), no markers"
    print(f"ROS loop, {a.scenario}, {mode}, 3 processes, "
          f"{a.until:g} s of sim time, {a.repeat} runs each without and with --record (interleaved), "
          f"{time.strftime('%Y-%m-%d')}, load average {load:.2f}; medians:")
    head = "| recording | periods per wall s | " + " | ".join(f"{p} CPU us / period" for p in procs) + \
        " | total CPU us / period |"
    if a.realtime:
        head += " p99 lateness ms | overruns | periods with zero efforts |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    total = {rec: _median_of([sum(r["cpu_us"].values()) if r["cpu_us"] else None for r in runs[rec]])
             for rec in (False, True)}
    for rec in (False, True):
        rs = runs[rec]
        cpu = {p: _median_of([r["cpu_us"].get(p) for r in rs]) for p in procs}
        row = f"| {'--record' if rec else 'none'} | {med([r['rate'] for r in rs]):.0f} | " + \
            " | ".join(f"{cpu[p]:.0f}" for p in procs) + f" | {total[rec]:.0f} |"
        if a.realtime:
            js = [r["jitter"] for r in rs if "jitter" in r]
            row += (f" {med([j['p99_ms'] for j in js]):.3f} | {med([j['overruns'] for j in js]):.0f} | "
                    f"{max(j['zero_periods'] for j in js)} (max) |" if js else " - | - | - |")
        print(row)
    dds = {rec: {p: _median_of([r["dds_us"].get(p) for r in runs[rec]]) for p in procs} for rec in (False, True)}
    print("\nOf the CPU per period above, Fast DDS's own threads (receive, events), none -> --record: "
          + ", ".join(f"{p} {dds[False][p]:.0f} -> {dds[True][p]:.0f} us" for p in procs)
          + f"; messages recorded per control period: {med([r.get('recorded_per_period', 0.0) for r in runs[True]]):.2f}.")
    base = [sum(r["cpu_us"].values()) for r in runs[False] if r["cpu_us"]]
    withr = [sum(r["cpu_us"].values()) for r in runs[True] if r["cpu_us"]]
    if base and withr and not a.realtime:
        print(f"\nRecording's cost: {100 * (med(withr) / med(base) - 1):.0f} % more CPU per period; lockstep rate "
              f"{med([r['rate'] for r in runs[True]]) / med([r['rate'] for r in runs[False]]):.2f}x of the run without.")
    if a.realtime and base and withr:
        _capacity(a, runs, total)
    unmeasured = sum(not r["cpu_us"] for rs in runs.values() for r in rs)
    if unmeasured:
        print(f"\nCPU figures are the medians of the runs that have them: {unmeasured} run(s) had none after "
              f"{_CPU_ATTEMPTS} attempts.")
    if repeated:
        print(f"\n{repeated} run(s) repeated: the launcher had no step count from the simulator while they ran "
              "(its status service answered only after the end), so their CPU per period was not measured.")
    bad = [r for r in runs[True] if r.get("counts") and min(r["counts"].get(t, 0) for t in ("/clock", "/joint_states"))
           < r["steps"] + 1]
    if bad:
        print(f"INCOMPLETE BAG in {len(bad)} run(s): {bad[0]['counts']}")
    return 0 if all(r["finished"] for rs in runs.values() for r in rs) and not bad else 1


if __name__ == "__main__":
    raise SystemExit(main())
