"""`pkm sweep` at scale: the driver's, the scheduler's and the workers' peak memory and the driver's cost
per task, for 10^4 and 10^5 cheap runs on a LocalCluster.

    python bench/bench_sweep_scale.py --doc docs/scaling.md   # 2000, 10^4, 10^5 runs, 2 workers; the doc's tables
    python bench/bench_sweep_scale.py --runs 2000 20000 --workers 2

The study is config/studies/random_moves.yaml cut down to a cheap run: the 3RRR alone, fixed, moves
of 10 to 20 ms and a 50 ms hold, ten disturbances per move (so that the move's draw is shared by ten
runs), the compiled loop (a few ms per run, most of it the run's set-up).  Each size runs in a
fresh process that starts a LocalCluster of ``--workers`` worker processes (one thread each),
then ``pkm sweep STUDY --scheduler ADDRESS`` as its own process (the driver, which sizes the
chunk from the cluster's workers), and reports: the driver's peak resident memory and CPU time, the peak
resident memory of every worker and of the scheduler's process, the sweep's wall time and its
tasks and runs per second.  The memory of the largest size over the one before, per process,
and the driver's CPU per task between sizes (its start-up cancels) are the flatness the cluster
path is built for (at most 1.2).  Then the real study's cost: the compiled loop's CPU per run per
planner over the first ``--samples`` moves of random_moves.yaml, a worker's memory after them and
Dask's overhead over the same runs (:func:`per_planner`); from both, the cost of 10^6 runs and a
SLURM recipe sized from the measured memory, written into ``--doc`` between its markers.
"""
from __future__ import annotations

import argparse
import json
import math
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

CHEAP = {"configurations": "[3rrr]", "planners": "[fixed]", "time": "[0.01, 0.02]", "hold": "0.05"}


def cheap_study(n_runs: int, folder: Path) -> Path:
    """random_moves.yaml as a study of ``n_runs`` cheap runs (see the module docstring)."""
    lines = []
    for ln in (ROOT / "config/studies/random_moves.yaml").read_text().splitlines():
        key = ln.strip().split(":")[0]
        if ln.startswith("samples:"):
            ln = f"samples: {math.ceil(n_runs / 10)}"
        elif ln.startswith("name:"):
            ln = "name: sweep_scale"
        elif ln.startswith(("configurations:", "planners:")):
            ln = f"{key}: {CHEAP[key]}"
        elif ln.startswith("disturbance:"):  # 10 runs per move: the move's draw (its rejection sampling) shared
            ln = "disturbance: {fx: 0.0, fy: 0.0, mz: [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12, 0.14, 0.16, 0.18]}"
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


def per_planner(samples: int, workers: int) -> dict:
    """The real study's figures: the compiled loop's CPU s per run per planner over the first ``samples``
    moves of random_moves.yaml in this process (one process = one worker), this process's peak memory
    after them (a worker's: the same imports, kernels and runs), and Dask's overhead over the same runs
    on a LocalCluster of ``workers`` (bench/bench_sweep.py's definitions)."""
    import statistics

    sys.path.insert(0, str(HERE))
    import bench_sweep as S

    tmp = Path(tempfile.mkdtemp(prefix="sweep_cost_"))
    try:
        sf = S._study_file(samples, tmp)
        _, per, n = S.in_process(sf, ("compiled",))
        cpu = {pl: statistics.mean(c for _, c in v) for (_, pl), v in per.items()}
        counts = {pl: len(v) for (_, pl), v in per.items()}
        mix = sum(c for v in per.values() for _, c in v) / n
        peak = _peak_rss_mb()
        start = S.cluster_start(workers)
        wall, run_wall = S.on_dask(sf, workers, tmp)
        bytes_per_run = S.result_bytes_per_run(tmp / f"dask{workers}", n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    overhead = (workers * (wall - start) - run_wall) / run_wall
    return {"samples": samples, "runs": n, "cpu_per_run_s": cpu, "runs_per_planner": counts, "mix_cpu_per_run_s": mix,
            "worker_peak_mb": peak, "dask_workers": workers, "dask_wall_s": wall, "cluster_start_s": start,
            "dask_run_wall_s": run_wall, "dask_overhead": overhead, "bytes_per_run": bytes_per_run}


def _marginal_ms(a: dict, b: dict) -> float:
    """The driver's CPU per task between two sizes (its start-up, the same in both, cancels)."""
    return 1e3 * (b["driver_cpu_s"] - a["driver_cpu_s"]) / max(1, b["tasks"] - a["tasks"])


def _scale_table(res: list[dict], workers: int, load: float) -> list[str]:
    out = [f"LocalCluster of {workers} workers (one thread each), the driver a separate process (`--scheduler`), "
           f"{os.cpu_count()} cores, load average {load:.2f} at the end; the cheap study: 3RRR, fixed, "
           "10-20 ms moves, 50 ms hold, 10 disturbances per move, compiled loop", "",
           "| runs | chunk | tasks | wall s | runs / s | tasks / s | driver CPU s | driver CPU ms / task since the "
           "size before | driver peak MB | worker peak MB | scheduler process peak MB |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, x in enumerate(res):
        marg = f"{_marginal_ms(res[i - 1], x):.2f}" if i else "-"
        out.append(f"| {x['runs']:,} | {x['chunk']} | {x['tasks']:,} | {x['wall_s']:.0f} | {x['runs_per_s']:.0f} | "
                   f"{x['tasks_per_s']:.1f} | {x['driver_cpu_s']:.1f} | {marg} | {x['driver_peak_mb']:.0f} | "
                   f"{' / '.join(f'{v:.0f}' for v in x['worker_peak_mb'])} | {x['scheduler_peak_mb']:.0f} |")
    if len(res) >= 2:
        a0, a1 = res[-2], res[-1]
        flat = [a1["driver_peak_mb"] / a0["driver_peak_mb"], max(a1["worker_peak_mb"]) / max(a0["worker_peak_mb"]),
                a1["scheduler_peak_mb"] / a0["scheduler_peak_mb"]]
        out += ["", f"{a1['runs']:,} runs against {a0['runs']:,}: driver peak memory {flat[0]:.2f}x, worker peak memory "
                f"{flat[1]:.2f}x, scheduler process {flat[2]:.2f}x (flat: at most 1.2)"]
        if len(res) >= 3:
            m0, m1 = _marginal_ms(res[-3], a0), _marginal_ms(a0, a1)
            out[-1] += f"; the driver's CPU per task {m1:.2f} ms against {m0:.2f} ms at the smaller sizes ({m1 / m0:.2f}x)"
    return out


def _cost_table(c: dict, load: float) -> list[str]:
    out = [f"The compiled loop, the first {c['samples']} moves of config/studies/random_moves.yaml (every configuration "
           f"and planner: {c['runs']} runs) in one process, load average {load:.2f}; CPU s per run (= wall s on an idle "
           "core), the optimised planner optimising every move:", "",
           "| planner | runs | CPU s / run | runs / s per worker |", "|---|---|---|---|"]
    for pl, v in c["cpu_per_run_s"].items():
        out.append(f"| {pl} | {c['runs_per_planner'][pl]} | {v:.4f} | {1 / v:.1f} |")
    out.append(f"| the random_moves mix | {c['runs']} | {c['mix_cpu_per_run_s']:.4f} | {1 / c['mix_cpu_per_run_s']:.1f} |")
    out += ["", f"Memory per worker: {c['worker_peak_mb']:.0f} MB peak resident set of that process after the runs (the "
            "imports, the compiled kernels, the runs of every planner).",
            "", f"Dask's overhead: the same {c['runs']} runs by `pkm sweep` on a LocalCluster of {c['dask_workers']} workers "
            f"took {c['dask_wall_s']:.1f} s, {c['cluster_start_s']:.1f} s of it starting and closing the cluster; against "
            f"the runs' own wall times in the workers ({c['dask_run_wall_s']:.1f} s) the rest is "
            f"{100 * c['dask_overhead']:+.0f} % (scheduling, results, Parquet parts, the task log; tasks of "
            f"{math.ceil(c['runs'] / (4 * c['dask_workers']))} runs). Results: {c['bytes_per_run']:.0f} bytes per run on disk."]
    return out


def _million(c: dict, res: list[dict]) -> list[str]:
    from pkm_tools.sweep.execute import MAX_DEFAULT_CHUNK

    per_run = c["mix_cpu_per_run_s"] * (1.0 + max(0.0, c["dask_overhead"]))
    driver_ms = _marginal_ms(res[-2], res[-1]) if len(res) >= 2 else float("nan")
    tasks = 1e6 / MAX_DEFAULT_CHUNK
    ceiling = 1e3 * MAX_DEFAULT_CHUNK / driver_ms  # runs / s the driver can write
    out = [f"From the two tables above: a run of the random_moves mix costs {c['mix_cpu_per_run_s']:.4f} CPU s, "
           f"{per_run:.4f} s of a worker with Dask's overhead, so 10^6 runs are {1e6 * per_run / 3600:.0f} worker-hours "
           f"(config/studies/random_moves_cluster.yaml: 80 000 moves x 13 runs). In tasks of {MAX_DEFAULT_CHUNK} runs they are "
           f"{tasks:,.0f} tasks; at {driver_ms:.2f} ms of driver CPU per task the driver spends {tasks * driver_ms / 1e3:.0f} s "
           f"in all and writes at most {ceiling:,.0f} runs / s, which {ceiling * per_run:.0f} workers reach: beyond that "
           "the driver sets the pace (a larger `--chunk` raises the ceiling in proportion, as far as the driver's cost "
           "per task stays that of these tasks, which this bench does not measure). Its memory stays at the "
           f"{res[-1]['driver_peak_mb']:.0f} MB measured, and the parts take {1e6 * c['bytes_per_run'] / 1e9:.1f} GB.", "",
           "| workers | runs / s | wall time of 10^6 runs | set by |", "|---|---|---|---|"]
    for n in (2, 32, 128, 320, 1024):
        rate = min(n / per_run, ceiling)
        h = 1e6 / rate / 3600
        wall = f"{h:.1f} h" if h >= 1 else f"{60 * h:.0f} min"
        out.append(f"| {n} | {rate:,.0f} | {wall} | {'the workers' if n / per_run < ceiling else 'the driver'} |")
    return out


def _slurm(c: dict, res: list[dict]) -> list[str]:
    from pkm_tools.sweep.execute import MAX_DEFAULT_CHUNK

    peak = max([c["worker_peak_mb"]] + [max(x["worker_peak_mb"]) for x in res])
    # Dask pauses a worker at 80 % of its memory limit: the limit gives the peak a margin of 1 / 0.6
    limit = 100 * math.ceil(peak / 0.6 / 100)
    task_s = MAX_DEFAULT_CHUNK * c["mix_cpu_per_run_s"]
    per_run = c["mix_cpu_per_run_s"] * (1.0 + max(0.0, c["dask_overhead"]))
    ceiling = 1e3 * MAX_DEFAULT_CHUNK / _marginal_ms(res[-2], res[-1])
    jobs = max(1, int(ceiling * per_run // 32))  # as many workers as the driver keeps busy
    wall_min = 1e6 * per_run / (32 * jobs) / 60
    return [f"Sized from the measured peak of a worker ({peak:.0f} MB): a memory limit of {limit} MB per worker process "
            f"keeps that peak at {100 * peak / limit:.0f} % of it, below Dask's pause threshold (80 %); 32 worker "
            f"processes of one thread per 32-core job ask for {32 * limit / 1000:.1f} GB. A task of {MAX_DEFAULT_CHUNK} runs "
            f"takes about {task_s:.1f} s, so a job's end loses at most that much per worker, and `--lifetime` retires a "
            f"worker before its job's walltime, its tasks going to the others. {jobs} jobs ({32 * jobs} workers) are as "
            f"many as the driver keeps busy (the table above): 10^6 runs in about {wall_min:.0f} min.", "",
            "    # slurm_cluster.py: holds the cluster while the sweep runs (pip install dask-jobqueue in the same venv)",
            "    from dask_jobqueue import SLURMCluster",
            f"    cluster = SLURMCluster(queue=\"normal\", cores=32, processes=32, memory=\"{32 * limit / 1000:.1f}GB\",",
            "                           walltime=\"01:00:00\",",
            "                           worker_extra_args=[\"--lifetime\", \"55m\", \"--lifetime-stagger\", \"4m\"],",
            "                           job_script_prologue=[\"source /path/to/venv/bin/activate\"])",
            f"    cluster.adapt(minimum_jobs={jobs}, maximum_jobs={jobs})  # {32 * jobs} workers; an ended job is resubmitted",
            "    print(cluster.scheduler_address, flush=True)",
            "    input(\"sweep running; Enter stops the cluster\\n\")",
            "",
            "    python slurm_cluster.py &                               # prints tcp://HOST:PORT",
            "    pkm sweep config/studies/random_moves_cluster.yaml --out DIR --scheduler tcp://HOST:PORT",
            "",
            "Run the two where a process may live for the whole study (a login node's screen or tmux, or a "
            "long job of its own). Without `--chunk` the sweep sizes its tasks from the workers connected when it "
            "starts: start it once the first jobs run. If the driver stops (its own walltime, a signal), "
            "`pkm sweep ... --resume` with the same `--out` runs the tasks that have no part yet."]


def write_doc(doc: Path, sections: dict[str, list[str]], command: str) -> None:
    """Each section between ``<!-- scale:NAME:start -->`` and ``<!-- scale:NAME:end -->`` of ``doc``."""
    text = doc.read_text()
    for name, lines in sections.items():
        a, b = f"<!-- scale:{name}:start -->", f"<!-- scale:{name}:end -->"
        i, j = text.index(a), text.index(b)
        body = "\n".join([f"*Generated by `{command}`.*", ""] + lines)
        text = text[:i + len(a)] + "\n" + body + "\n" + text[j:]
    doc.write_text(text)


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, nargs="+", default=[2_000, 10_000, 100_000], help="study sizes, smallest first")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster")
    ap.add_argument("--samples", type=int, default=10, help="moves of random_moves.yaml timed per planner")
    ap.add_argument("--doc", type=Path, default=None, help="write the tables into this file (docs/scaling.md)")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="no measuring: the tables of an earlier run's output (its last line, the JSON of its figures)")
    ap.add_argument("--one", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.from_json is not None:
        saved = json.loads(a.from_json.read_text().strip().splitlines()[-1])
        return render(saved["scale"], saved["cost"], a.workers, saved["loads"], a.doc)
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
    loads = [os.getloadavg()[0]]
    cost = per_planner(a.samples, a.workers)
    loads.append(os.getloadavg()[0])
    render(res, cost, a.workers, loads, a.doc)
    print("\n" + json.dumps({"scale": res, "cost": cost, "loads": loads, "date": time.strftime("%Y-%m-%d")}))
    return res


def render(res: list[dict], cost: dict, workers: int, loads: list[float], doc: Path | None) -> list[dict]:
    """Print the tables of the figures measured (and write them into ``doc``)."""
    sections = {"record": _scale_table(res, workers, loads[0]), "cost": _cost_table(cost, loads[1]),
                "million": _million(cost, res), "slurm": _slurm(cost, res)}
    for lines in sections.values():
        print("\n".join(lines) + "\n")
    if doc is not None:
        write_doc(doc, sections, f"python bench/bench_sweep_scale.py --doc {doc}")
    return res


if __name__ == "__main__":
    main()
