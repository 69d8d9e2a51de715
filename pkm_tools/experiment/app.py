"""``python -m pkm_tools.experiment``: the paper's experiment for all configurations.

    python -m pkm_tools.experiment [--no-ros] [--out results] [--runs PATTERN] [--duration 1.2] ...

Runs the run matrix (:func:`pkm_tools.experiment.spec.run_matrix`) through the ROS 2
node set in lockstep (one rosbag2 MCAP bag per run under ``OUT/bags/<run>/``) or,
with ``--no-ros``, on the ROS-free cores; then writes ``OUT/summary.json``,
``OUT/summary.md``, the figures, the animation, the results section of docs/results.md and its
headline in README.md.
Progress goes to stderr.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pkm_sim.errors import ConfigError

from .record import RunRecord
from .spec import CONFIGURATIONS, REDUNDANT_PLANNERS, RunSpec, run_matrix, select_runs

__all__ = ["run_experiment", "build_parser", "available_planners", "make_outputs"]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _log_done(i: int, n: int, name: str, rec: RunRecord, t0: float) -> None:
    _log(f"[{i + 1}/{n}] {name}: {'completed' if rec.completed else 'STOPPED'} in "
         f"{rec.wall_time_s:.1f} s (total {time.perf_counter() - t0:.0f} s)")


def available_planners() -> list[str]:
    """Planners of the matrix that the planner package provides (``optimized`` only when it exists)."""
    from .runs import ensure_strategies

    names = ensure_strategies()
    return [p for p in REDUNDANT_PLANNERS if p in names]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m pkm_tools.experiment",
        description="Run the paper's experiment for the four configurations and write results/.",
    )
    p.add_argument("--no-ros", action="store_true", help="run on the ROS-free cores (no nodes, no bags)")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--runs", default=None,
                   help="comma-separated shell patterns of run names, e.g. '3rrr_*,3prrr_gradient_*' (default: all)")
    p.add_argument("--list", action="store_true", help="print the run names and exit")
    p.add_argument("--duration", type=float, default=1.2, help="simulated time per run, s (default 1.2)")
    p.add_argument("--control-period", type=float, default=2e-4, help="PID period = simulator step, s (default 2e-4)")
    p.add_argument("--mz", type=float, default=0.2, help="disturbance torque Mz on the end effector, N m (default 0.2)")
    p.add_argument("--disturbance-start", type=float, default=0.0, help="s (default 0: from the start)")
    p.add_argument("--disturbance-duration", type=float, default=None,
                   help="s (default: until the end of the run)")
    p.add_argument("--integrator", default=None, help="simulator integrator (default: pkm_sim's default)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="runs in parallel processes (default: 2, or 1 on a single core); with ROS each run "
                        "on its own ROS_DOMAIN_ID")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of the node sets (default 57; parallel runs use the next ones)")
    p.add_argument("--no-figures", action="store_true", help="skip figures and animation")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF")
    p.add_argument("--doc", default=None,
                   help="Markdown file whose results section is regenerated (default: docs/results.md when the "
                        "whole experiment is written to the default --out results, else none; '' to skip)")
    p.add_argument("--headline", default=None,
                   help="Markdown file whose results headline block is regenerated (default: README.md when "
                        "--doc is the default; '' to skip)")
    p.add_argument("--save-records", action="store_true",
                   help="also save each run's time series as OUT/records/<run>.npz")
    p.add_argument("--from-records", default=None, metavar="DIR",
                   help="do not run: rebuild the outputs from DIR/<run>.npz saved by --save-records")
    return p


def _specs(args: argparse.Namespace) -> list[RunSpec]:
    settings: dict[str, Any] = dict(
        duration=args.duration, control_period=args.control_period, disturbance_wrench=(0.0, 0.0, args.mz),
        disturbance_start=args.disturbance_start, disturbance_duration=args.disturbance_duration,
        integrator=args.integrator,
    )
    return select_runs(run_matrix(planners=available_planners(), **settings), args.runs)


def _one(spec: RunSpec, ros: bool, bag_root: str | None, domain_id: int | None) -> RunRecord:
    if not ros:
        from .runs import run_core

        return run_core(spec)
    from .ros_runs import run_ros

    return run_ros(spec, bag_root=bag_root, domain_id=domain_id)


def _run_all(specs: Sequence[RunSpec], ros: bool, out: Path, jobs: int, domain_id: int | None = None
             ) -> list[RunRecord]:
    from .ros_runs import DEFAULT_DOMAIN_ID

    base = DEFAULT_DOMAIN_ID if domain_id is None else int(domain_id)
    bag_root = str(out / "bags") if ros else None
    records: list[RunRecord] = []
    t0 = time.perf_counter()
    if jobs <= 1:
        for i, spec in enumerate(specs):
            _log(f"[{i + 1}/{len(specs)}] {spec.name} ({'ROS node set' if ros else 'core'}) ...")
            rec = _one(spec, ros, bag_root, base)
            records.append(rec)
            _log_done(i, len(specs), spec.name, rec, t0)
        return records
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(jobs) as pool:
        futures = [pool.apply_async(_one, (spec, ros, bag_root, base + (i % 40)))  # distinct while running
                   for i, spec in enumerate(specs)]
        for i, (spec, fut) in enumerate(zip(specs, futures)):
            rec = fut.get()
            records.append(rec)
            _log_done(i, len(specs), spec.name, rec, t0)
    return records


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def workspace_map_summary(configurations: Sequence[str] = CONFIGURATIONS) -> tuple[dict[str, Any], list[Any]]:
    """The workspace maps (pkm_sim.workspace) of the configurations: JSON summary and the map objects."""
    from pkm_sim import workspace

    maps = [workspace.workspace_map(cfg) for cfg in configurations]
    out: dict[str, Any] = {
        "alpha_rad": float(maps[0].alpha), "threshold": float(maps[0].threshold), "n_grid": int(maps[0].x.size),
        "n_zeta": int(maps[0].zeta_grid.size) if maps[0].zeta_grid is not None else None,
        "configurations": {},
    }
    out["thresholds"] = list(WORKSPACE_THRESHOLDS)
    for cfg, wm in zip(configurations, maps):
        r0 = wm.reachable0
        out["configurations"][cfg] = _jsonable({
            "fraction_free_zeta0": wm.fraction_free_zeta0, "fraction_free_best": wm.fraction_free_best,
            "fraction_free_best_any": wm.fraction_free_best_any, "n_poses": wm.n_poses,
            "n_reachable0": wm.n_reachable0, "n_reachable_any": wm.n_reachable_any,
            # the margin a pose can have: at zeta = 0 and at its best stroke position (poses reachable at zeta = 0)
            "fraction_by_threshold": {f"{t:g}": list(wm.fractions(t)) for t in WORKSPACE_THRESHOLDS},
            "margin_quantiles": {f"{q:g}": [float(np.quantile(wm.margin0[r0], q)), float(np.quantile(wm.best_margin[r0], q))]
                                 for q in (0.1, 0.5, 0.9)} if wm.n_reachable0 else {},
        })
    return out, maps


#: unit-free type-II margins at which the workspace map is reported: 0.05 (the default threshold,
#: where the locus is a thin curve and almost every pose is free) up to margins that only
#: the stroke can give.
WORKSPACE_THRESHOLDS = (0.05, 0.5, 1.0, 2.0)


def make_outputs(specs: Sequence[RunSpec], records: Sequence[RunRecord], out: Path, *, figures: bool = True,
                 animation: bool = True, doc: str | None = "docs/results.md", headline: str | None = "README.md",
                 command: str = "", wall_time_s: float = 0.0) -> dict[str, Any]:
    """Summary files, figures, animation, the results section of ``doc`` and the headline block of
    ``headline`` from the records; returns the summary doc."""
    from pkm_sim.robot import load_robot

    from . import summary as S

    entries = [_jsonable(S.run_summary(spec, load_robot(spec.configuration), rec)) for spec, rec in zip(specs, records)]
    extra: dict[str, Any] = {"command": command, "wall_time_s": wall_time_s}
    maps: list[Any] = []
    try:
        wm, maps = workspace_map_summary()
        extra["workspace_map"] = wm
    except Exception as exc:  # noqa: BLE001 - the map is an addition; report instead of failing the experiment
        _log(f"workspace map failed: {type(exc).__name__}: {exc}")
    figs: dict[str, str] = {}
    if figures:
        _log("figures ...")
        figs = _figures(specs, records, entries, maps, out, animation)
    extra["figures"] = figs
    jpath, mpath = S.write_summary(entries, specs, out, extra=extra)
    _log(f"wrote {jpath} and {mpath}")
    if doc:
        from .results_doc import write_results

        write_results(jpath, doc, headline or None)
        _log(f"updated the results section of {doc}" + (f" and its headline in {headline}" if headline else ""))
    return json.loads(jpath.read_text())


def _figures(specs, records, entries, maps, out: Path, animation: bool) -> dict[str, str]:
    from pkm_sim.robot import load_robot

    from . import figures as F
    from .summary import inverse_dynamics_along_plan

    recs = {r.name: r for r in records}
    spec_of = {s.name: s for s in specs}
    figs: dict[str, str] = {}
    planners = [p for p in REDUNDANT_PLANNERS if f"3prrr_{p}_noff" in recs]
    key_runs = ["3rrr_none_noff"] + [f"3prrr_{p}_noff" for p in planners]
    main_pair = ["3rrr_none_noff", "3prrr_gradient_noff" if "3prrr_gradient_noff" in recs else key_runs[-1]]

    def rel(p: Path) -> str:
        return p.relative_to(out).as_posix()

    def attempt(key: str, fn, *a, **kw) -> None:
        try:
            figs[key] = rel(fn(*a, **kw))
        except Exception as exc:  # noqa: BLE001 - one failed figure must not lose the others
            _log(f"figure {key} failed: {type(exc).__name__}: {exc}")

    if any(r in recs for r in key_runs):
        attempt("workspace", F.workspace_figure, recs, key_runs, out / "fig_workspace.png")
        attempt("tracking", F.tracking_figure, recs, main_pair, out / "fig_tracking.png")
        ids = {}
        for r in key_runs:
            if r in recs:
                t, e, _ = inverse_dynamics_along_plan(load_robot(spec_of[r].configuration), recs[r], spec_of[r].id_stride)
                ids[r] = (t, e)
        attempt("efforts", F.efforts_figure, recs, key_runs, out / "fig_efforts.png", ids, specs[0].id_time_step)
    attempt("margin", F.margin_figure, recs, [r.name for r in records if not r.name.endswith("_ff")],
            out / "fig_margin.png")
    attempt("zeta", F.zeta_figure, recs, [r.name for r in records if not r.name.endswith("_ff")], out / "fig_zeta.png")
    attempt("planners", F.planner_comparison_figure, entries, out / "fig_planners.png")
    if maps:
        attempt("workspace_map", F.workspace_map_figure, maps, out / "fig_workspace_map.png")
    for r in records:
        try:
            F.run_dashboard(r, out / "runs" / f"{r.name}.png")
        except Exception as exc:  # noqa: BLE001
            _log(f"dashboard {r.name} failed: {type(exc).__name__}: {exc}")
    if animation and all(r in recs for r in main_pair):
        from .animation import animate_runs

        attempt("animation", animate_runs, [recs[r] for r in main_pair], out / "animation.gif")
    return figs


def _doc_targets(args: argparse.Namespace) -> tuple[str | None, str | None]:
    """The results doc and headline file to regenerate: those asked for, or docs/results.md and
    README.md for the whole experiment in the default folder only (a run written elsewhere, or a
    subset, must not rewrite the published results, whose links point into results/)."""
    default = not args.runs and Path(args.out) == Path("results")
    doc = args.doc if args.doc is not None else ("docs/results.md" if default else "")
    headline = args.headline if args.headline is not None else ("README.md" if default and args.doc is None else "")
    return doc or None, headline or None


def run_experiment(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m pkm_tools.experiment`` / ``pkm experiment``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        specs = _specs(args)
    except ConfigError as exc:
        _log(f"error: {exc}")
        return 2
    if args.list:
        print("\n".join(s.name for s in specs))
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _log(f"experiment: {len(specs)} runs, {'ROS-free cores' if args.no_ros else 'ROS 2 node set in lockstep'}, "
         f"{args.duration:g} s each, output {out}/")
    if not args.no_ros and not args.from_records:
        try:
            import pkm_msgs.msg  # noqa: F401
            import rclpy  # noqa: F401
        except ImportError as exc:
            _log(f"error: the ROS runs need rclpy and pkm_msgs ({exc}); build the venv (make venv) or use --no-ros")
            return 2
    if args.from_records:
        src = Path(args.from_records)
        missing = [s.name for s in specs if not (src / f"{s.name}.npz").exists()]
        if missing:
            _log(f"error: --from-records {src}: no record for {missing}")
            return 2
        records = [RunRecord.load(src / f"{s.name}.npz") for s in specs]
    else:
        records = _run_all(specs, not args.no_ros, out, max(1, args.jobs), args.domain_id)
    if args.save_records:
        for r in records:
            r.save(out / "records" / f"{r.name}.npz")
    doc, headline = _doc_targets(args)
    command = "python -m pkm_tools.experiment " + " ".join(argv if argv is not None else sys.argv[1:])
    make_outputs(specs, records, out, figures=not args.no_figures, animation=not args.no_animation,
                 doc=doc, headline=headline, command=command.strip(), wall_time_s=time.perf_counter() - t0)
    _log(f"experiment done in {time.perf_counter() - t0:.0f} s")
    return 0  # a run that stopped early is a result (reported in the summary), not a failure
