"""Running a study: tasks (chunks of runs), serially in this process or on dask.distributed.

The runs are cut into tasks of ``chunk`` consecutive run indices; each task is one Dask task
(:func:`pkm_tools.sweep.runner.run_chunk`), its rows come back to this process, which writes them
as one Parquet part (atomically) and appends its line to ``tasks.jsonl``.  A worker that dies
loses its task in flight, which the scheduler runs again elsewhere; the rows of a task are
written once, when its result arrives.  ``--resume`` runs the tasks that have no part yet.

At scale the driver's cost stays flat: at most ``in_flight`` tasks are submitted at a time (a new
one as each finishes), each result is released as soon as its part is written (so neither the
workers nor the scheduler keep finished rows), and finishing a task writes its part and one line
whatever the number of tasks before it.
"""
from __future__ import annotations

import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, TextIO

from pkm_sim.errors import ConfigError

from .interrupt import Interrupted, Interrupts
from .runner import LOOPS, run_chunk
from .store import Store
from .study import Study, load_study

__all__ = ["SweepOptions", "run_sweep", "default_chunk", "default_in_flight", "Progress", "MAX_DEFAULT_CHUNK",
           "WORKER_CONFIG"]


@dataclass
class SweepOptions:
    out: Path
    workers: int | None = None  # LocalCluster worker processes (default: one per core)
    scheduler: str | None = None  # address of an existing Dask scheduler
    serial: bool = False  # in this process, no Dask
    resume: bool = False
    limit: int | None = None
    chunk: int | None = None  # runs per task (default: default_chunk)
    loop: str = LOOPS[0]  # the loop of the runs (pkm_tools.sweep.runner.LOOPS)
    in_flight: int | None = None  # tasks submitted at a time (default: 4 per worker, at least 8)


#: Runs per task at most by default: a compiled run costs some tens of ms, so 64 of them are a task of
#: a few seconds, long against the scheduler's and the driver's few ms per task (docs/scaling.md).
MAX_DEFAULT_CHUNK = 64


def default_chunk(n_runs: int, workers: int) -> int:
    """Runs per task: >= 4 tasks per worker (balance, little lost to a killed worker), <= MAX_DEFAULT_CHUNK."""
    return max(1, min(MAX_DEFAULT_CHUNK, math.ceil(n_runs / (4 * max(1, workers)))))


def default_in_flight(workers: int) -> int:
    """Tasks submitted at a time: 4 per worker (each worker has its next task queued), at least 8."""
    return max(8, 4 * max(1, workers))


class Progress:
    """A progress line on ``stream``: runs done of the total, rate, ETA (a ``\\r`` bar on a terminal)."""

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, every: float = 2.0) -> None:
        self.total, self.done0, self.done = total, done, done
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.every = every
        self._last = -math.inf
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        n = self.done - self.done0
        rate = n / el if el > 0 and n else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 24
        fill = int(width * self.done / max(self.total, 1))
        bar = "#" * fill + "." * (width - fill)
        eta_s = "?" if not math.isfinite(eta) else _hms(eta)
        return (f"[{bar}] {self.done}/{self.total} runs ({100.0 * self.done / max(self.total, 1):.0f} %), "
                f"{rate:.2f} runs/s, elapsed {_hms(el)}, ETA {eta_s}")

    def update(self, n: int, force: bool = False) -> None:
        self.done += n
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.line())
            self.stream.flush()
        elif force or now - self._last >= self.every or self.done >= self.total:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last = now

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _plan(study: Study, store: Store, opt: SweepOptions, study_file: Path, n_workers: int) -> dict[str, Any]:
    """Create or check the manifest; returns it."""
    n = study.n_runs if opt.limit is None else min(study.n_runs, opt.limit)
    if store.exists():
        if not opt.resume:
            raise ConfigError(f"--out {store.out}: already holds a study (manifest.json); "
                              "valid: --resume to finish it, or another folder")
        m = store.manifest()
        from .store import sha256

        if m["study_sha256"] != sha256(study_file):
            raise ConfigError(f"--resume {store.out}: the study file {study_file} differs from the one the folder "
                              f"was started with ({store.out / 'study.yaml'}); valid: the same study file")
        if n > m["n_runs"] and m["n_runs"] % int(m["chunk"]) == 0:
            # a --limit study grown to a larger --limit (or to the whole study): its tasks are the
            # first tasks of the larger one (the same chunk), so only the new ones run
            _log(f"--resume: the folder's {m['n_runs']} runs grow to {n}; the finished tasks are kept")
            m["n_runs"], m["n_tasks"] = n, math.ceil(n / int(m["chunk"]))
        elif m["n_runs"] != n:
            raise ConfigError(f"--limit {opt.limit}: the folder's study has {m['n_runs']} runs in tasks of {m['chunk']}; "
                              "valid: the same --limit as the first session, or a larger one when the first was a "
                              "multiple of the chunk")
        return m
    if opt.resume:
        _log(f"--resume: {store.out} holds no study yet; starting it")
    chunk = opt.chunk or default_chunk(n, n_workers)
    if chunk < 1:
        raise ConfigError(f"--chunk {chunk}: valid: an integer >= 1 (runs per task)")
    return store.create(study_file, {"study": study.name, "study_file": str(study_file), "n_runs": n,
                                     "n_runs_study": study.n_runs, "chunk": chunk, "n_tasks": math.ceil(n / chunk)})


def run_sweep(study_file: str | Path, opt: SweepOptions, *, on_task: Callable[[int], None] | None = None) -> int:
    """Run (or finish) a study into ``opt.out``; returns the exit status (0 done; 128 + the signal
    number when SIGINT, SIGTERM or SIGHUP stopped it: 130, 143, 129)."""
    study_file = Path(study_file)
    study = load_study(study_file)  # every check before any run
    if opt.loop not in LOOPS:
        raise ConfigError(f"--loop {opt.loop}: valid: one of {list(LOOPS)}")
    store = Store(opt.out)
    with Interrupts() as stop:
        cluster = client = None
        try:
            if opt.serial:
                n_workers = 1
            else:
                with stop.critical():  # a signal during the start waits until there is a cluster to close
                    cluster, client = _start_dask(opt)
                n_workers = _worker_count(client, opt)
            with stop.critical():  # the manifest written whole before a signal counts
                m = _plan(study, store, opt, study_file, n_workers)
            return _sweep(study, study_file, store, m, opt, n_workers, client, stop, on_task)
        except KeyboardInterrupt as exc:  # SIGINT, SIGTERM, SIGHUP (Interrupted) or a bare Ctrl-C
            status = exc.exit_status if isinstance(exc, Interrupted) else 130
            name = exc.name if isinstance(exc, Interrupted) else "SIGINT"
            done = len(store.finished(store.manifest())) if store.exists() else 0
            n_tasks = store.manifest()["n_tasks"] if store.exists() else "?"
            _log(f"sweep interrupted ({name}): {done} of {n_tasks} tasks finished and kept; "
                 f"finish with: pkm sweep {study_file} --out {store.out} --resume")
            return status
        finally:
            # the local cluster's worker processes end with it (the Nanny terminates a busy one)
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()


#: The Dask configuration of the workers of a sweep's LocalCluster (docs/scaling.md says the same for a
#: cluster's workers).  Dask's nannies export MALLOC_TRIM_THRESHOLD_=65536 to their workers by default,
#: which slows runs that allocate many small numpy temporaries: None unsets it (glibc's own, dynamic
#: threshold).  The workers' sampling profiler keeps an hour of call trees, memory that grows with every
#: task on a worker of a long study (bench/bench_sweep_scale.py), so it is off.
WORKER_CONFIG: dict[str, Any] = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                                 "distributed.worker.profile.enabled": False}


def _start_dask(opt: SweepOptions) -> tuple[Any, Any]:
    """(LocalCluster or None, Client): the cluster of ``--scheduler``, else a local one."""
    from distributed import Client, LocalCluster

    if opt.scheduler:
        return None, Client(opt.scheduler)
    import dask

    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=opt.workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
    return cluster, Client(cluster)


def _worker_count(client: Any, opt: SweepOptions) -> int:
    """The cluster's worker count (with ``--scheduler``, once at least one worker is there)."""
    if opt.scheduler:
        client.wait_for_workers(1)
    n = len(client.scheduler_info().get("workers", {}))
    return max(1, n or opt.workers or 1)


def _sweep(study: Study, study_file: Path, store: Store, m: dict[str, Any], opt: SweepOptions, n_workers: int,
           client: Any, stop: Interrupts, on_task: Callable[[int], None] | None) -> int:
    chunk, n = int(m["chunk"]), int(m["n_runs"])
    done = store.finished(m)
    todo = [t for t in range(int(m["n_tasks"])) if t not in done]
    session = len(m["sessions"]) + 1
    mode = "serial (this process)" if opt.serial else (f"Dask scheduler {opt.scheduler}, {n_workers} workers"
                                                       if opt.scheduler else f"Dask LocalCluster, {n_workers} worker processes")
    m["sessions"].append({"session": session, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "mode": mode,
                          "loop": opt.loop})
    with stop.critical():
        store.write_manifest(m)
    _log(f"sweep {study.name}: {n} runs ({study.n_runs} in the study) in {m['n_tasks']} tasks of {chunk}; "
         f"{len(done)} tasks already done; {mode}; {opt.loop} loop; output {store.out}/")

    def runs_of(t: int) -> list[int]:
        return list(range(t * chunk, min(n, (t + 1) * chunk)))

    progress = Progress(n, done=n - sum(len(runs_of(t)) for t in todo))

    def finish(t: int, rows: list[dict[str, Any]]) -> None:
        with stop.critical():  # a stop signal waits for the part and its line
            path = store.write_part(t, rows)
            r = runs_of(t)
            store.log_task({"task": t, "runs": [r[0], r[-1] + 1], "file": path.relative_to(store.out).as_posix(),
                            "session": session, "rows": len(rows),
                            "wall_time_s": float(sum(x["wall_time_s"] for x in rows))})
        progress.update(len(rows))
        if on_task:
            on_task(t)

    try:
        if opt.serial:
            for t in todo:
                finish(t, run_chunk(study, runs_of(t), opt.loop))
        else:
            _run_dask(client, study, todo, runs_of, opt, n_workers, finish)
    finally:
        progress.close()
    m["sessions"][-1]["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    with stop.critical():
        store.write_manifest(m)
    _log(f"sweep {study.name}: done, {n} runs in {store.out}/runs/ (pkm sweep report {store.out})")
    return 0


def _run_dask(client: Any, study: Study, todo: list[int], runs_of: Callable[[int], list[int]], opt: SweepOptions,
              n_workers: int, finish: Callable[[int, list], None]) -> None:
    """The tasks ``todo`` on the cluster: at most ``in_flight`` submitted at a time, each result released
    as soon as its part is written."""
    from distributed import as_completed

    services = client.scheduler_info().get("services", {})
    if "dashboard" in services:
        _log(f"Dask dashboard: {client.dashboard_link}")
    else:
        _log("Dask dashboard: not available (it needs the bokeh package on the scheduler)")
    st = client.scatter(study, broadcast=True)
    limit = opt.in_flight or default_in_flight(n_workers)
    queue = iter(todo)
    pending: dict[str, int] = {}
    flow = as_completed()

    def submit_next() -> None:
        t = next(queue, None)
        if t is not None:
            fut = client.submit(run_chunk, st, runs_of(t), opt.loop, key=f"sweep-{study.name}-task-{t}", pure=False)
            pending[fut.key] = t
            flow.add(fut)

    for _ in range(limit):
        submit_next()
    try:
        for fut in flow:
            t = pending.pop(fut.key)
            rows = fut.result()
            fut.release()  # the scheduler and the worker forget the rows now
            del fut
            finish(t, rows)
            del rows
            submit_next()
    except BaseException:
        client.cancel(list(flow.futures))
        raise
