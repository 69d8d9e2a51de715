"""`pkm sweep` at scale: the driver's, the scheduler's and the workers' peak memory and the driver's cost
per task, for 10^4 and 10^5 cheap runs on a LocalCluster.

    python bench/bench_sweep_scale.py                  # 10^4, then 10^5 runs, 2 workers (about 10 minutes)
    python bench/bench_sweep_scale.py --runs 2000 20000 --workers 2

The study is config/studies/random_moves.yaml cut down to a cheap run: the 3RRR alone (one run per
move), moves of 10 to 20 ms with no hold, the compiled loop (a few ms per run, most of it the
run's set-up).  Each size runs in a fresh process that starts a LocalCluster of ``--workers``
worker processes (one thread each), then ``pkm sweep STUDY --scheduler ADDRESS --limit N`` as
its own process (the driver, which sizes the chunk from the cluster's workers), and reports:
the driver's peak resident memory and CPU time (its cost per task = CPU / tasks), the peak
resident memory of every worker and of the scheduler's process, the sweep's wall time and its
tasks and runs per second.  The memory of the largest size over the smallest's, per process,
is the flatness the cluster path is built for (at most 1.2).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CHEAP = {"configurations": "[3rrr]", "planners": "[fixed]", "time": "[0.01, 0.02]", "hold": "0.0"}


def cheap_study(n_runs: int, folder: Path) -> Path:
    """random_moves.yaml as a study of ``n_runs`` cheap runs (see the module docstring)."""
    lines = []
    for ln in (ROOT / "config/studies/random_moves.yaml").read_text().splitlines():
        key = ln.strip().split(":")[0]
        if ln.startswith("samples:"):
            ln = f"samples: {n_runs}"
        elif ln.startswith("name:"):
            ln = "name: sweep_scale"
        elif ln.startswith(("configurations:", "planners:")):
            ln = f"{key}: {CHEAP[key]}"
        elif ln.startswith("  ") and key in ("time", "hold"):
            ln = f"  {key}: {CHEAP[key]}"
        lines.append(ln)
    p = folder / "sweep_scale.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


_DRIVER = """
import resource, sys, time
from pkm_tools.sweep.cli import main
t0, c0 = time.perf_counter(), time.process_time()
rc = main(sys.argv[1:])
ru = resource.getrusage(resource.RUSAGE_SELF)
print("DRIVER", rc, time.perf_counter() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, flush=True)
"""


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one(n_runs: int, workers: int) -> dict:
    """One size: its own LocalCluster, the driver as a process, the measured figures."""
    import dask
    from distributed import Client, LocalCluster

    from pkm_tools.sweep.store import Store

    tmp = Path(tempfile.mkdtemp(prefix="sweep_scale_"))
    sf = cheap_study(n_runs, tmp)
    out = tmp / "out"
    from pkm_tools.sweep.execute import WORKER_CONFIG

    with dask.config.set(WORKER_CONFIG), \
            LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
        before = client.run(_peak_rss_mb)
        r = subprocess.run([sys.executable, "-c", _DRIVER, str(sf), "--out", str(out), "--scheduler",
                            cluster.scheduler_address], capture_output=True, text=True, cwd=ROOT,
                           env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=7200)
        worker_peak = client.run(_peak_rss_mb)
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("DRIVER")]
    if r.returncode != 0 or not line:
        raise RuntimeError(f"the sweep of {n_runs} runs failed: {r.stderr[-3000:]}")
    _, rc, wall, cpu, drss = line[-1].split()
    m = Store(out).manifest()
    n_tasks = int(m["n_tasks"])
    done = len(Store(out).finished(m))
    shutil.rmtree(tmp, ignore_errors=True)
    return {"runs": n_runs, "workers": workers, "chunk": int(m["chunk"]), "tasks": n_tasks, "tasks_done": done,
            "wall_s": float(wall), "driver_cpu_s": float(cpu), "driver_peak_mb": float(drss),
            "driver_cpu_per_task_ms": 1e3 * float(cpu) / n_tasks, "tasks_per_s": n_tasks / float(wall),
            "runs_per_s": n_runs / float(wall), "worker_peak_mb": sorted(worker_peak.values()),
            "worker_start_mb": sorted(before.values()), "scheduler_peak_mb": _peak_rss_mb()}


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, nargs="+", default=[10_000, 100_000], help="study sizes, smallest first")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster")
    ap.add_argument("--one", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print("RESULT " + json.dumps(one(a.one, a.workers)), flush=True)
        return []
    res = []
    for n in a.runs:
        r = subprocess.run([sys.executable, __file__, "--one", str(n), "--workers", str(a.workers)], capture_output=True,
                           text=True, timeout=7200)
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
        if r.returncode != 0 or not lines:
            raise RuntimeError(f"size {n}: {r.stderr[-3000:]}")
        res.append(json.loads(lines[-1][7:]))
    load = os.getloadavg()
    print(f"pkm sweep at scale: {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores, load average {load[0]:.2f} at the end; "
          f"LocalCluster of {a.workers} workers, the driver a separate process (--scheduler), the cheap study of "
          "bench/bench_sweep_scale.py (3RRR, 10-20 ms moves, compiled loop)")
    print("| runs | chunk | tasks | wall s | runs / s | tasks / s | driver CPU ms / task | driver peak MB | "
          "worker peak MB | scheduler process peak MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for x in res:
        print(f"| {x['runs']:,} | {x['chunk']} | {x['tasks']:,} | {x['wall_s']:.0f} | {x['runs_per_s']:.0f} | "
              f"{x['tasks_per_s']:.1f} | {x['driver_cpu_per_task_ms']:.2f} | {x['driver_peak_mb']:.0f} | "
              f"{' / '.join(f'{v:.0f}' for v in x['worker_peak_mb'])} | {x['scheduler_peak_mb']:.0f} |")
    if len(res) >= 2:
        a0, a1 = res[0], res[-1]
        print(f"\nlargest / smallest ({a1['runs']:,} / {a0['runs']:,} runs): driver peak memory "
              f"{a1['driver_peak_mb'] / a0['driver_peak_mb']:.2f}x, worker peak memory "
              f"{max(a1['worker_peak_mb']) / max(a0['worker_peak_mb']):.2f}x, scheduler process "
              f"{a1['scheduler_peak_mb'] / a0['scheduler_peak_mb']:.2f}x, driver CPU per task "
              f"{a1['driver_cpu_per_task_ms'] / a0['driver_cpu_per_task_ms']:.2f}x (flat: at most 1.2)")
    print("\n" + json.dumps(res))
    return res


if __name__ == "__main__":
    main()
