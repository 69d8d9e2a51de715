"""`pkm sweep` throughput: runs per second per planner, compiled and Python loop side by side, Dask
scaling 1 -> 2 workers, overhead.

    python bench/bench_sweep.py                 # the first 4 samples of config/studies/random_moves.yaml
    python bench/bench_sweep.py --samples 1 --no-dask

The same runs (the first ``--samples`` draws of the study: every configuration and planner on
the same moves) are timed three ways:

1. a plain in-process loop of :func:`pkm_tools.sweep.runner.run_one` (no Dask, no files), each run
   by the Python loop (``--loop python``) and by the compiled loop (``--loop compiled``, the
   default), in alternating order run by run: the CPU time of each run, grouped by planner (runs
   per second in one process = per worker), and the ratio of the two;
2. ``pkm sweep`` on a LocalCluster of 1 worker process, then of 2, whole sweep wall time
   (cluster start, tasks, Parquet parts, manifest): the scaling is wall(1) / wall(2), the
   overhead per run (wall(1) - cluster start - loop) / loop, with loop the mean of the plain
   loop run before and again after the cluster runs (the machine's speed drifts over minutes).

The loop runs with the thread counts of a Dask worker (:data:`WORKER_THREAD_ENV`, one BLAS thread), and
the optimized planner's disk cache is off (``PKM_CACHE_DIR=""``) and its memory cache cleared
before each mode, so that every mode optimises every move (as a study of distinct moves does).

A load probe first: the plain-numpy simulator row of ``make bench`` (100 periods of the paper
feed-forward), whose figure on the idle machine is :data:`IDLE_PROBE_US`; the ratio now / idle is
the load factor by which the figures here exceed the idle machine's.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parent))
os.environ["PKM_CACHE_DIR"] = ""  # every mode optimises every move (no disk cache, workers inherit it)
#: The thread counts a Dask nanny exports to each worker it starts (``distributed.nanny.pre-spawn-environ``):
#: the plain loop runs as a sweep's worker does, and so does every process started from here.  With the
#: default BLAS pools (one thread per core) the idle pool threads of a process that runs compiled
#: kernels take CPU time that a worker does not spend (the process's CPU above its own thread's).
WORKER_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
os.environ.update(WORKER_THREAD_ENV)  # before numpy loads its BLAS

#: us per 1 ms period of "plain numpy (Simulator backend=numpy) kkt_rk4" on an idle machine of
#: the bench's kind (2 cores): the load probe's reference.
IDLE_PROBE_US = 476.28


def load_probe(repeats: int = 3) -> float:
    """us per period of the plain-numpy simulator row of ``make bench`` (median of ``repeats``)."""
    import bench_sim as B

    sc = B.paper_feedforward()
    (row,) = B.measure([B.bench_simulator(sc, "kkt_rk4", 1, repeats=repeats, max_periods=100, backend="numpy")])
    return row.us_per_period


def _study_file(samples: int, tmp: Path) -> Path:
    """config/studies/random_moves.yaml with ``samples`` draws (its first draws: the same moves)."""
    src = (HERE.parent / "config/studies/random_moves.yaml").read_text()
    lines = [f"samples: {samples}" if ln.startswith("samples:") else ln for ln in src.splitlines()]
    p = tmp / "bench_random_moves.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def in_process(study_file: Path, loops: tuple[str, ...] = ("compiled",)
               ) -> tuple[float, dict[tuple[str, str], list[tuple[float, float]]], int]:
    """Wall time of the plain loop, per (loop, planner) the (wall, CPU) seconds of each run, the number
    of runs.  With two loops each run is run by both, their order alternating from run to run, the
    optimised planner's memory cache cleared before each (every run optimises its move)."""
    from pkm_planner import optimized
    from pkm_tools.sweep.runner import run_one
    from pkm_tools.sweep.study import load_study

    st = load_study(study_file)
    per: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for loop in loops:  # a worker's steady state: its kernels loaded (the first run of a process loads them)
        run_one(st, st.run(0), loop)
    t0 = time.perf_counter()
    n = 0
    for s in range(st.samples):
        d = st.draws(s)
        for c in range(len(st.combinations)):
            p = st.run(s * len(st.combinations) + c, d)
            for loop in (loops if n % 2 == 0 else tuple(reversed(loops))):
                optimized.clear_cache()
                t, cpu = time.perf_counter(), time.process_time()
                row = run_one(st, p, loop)
                per.setdefault((loop, row["planner"]), []).append((time.perf_counter() - t, time.process_time() - cpu))
            n += 1
    return time.perf_counter() - t0, per, st.n_runs


def on_dask(study_file: Path, workers: int, tmp: Path) -> tuple[float, float]:
    """Wall time of ``pkm sweep --workers N`` (the whole command: cluster, tasks, files) and the
    sum of the runs' wall times measured in the workers."""
    import contextlib
    import io

    from pkm_tools.sweep.execute import SweepOptions, run_sweep

    out = tmp / f"dask{workers}"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(io.StringIO()):
        rc = run_sweep(study_file, SweepOptions(out=out, workers=workers))
    wall = time.perf_counter() - t0
    if rc != 0:
        raise RuntimeError(f"pkm sweep --workers {workers} returned {rc}")
    from pkm_tools.sweep.store import read_table

    return wall, float(sum(read_table(out).column("wall_time_s").to_pylist()))


def cluster_start(workers: int) -> float:
    """s to start and close a LocalCluster of ``workers`` processes and its client (no tasks): the
    fixed cost of a `pkm sweep` on the local machine, apart from the per-run overhead."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    from pkm_tools.sweep.execute import WORKER_CONFIG

    t0 = time.perf_counter()
    with dask.config.set(WORKER_CONFIG), LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
    return time.perf_counter() - t0


def _timed_loop(study_file: str) -> tuple[float, float]:
    """(wall s, CPU s of the calling thread) of the plain loop over ``study_file``: a task for a
    worker as well as a call here (imports inside: a worker process has only the installed code)."""
    t, c = time.perf_counter(), time.thread_time()
    in_process(Path(study_file))
    return time.perf_counter() - t, time.thread_time() - c


def worker_vs_process(study_file: Path, rounds: int) -> list[tuple[float, float]]:
    """The same plain loop in this process and as one task on a 1-worker LocalCluster, in
    alternating order round by round: per round (worker wall / process wall, worker CPU /
    process CPU).  One process runs at a time; the ratios hold only what the worker adds."""
    import logging

    from distributed import Client, LocalCluster

    out = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.submit(_timed_loop, str(study_file), pure=False).result()  # both warm: imports, kernels
        _timed_loop(str(study_file))
        for r in range(rounds):
            if r % 2 == 0:
                here = _timed_loop(str(study_file))
                there = client.submit(_timed_loop, str(study_file), pure=False).result()
            else:
                there = client.submit(_timed_loop, str(study_file), pure=False).result()
                here = _timed_loop(str(study_file))
            out.append((there[0] / here[0], there[1] / here[1]))
    return out


def machine_scaling(study_file: Path, rounds: int) -> list[float]:
    """What this machine gives two processes without Dask: per round, the plain loop in one
    process alone, then in two processes at once; the ratio 2 x alone / pair (2.0 = perfect)."""
    import subprocess

    code = ("import sys; sys.path[:0] = [{h!r}, {r!r}]; import bench_sweep as B; from pathlib import Path; "
            "B.in_process(Path({f!r})); print(B._timed_loop({f!r})[0])").format(h=str(HERE), r=str(HERE.parent),
                                                                            f=str(study_file))
    out = []
    for _ in range(rounds):
        alone = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                     check=True).stdout.split()[-1])
        ps = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True) for _ in range(2)]
        pair = [float(p.communicate()[0].split()[-1]) for p in ps]
        out.append(2.0 * alone / max(pair))
    return out


def result_bytes_per_run(out: Path, n: int) -> float:
    return sum(f.stat().st_size for f in (out / "runs").glob("*.parquet")) / n


def main(argv: list[str] | None = None) -> dict:
    from pkm_tools.sweep.execute import default_chunk

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=4, help="draws of random_moves.yaml (13 runs each)")
    ap.add_argument("--no-dask", action="store_true", help="only the in-process loop")
    ap.add_argument("--worker-vs-process", type=int, metavar="ROUNDS", default=0,
                    help="only: the same loop here and in a 1-worker LocalCluster, alternating, ROUNDS rounds")
    ap.add_argument("--machine-scaling", type=int, metavar="ROUNDS", default=0,
                    help="only: the loop in 1 process alone, then 2 at once (no Dask), ROUNDS rounds")
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    res: dict = {}
    if a.worker_vs_process or a.machine_scaling:
        try:
            sf = _study_file(a.samples, tmp)
            if a.worker_vs_process:
                r = res["worker_vs_process"] = worker_vs_process(sf, a.worker_vs_process)
                print(f"the same {a.samples}-move loop as a task in a 1-worker LocalCluster / in this process, "
                      f"{len(r)} rounds alternating (load average {os.getloadavg()[0]:.1f}): wall "
                      + ", ".join(f"{w:.2f}" for w, _ in r) + "; CPU of the running thread "
                      + ", ".join(f"{c:.2f}" for _, c in r)
                      + f"; median wall ratio {statistics.median(w for w, _ in r):.2f}")
            if a.machine_scaling:
                r = res["machine_scaling"] = machine_scaling(sf, a.machine_scaling)
                print(f"this machine without Dask: 2 x (loop alone) / (two loops at once), {len(r)} rounds: "
                      + ", ".join(f"{x:.2f}x" for x in r) + f"; median {statistics.median(r):.2f}x (the ceiling of "
                      "any 1 -> 2 worker scaling here)")
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return res
    try:
        probe = load_probe()
        res["load_factor"] = probe / IDLE_PROBE_US
        load = os.getloadavg()
        print(f"load probe: {probe:.0f} us/period vs {IDLE_PROBE_US:.0f} idle: load factor {res['load_factor']:.2f} "
              f"(load average {load[0]:.1f}, {os.cpu_count()} cores)")
        import dask
        import distributed  # noqa: F401 - its defaults in dask.config

        spawn = dask.config.get("distributed.nanny.pre-spawn-environ", {})
        off = {k: spawn.get(k) for k in WORKER_THREAD_ENV if str(spawn.get(k)) != WORKER_THREAD_ENV[k]}
        print("threads: " + " ".join(f"{k}={v}" for k, v in WORKER_THREAD_ENV.items())
              + (" (as Dask's nanny sets them for its workers)" if not off else
                 f" (Dask's nanny sets {off} for its workers: the plain loop is not run as a worker)"))
        sf = _study_file(a.samples, tmp)
        _, per, n = in_process(sf, ("python", "compiled"))
        res["per_planner"] = {f"{lp}/{pl}": statistics.mean(c for _, c in v) for (lp, pl), v in per.items()}
        print(f"\n{n} runs (random_moves.yaml, {a.samples} moves x every configuration and planner), in one process, "
              "each by the Python loop and by the compiled loop (alternating). CPU s / run is this process's CPU time: "
              "the wall time of a run on an idle core; the optimised planner optimises its move in every run")
        print("| planner | runs | Python loop CPU s / run | compiled loop CPU s / run | Python runs / s per worker | "
              "compiled runs / s per worker | compiled / Python |")
        print("|---|---|---|---|---|---|---|")
        planners = [pl for (lp, pl) in per if lp == "python"]
        tot = {"python": 0.0, "compiled": 0.0}
        for pl in planners:
            cp = [c for _, c in per[("python", pl)]]
            cc = [c for _, c in per[("compiled", pl)]]
            tot["python"] += sum(cp)
            tot["compiled"] += sum(cc)
            print(f"| {pl} | {len(cp)} | {statistics.mean(cp):.3f} | {statistics.mean(cc):.4f} | {1 / statistics.mean(cp):.2f} | "
                  f"{1 / statistics.mean(cc):.1f} | {statistics.mean(cp) / statistics.mean(cc):.1f}x |")
        res["mix_ratio"] = tot["python"] / tot["compiled"]
        print(f"| the random_moves mix | {n} | {tot['python'] / n:.3f} | {tot['compiled'] / n:.4f} | {n / tot['python']:.2f} | "
              f"{n / tot['compiled']:.1f} | {res['mix_ratio']:.1f}x |")
        loop, _, _ = in_process(sf)  # the compiled loop alone: the reference of the Dask overhead below
        import resource

        res["max_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        print(f"memory: {res['max_rss_MB']:.0f} MB maximum resident set of this process after the runs "
              "(what one worker process holds: the same imports, kernels and runs)")
        if not a.no_dask:
            w1, r1 = on_dask(sf, 1, tmp)
            w2, _ = on_dask(sf, 2, tmp)
            c1 = cluster_start(1)
            # the plain loop again, after the cluster runs: the machine's speed drifts over minutes, so
            # the overhead is taken against the mean of the loops run before and after
            loop_after, _, _ = in_process(sf)
            res["loop_after_s"] = loop_after
            print(f"\nplain loop before the cluster runs {loop:.1f} s, after them {loop_after:.1f} s")
            loop = 0.5 * (loop + loop_after)
            res.update(dask1_s=w1, dask2_s=w2, scaling=w1 / w2, cluster_start_s=c1,
                       overhead_vs_loop=(w1 - c1 - loop) / loop, overhead_vs_runs=(w1 - c1 - r1) / r1,
                       bytes_per_run=result_bytes_per_run(tmp / "dask2", n))
            print(f"\npkm sweep on a LocalCluster: 1 worker {w1:.1f} s, 2 workers {w2:.1f} s: scaling 1 -> 2 workers "
                  f"{w1 / w2:.2f}x (target >= 1.7x on an idle machine; {n} runs in tasks of "
                  f"{default_chunk(n, 2)} are few to balance 2 workers)")
            print(f"overhead, 1 worker, without the cluster start ({c1:.1f} s, once per sweep): against the plain loop "
                  "(mean of before and after) "
                  f"{100 * res['overhead_vs_loop']:+.1f} % ({(w1 - c1 - loop) / n:+.3f} s per run; wall times minutes "
                  f"apart on a shared machine); against the runs' own wall times in the worker "
                  f"{100 * res['overhead_vs_runs']:+.1f} % ({(w1 - c1 - r1) / n:+.3f} s per run: scheduling, results, "
                  f"Parquet parts, manifest; target <= 10 %)")
            print(f"results: {res['bytes_per_run']:.0f} bytes per run (Parquet parts)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return res


if __name__ == "__main__":
    main()
