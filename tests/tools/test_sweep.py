"""pkm sweep: study files, and the sweep on a real Dask cluster of worker processes.

The runs are the experiment's ROS-free core on short random moves (a few hundred control
periods each), so that a whole study costs seconds; the Dask tests use a LocalCluster of two
worker processes (Nanny-managed, so a killed worker is replaced, as on a real cluster).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pkm_sim.errors import ConfigError
from pkm_tools.sweep.execute import SweepOptions, run_sweep
from pkm_tools.sweep.store import Store, read_table
from pkm_tools.sweep.study import load_study, perturbed_robot

ROOT = Path(__file__).resolve().parents[2]

STUDY = textwrap.dedent("""\
    name: tiny
    seed: 11
    samples: 3
    configurations: [3rrr, 3prrr]
    planners: [fixed, gradient]
    disturbance: {mz: 0.2}
    move: {type: random, x: [-0.15, 0.15], y: [-0.15, 0.15], alpha: [0.3, 0.7], time: [0.06, 0.09], hold: 0.02,
           min_distance: 0.03}
    model: {scale: {m1: {uniform: [0.9, 1.1]}, l3: {uniform: [0.95, 1.05]}}}
    """)
N_RUNS = 9  # 3 samples x (3rrr/none, 3prrr/fixed, 3prrr/gradient)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _physics(table):
    """The table without the wall time (the one column that is not a result)."""
    return table.drop_columns(["wall_time_s"])


@pytest.fixture(scope="module")
def study_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("study") / "tiny.yaml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def reference_dir(study_file, tmp_path_factory) -> Path:
    """The study run serially in this process, one run per task: its output folder."""
    out = tmp_path_factory.mktemp("serial") / "out"
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, chunk=1)) == 0
    return out


@pytest.fixture(scope="module")
def reference(reference_dir):
    return read_table(reference_dir)


def _wait_manifest(out: Path, n_tasks: int, proc: subprocess.Popen, timeout: float = 300.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended early (rc {proc.returncode}): {proc.stderr.read()}")
        try:
            if (out / "manifest.json").exists() and len(Store(out).tasks()) >= n_tasks:
                return Store(out).manifest()
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    raise AssertionError(f"no {n_tasks} finished tasks in {timeout} s")


# ----------------------------------------------------------------------------- the runs
def test_reference_table_has_every_run_once_with_parameters_and_metrics(reference):
    runs = reference.column("run").to_pylist()
    assert runs == list(range(N_RUNS))
    cols = set(reference.column_names)
    for c in ("configuration", "planner", "completed", "crossed_plan", "crossed_actual", "min_type2_margin",
              "peak_orientation_error_rad", "final_position_error_m", "peak_torque_Nm", "peak_force_N",
              "peak_carriage_acceleration_m_s2", "saturated_steps", "wall_time_s", "x0_m", "model_scale_m1"):
        assert c in cols
    rows = reference.to_pylist()
    # a sample is one draw: the same move and model for all its runs (paired), another for the next
    for s in range(3):
        same = [r for r in rows if r["sample"] == s]
        assert len({(r["x0_m"], r["y1_m"], r["model_scale_m1"]) for r in same}) == 1
    assert len({r["x0_m"] for r in rows}) == 3
    assert [(r["configuration"], r["planner"]) for r in rows[:3]] == [("3rrr", "none"), ("3prrr", "fixed"),
                                                                       ("3prrr", "gradient")]
    assert all(r["completed"] for r in rows)


def _line_det(robot, start, end, zeta, points: int = 101) -> np.ndarray:
    """The type-II measure along the straight line from ``start`` to ``end``, from the geometry of
    the chains (scalar IK, eq. 4-5, which raises for an unreachable pose): the platform is
    type-II singular where the three distal links B_i C_i lie on three concurrent (or parallel)
    lines, i.e. where their line coordinates [u_i, (C_i - P) x u_i / h] (u_i the unit vector
    B_i -> C_i, P the platform centre) are linearly dependent; the determinant of those rows is
    det(A) / (l3^3 h), so its sign changes where the motion crosses type II."""
    from pkm_sim import kinematics as kin

    out = []
    for lam in np.linspace(0.0, 1.0, points):
        pose = np.asarray(start) + lam * (np.asarray(end) - np.asarray(start))
        th, be = kin.inverse_kinematics(robot, pose, zeta, robot.default_branches)
        _, B, C = kin.chain_points(robot, pose, th, be, zeta)
        u = (C - B) / np.hypot(*(C - B).T)[:, None]
        r = C - pose[:2]
        out.append(np.linalg.det(np.column_stack([u, (r[:, 0] * u[:, 1] - r[:, 1] * u[:, 0]) / robot.h])))
    return np.array(out)


def test_random_moves_are_reachable_in_the_working_mode(study_file):
    """Both rest poses away from type I and type II, the whole line reachable at mid-stroke
    (checked with the scalar IK and the chain geometry, not the sampler's batch evaluation)."""
    from pkm_sim import kinematics as kin
    from pkm_sim.robot import load_robot

    st = load_study(study_file)
    for s in range(st.samples):
        p = st.run(s * 3)
        for cfg in ("3rrr", "3prrr"):
            robot = load_robot(cfg)
            d = _line_det(robot, p.move_start, p.move_end, np.zeros(3), points=13)  # raises if unreachable
            assert min(abs(d[0]), abs(d[-1])) >= 0.05
            for pose in (p.move_start, p.move_end):
                th, be = kin.inverse_kinematics(robot, pose, np.zeros(3), robot.default_branches)
                assert np.min(np.abs(np.sin(be - th))) >= 0.2
        assert 0.06 <= p.move_time <= 0.09 and np.hypot(*(np.subtract(p.move_end, p.move_start)[:2])) >= 0.03
        assert p.duration == pytest.approx(p.move_time + 0.02)


def test_the_shipped_random_moves_include_3rrr_plans_that_cross_type_ii():
    """The 3RRR's plan is the IK of the straight line, so its crossing is a sign change of the
    chains' type-II determinant along the line.  About 13 % of the moves in the working-mode
    workspace of x, y in [-0.2, 0.2] m, alpha in [0.2, 0.8] rad cross (docs/scaling.md: 28 of the
    first 200 moves of random_moves_cluster.yaml); the sampler must not filter them out, so the
    first 20 moves of the shipped study contain some (samples 5 and 15), and at least one of its first
    60 moves is out of the fixed sliders' reach (the sampler does not select moves for them)."""
    from pkm_sim.errors import UnreachablePoseError
    from pkm_sim.robot import load_robot

    st = load_study(ROOT / "config" / "studies" / "random_moves.yaml")
    r3, r = load_robot("3rrr"), load_robot("3prrr")
    crossing = []
    for s in range(20):
        a, b, _ = st.draws(s)["move"]
        d = _line_det(r3, a, b, np.zeros(3))
        if np.any(np.sign(d[:-1]) * np.sign(d[1:]) < 0):
            crossing.append(s)
    assert crossing == [5, 15], crossing  # the seed fixes the moves: exactly the two named above
    big = load_study(ROOT / "config" / "studies" / "random_moves_cluster.yaml")
    unreachable = 0
    for s in range(60):
        a, b, _ = big.draws(s)["move"]
        try:
            _line_det(r, a, b, np.array(big.fixed_zeta), points=41)
        except UnreachablePoseError:
            unreachable += 1
    assert unreachable >= 1


def test_the_run_metrics_report_the_3rrr_crossing_of_the_paper_path():
    """docs/model.md: on the paper's path the 3RRR's det(A)/(l3^3 h) goes from -1.39 to +0.15 and
    crosses 0 once, at t = 0.2609 s.  A study's row for that run must say so, for the plan and for
    the actual motion (the PID follows the plan through the crossing)."""
    from pkm_tools.sweep.runner import run_one
    from pkm_tools.sweep.study import study_from_dict

    st = study_from_dict({"name": "paper_3rrr", "seed": 0, "configurations": ["3rrr"], "planners": ["fixed"],
                          "move": {"type": "paper", "duration": 0.4}}, source="<test>")
    row = run_one(st, st.run(0))
    assert row["completed"], row["error"]
    assert row["crossed_plan"] and row["t_type2_crossing_plan_s"] == pytest.approx(0.2609, abs=5e-4)
    assert row["crossed_actual"] and 0.2 < row["t_type2_crossing_s"] < 0.4
    assert row["min_type2_margin_plan"] < 1e-2


def test_runs_derive_from_seed_and_index_only(study_file, tmp_path):
    a, b = load_study(study_file), load_study(study_file)
    assert [a.run(i) for i in (8, 0, 4)] == [b.run(i) for i in (8, 0, 4)]
    other = tmp_path / "other.yaml"
    other.write_text(STUDY.replace("seed: 11", "seed: 12"))
    assert load_study(other).run(0).move_start != a.run(0).move_start


def test_model_perturbation_changes_the_simulated_robot_only(study_file):
    """Planner and controller keep the nominal model: the plan is the nominal one bit for bit,
    the motion differs."""
    from pkm_tools.experiment.runs import run_core
    from pkm_tools.experiment.spec import RunSpec
    from pkm_sim.robot import load_robot

    st = load_study(study_file)
    p = st.run(1)
    nominal = load_robot("3prrr")
    sim = perturbed_robot(nominal, p)
    assert sim.m1 == pytest.approx(nominal.m1 * p.model_scale["m1"]) and sim.m1 != nominal.m1
    assert sim.l3 == pytest.approx(nominal.l3 * p.model_scale["l3"]) and nominal.m1 == load_robot("3prrr").m1
    spec = RunSpec("3prrr", "fixed", False, duration=0.02)
    r0 = run_core(spec, progress=None, robot=nominal)
    r1 = run_core(spec, progress=None, robot=nominal, sim_robot=sim)
    assert np.array_equal(r0.plan_q, r1.plan_q)
    assert not np.array_equal(r0.q, r1.q)


# ----------------------------------------------------------------------------- Dask
def test_two_worker_cluster_other_chunking_is_bit_identical_to_serial(study_file, reference, tmp_path):
    out = tmp_path / "dask"
    assert run_sweep(study_file, SweepOptions(out=out, workers=2, chunk=4)) == 0
    m = Store(out).manifest()
    assert m["chunk"] == 4 and m["n_tasks"] == 3
    assert _physics(read_table(out)).equals(_physics(reference))


def test_limit_runs_the_first_n_runs(study_file, reference, tmp_path):
    out = tmp_path / "limit"
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, limit=4, chunk=3)) == 0
    assert _physics(read_table(out)).equals(_physics(reference.slice(0, 4)))


def test_resume_grows_a_limited_study_to_the_whole_study(study_file, reference, tmp_path):
    """--limit 3 (one task of 3), then --resume without --limit: the first task is kept, the
    other runs are added, the table equals the whole study run at once."""
    out = tmp_path / "grow"
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, limit=3, chunk=3)) == 0
    first = (out / "runs" / "part-000000.parquet").stat()
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, resume=True)) == 0
    m = Store(out).manifest()
    assert m["n_runs"] == N_RUNS and m["n_tasks"] == 3 and Store(out).tasks()[0]["session"] == 1
    now = (out / "runs" / "part-000000.parquet").stat()
    assert (now.st_ino, now.st_mtime_ns) == (first.st_ino, first.st_mtime_ns)
    assert _physics(read_table(out)).equals(_physics(reference))


def test_worker_killed_mid_study_every_run_once_and_table_unchanged(study_file, reference, tmp_path):
    from distributed import Client, LocalCluster

    out = tmp_path / "killed"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        proc = subprocess.Popen([sys.executable, "-m", "pkm_tools.sweep", str(study_file), "--out", str(out),
                                 "--scheduler", cluster.scheduler_address, "--chunk", "1"],
                                env=_env(), stderr=subprocess.PIPE, text=True)
        try:
            _wait_manifest(out, 1, proc)
            processing = client.processing()
            busy = [w for w, keys in processing.items() if keys]
            assert busy, "no worker was running a task"
            pids = client.run(os.getpid, workers=busy[:1])
            (victim,) = pids.values()
            os.kill(victim, signal.SIGKILL)
            killed_at = len(Store(out).tasks())
            assert proc.wait(timeout=600) == 0, proc.stderr.read()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert killed_at < N_RUNS  # the kill came while tasks were left
        assert victim not in client.run(os.getpid).values()  # the worker was replaced
    table = read_table(out)
    assert sorted(table.column("run").to_pylist()) == list(range(N_RUNS))
    assert _physics(table).equals(_physics(reference))


def test_sigint_then_resume_recomputes_no_finished_task(study_file, reference, tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "pkm_tools.sweep", str(study_file), "--out", str(out),
                             "--serial", "--chunk", "1"], env=_env(), stderr=subprocess.PIPE, text=True)
    try:
        _wait_manifest(out, 2, proc)
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=120)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 130, err
    assert "--resume" in err
    store = Store(out)
    first = {t: (store.out / v["file"]).stat() for t, v in store.tasks().items()}
    assert 2 <= len(first) < N_RUNS
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, resume=True)) == 0
    tasks = store.tasks()
    assert len(tasks) == N_RUNS and len(store.manifest()["sessions"]) == 2
    for t, st in first.items():
        assert tasks[t]["session"] == 1
        now = (store.out / tasks[t]["file"]).stat()
        assert (now.st_ino, now.st_mtime_ns) == (st.st_ino, st.st_mtime_ns)
    assert all(v["session"] == 2 for t, v in tasks.items() if t not in first)
    assert _physics(read_table(out)).equals(_physics(reference))


def _alive(p) -> bool:
    import psutil

    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP"])
def test_sigterm_or_sighup_on_a_local_cluster_stops_like_sigint_then_resume_finishes(study_file, reference, tmp_path,
                                                                                     signame):
    """`pkm sweep` on its own 2-worker LocalCluster, stopped by a real SIGTERM (SIGHUP) to the
    real process: it exits with 128 + the signal number and one line saying how to resume, the
    finished tasks are on disk with their manifest, and none of the cluster's processes
    (the worker processes it started) outlives it; --resume then finishes the study, recomputing
    none of the kept tasks, and the table equals the serial one."""
    import psutil

    sig = getattr(signal, signame)
    out = tmp_path / signame
    proc = subprocess.Popen([sys.executable, "-m", "pkm_tools.sweep", str(study_file), "--out", str(out),
                             "--workers", "2", "--chunk", "1"], env=_env(), stderr=subprocess.PIPE, text=True)
    try:
        _wait_manifest(out, 2, proc)
        me = psutil.Process(proc.pid)
        workers = [c for c in me.children(recursive=True) if "spawn_main" in " ".join(c.cmdline())]
        assert len(workers) >= 2, [c.cmdline() for c in me.children(recursive=True)]
        proc.send_signal(sig)
        rc = proc.wait(timeout=300)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 128 + sig, err
    survivors = [p.pid for p in workers if _alive(p)]
    assert not survivors, f"worker processes {survivors} outlived the sweep"
    resume_lines = [ln for ln in err.splitlines() if "--resume" in ln]
    assert len(resume_lines) == 1 and f"({signame})" in resume_lines[0], err
    assert f"pkm sweep {study_file} --out {out} --resume" in resume_lines[0]
    store = Store(out)
    first = {t: (store.out / v["file"]).stat() for t, v in store.tasks().items()}
    assert 2 <= len(first) < N_RUNS, "the signal came after the last task"
    assert not list((out / "runs").glob(".*tmp*")), "a part was left half written"
    kept = read_table(out)  # the kept rows are those of the serial run (reference row i is run i)
    assert _physics(kept).equals(_physics(reference.take(kept.column("run"))))
    assert run_sweep(study_file, SweepOptions(out=out, serial=True, resume=True)) == 0
    tasks = store.tasks()
    assert len(tasks) == N_RUNS and len(store.manifest()["sessions"]) == 2
    for t, st in first.items():
        now = (store.out / tasks[t]["file"]).stat()
        assert tasks[t]["session"] == 1 and (now.st_ino, now.st_mtime_ns) == (st.st_ino, st.st_mtime_ns)
    assert _physics(read_table(out)).equals(_physics(reference))


# ----------------------------------------------------------------------------- bad study files
BAD = [
    ("unknown top-level key", ("seed: 11", "seed: 11\nsamplez: 3"), ["'samplez'", "valid:", "samples"]),
    ("unknown key in a section", ("hold: 0.02", "hold: 0.02, speed: 1"), ["'speed'", "'move'", "valid:"]),
    ("empty uniform range", ("uniform: [0.9, 1.1]", "uniform: [1.1, 0.9]"),
     ["'model.scale.m1.uniform'", "lo <= hi"]),
    ("empty list", ("disturbance: {mz: 0.2}", "disturbance: {mz: []}"), ["'disturbance.mz'", "non-empty list"]),
    ("empty move range", ("time: [0.06, 0.09]", "time: [0.09, 0.06]"), ["'move.time'", "lo <= hi"]),
    ("unknown planner", ("[fixed, gradient]", "[fixed, gradiant]"), ["'planners'", "'gradient'", "optimized"]),
    ("unknown robot", ("[3rrr, 3prrr]", "[3rrr, 4prrr]"), ["'configurations'", "'prrr_2rrr'"]),
    ("negative duration", ("time: [0.06, 0.09]", "time: [-0.06, 0.09]"), ["'move.time'", "> 0"]),
    ("negative hold", ("hold: 0.02", "hold: -0.02"), ["'move.hold'", ">= 0"]),
    ("move outside the workspace", ("x: [-0.15, 0.15]", "x: [0.8, 0.9]"), ["'move'", "[0.8, 0.9]", "valid:"]),
    ("unknown controller key", ("disturbance:", "pid: {params: {rotary.q: 1.0}}\ndisturbance:"),
     ["'pid.params'", "rotary.p"]),
]


@pytest.mark.parametrize("what, edit, words", BAD, ids=[b[0] for b in BAD])
def test_bad_study_file_names_file_key_and_valid(tmp_path, what, edit, words):
    p = tmp_path / "bad.yaml"
    assert edit[0] in STUDY
    p.write_text(STUDY.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)), msg
    for w in words:
        assert w in msg, (w, msg)


def test_bad_study_file_on_the_command_line_runs_nothing(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(STUDY.replace("hold: 0.02", "hold: -1.0"))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "pkm_tools.cli", "sweep", str(p), "--out", str(out)],
                       env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "move.hold" in lines[0] and str(p) in lines[0], r.stderr
    assert not out.exists()


# ----------------------------------------------------------------------------- the cheaper runs
def _rel(a, b) -> float:
    """max |a - b| relative to the magnitude of b (the field's scale, so exact zeros count)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def test_path_sample_equals_evaluate_at_every_time():
    """The vectorised path (used for the planner's batches) against the scalar one, on a path of
    two moves with holds, before its start and after its end."""
    from pkm_planner.trajectory import PosePath

    path = PosePath([[0.1, 0.0, 0.3], [-0.1, 0.05, 0.6], [0.0, 0.1, 0.4]], [0.3, 0.25], [0.1, 0.05, 0.2],
                    start_time=0.01)
    ts = np.arange(-50, 9500) * 1e-4
    X, Xd, Xdd = path.sample(ts)
    ref = [path.evaluate(float(t)) for t in ts]
    for got, k in ((X, 0), (Xd, 1), (Xdd, 2)):
        want = np.array([r[k] for r in ref])
        assert _rel(got, want) <= 1e-13
    assert np.array_equal(X[ts < 0.11], np.tile(path.poses[0], (int(np.sum(ts < 0.11)), 1)))
    assert np.array_equal(X[ts >= 0.71], np.tile(path.poses[2], (int(np.sum(ts >= 0.71)), 1)))


@pytest.mark.parametrize("configuration, planner", [("3rrr", "none"), ("3prrr", "fixed"), ("2prrr_rrr", "optimized"),
                                                    ("prrr_2rrr", "gradient")])
def test_batched_setpoints_equal_the_scalar_planner(configuration, planner):
    """The runs take their plan in batches (one vectorised path and profile evaluation per
    batch); the scalar Planner.setpoint (path and strategy per time) is the reference: every
    field within 1e-9 of its scale."""
    from pkm_tools.experiment.runs import make_planner
    from pkm_tools.experiment.spec import RunSpec
    from pkm_sim.robot import load_robot

    spec = RunSpec(configuration, planner, False, duration=0.5)
    robot = load_robot(configuration)
    batch, scalar = make_planner(spec, robot), make_planner(spec, robot)
    ts = np.arange(2500) * 2e-4
    got = [sp for k in range(0, ts.size, 16) for sp in batch.setpoints(ts[k:k + 16])]
    want = [scalar.setpoint(float(t)) for t in ts]
    for f in ("position", "velocity", "acceleration", "pose", "pose_d", "pose_dd", "zeta", "zeta_d", "zeta_dd", "q", "qd",
              "qdd"):
        assert _rel([getattr(s, f) for s in got], [getattr(s, f) for s in want]) <= 1e-9, f
    assert [s.valid for s in got] == [s.valid for s in want]


# ----------------------------------------------------------------------------- pkm sweep report
PAPER_STUDY = textwrap.dedent("""\
    name: tiny_model_errors
    seed: 5
    samples: 2
    configurations: [3rrr, 3prrr]
    planners: [fixed]
    disturbance: {mz: [0.0, 0.3]}
    move: {type: paper, duration: 0.3}
    model: {scale: {m1: {uniform: [0.9, 1.1]}, l2: {uniform: [0.9, 1.1]}}}
    """)


def _pct(x: float) -> str:
    """A rate as the report prints its estimate: a whole percent, one decimal below 10 % (the report
    also takes its interval's ends into that choice; the tables here have none above 10 % then)."""
    return f"{100.0 * x:.1f} %" if 100.0 * x < 10.0 else f"{100.0 * x:.0f} %"


def _med(v: np.ndarray) -> str:
    """A median as the report prints it: 3 significant digits, '–' where the column is all null."""
    v = v[np.isfinite(v)]
    return f"{np.median(v):.3g}" if v.size else "–"


def _estimate(cell: str) -> str:
    """The estimate of a report cell "estimate [lower, upper]" (its interval checked to hold it)."""
    if "[" not in cell:
        return cell
    est, ci = cell.split(" [")
    lo, hi = (float(v) for v in ci.rstrip("]").split(","))
    value = float(est.rstrip(" %"))
    assert lo <= value <= hi or abs(value - lo) < 1e-9 or abs(value - hi) < 1e-9, cell
    return est


def _md_rows(section: str, heading: str) -> list[list[str]]:
    """The body rows of the first markdown table after ``heading`` (cells stripped)."""
    lines = section[section.index(heading):].splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("|---"))
    out = []
    for ln in lines[start + 1:]:
        if not ln.startswith("|"):
            break
        out.append([c.strip() for c in ln.strip("|").split("|")])
    return out


def test_report_figures_and_readme_section_from_the_tables(reference_dir, tmp_path):
    """`pkm sweep report` on two finished studies (random moves, and model errors on the paper's
    path): the figures are written, the README section is replaced between its markers (the
    text around it kept, run twice: one section), and its numbers are those computed here from
    the Parquet tables (numpy on the columns, not the report's code)."""
    import shutil

    from pkm_tools.sweep.cli import main

    rand = tmp_path / "random"
    shutil.copytree(reference_dir, rand)
    pf = tmp_path / "paper.yaml"
    pf.write_text(PAPER_STUDY)
    paper = tmp_path / "paper"
    assert run_sweep(pf, SweepOptions(out=paper, serial=True)) == 0
    readme = tmp_path / "README.md"
    readme.write_text("# Title\n\nbefore\n\n<!-- sweep:start -->\nold text 42 %\n<!-- sweep:end -->\n\nafter\n")
    headline = tmp_path / "headline.md"
    for _ in range(2):
        assert main(["report", str(rand), str(paper), "--doc", str(readme), "--headline", str(headline)]) == 0
    text = readme.read_text()
    assert text.count("<!-- sweep:start -->") == 1 and text.count("<!-- sweep:end -->") == 1
    assert text.startswith("# Title\n\nbefore\n\n<!-- sweep:start -->\n") and text.endswith("<!-- sweep:end -->\n\nafter\n")
    assert "old text" not in text
    head = headline.read_text()
    assert head.count("<!-- sweep-headline:start -->") == 1 and "[README.md](README.md)" in head
    section = text[text.index("<!-- sweep:start -->"):text.index("<!-- sweep:end -->")]
    for d in (rand, paper):
        for f in ("fig_cdf.png", "fig_crossings.png", "fig_paired.png"):
            if d == paper and f == "fig_paired.png":
                continue  # one planner: no pairs of planners
            assert (d / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", (d, f)
        assert (d / "summary.json").exists() and (d / "summary.md").exists()
    assert "](random/fig_cdf.png)" in section and "](paper/fig_cdf.png)" in section

    # random moves: per configuration and planner, from the columns (each cell: the estimate, then its interval)
    t = read_table(rand).to_pydict()
    rows = _md_rows(section, "## Beyond the paper: random moves")
    assert len(rows) == 3
    for cells in rows:
        sel = [i for i in range(len(t["run"])) if t["configuration"][i] == cells[0] and t["planner"][i] == cells[1]]
        col = {k: np.array([np.nan if t[k][i] is None else t[k][i] for i in sel], dtype=float) for k in
               ("completed", "crossed_plan", "crossed_actual", "min_type2_margin_plan", "min_type2_margin",
                "peak_orientation_error_rad", "peak_force_N")}
        est = [_estimate(c) for c in cells[3:]]
        assert [cells[2]] + est == [str(len(sel)), _pct(col["completed"].mean()), _pct(col["crossed_plan"].mean()),
                                    _pct(col["crossed_actual"].mean()), _med(col["min_type2_margin_plan"]),
                                    _med(col["min_type2_margin"]), _med(col["peak_orientation_error_rad"] * 1e3),
                                    _med(col["peak_force_N"])], cells
    # the paired comparison: 3prrr gradient vs fixed on the same samples
    pair = [p for p in _md_rows(section, "Paired comparison") if p[1:3] == ["fixed", "gradient"]][0]
    mf = {t["sample"][i]: t["min_type2_margin"][i] for i in range(len(t["run"])) if t["planner"][i] == "fixed"}
    mg = {t["sample"][i]: t["min_type2_margin"][i] for i in range(len(t["run"])) if t["planner"][i] == "gradient"}
    assert pair[:4] == ["3prrr", "fixed", "gradient", "3"] and _estimate(pair[4]) == _pct(np.mean([mg[k] > mf[k] for k in mf]))
    assert _estimate(pair[5]) == f"{np.median([mg[k] / mf[k] for k in mf]):.3g}"

    # model errors: the 3PRRR's peak errors over the 3RRR's on the same draw and Mz
    t = read_table(paper).to_pydict()
    key = lambda i: (t["sample"][i], t["mz_Nm"][i])  # noqa: E731
    base = {key(i): i for i in range(len(t["run"])) if t["configuration"][i] == "3rrr"}
    red = [i for i in range(len(t["run"])) if t["configuration"][i] == "3prrr"]
    assert len(base) == len(red) == 4
    ra = np.array([t["peak_orientation_error_rad"][i] / t["peak_orientation_error_rad"][base[key(i)]] for i in red])
    rp = np.array([t["peak_position_error_m"][i] / t["peak_position_error_m"][base[key(i)]] for i in red])
    rows = _md_rows(section, "### How robust is each configuration's advantage?")
    assert rows[0][:2] == ["3rrr", "none"]
    assert [_estimate(c) for c in rows[1][:9]] == ["3prrr", "fixed", "4", _pct(np.mean(ra < 1)), f"{np.median(ra):.3g}",
                                                   f"{ra.max():.3g}", _pct(np.mean(rp < 1)), f"{np.median(rp):.3g}",
                                                   f"{rp.max():.3g}"], rows[1]
    assert "Mz in {0, 0.3} N m" in section


# ----------------------------------------------------------------------------- the two loops
BOTH_LOOPS = textwrap.dedent("""\
    name: both_loops
    seed: 37
    samples: 3
    configurations: [3rrr, prrr_2rrr, 3prrr]
    planners: [fixed, gradient, optimized]
    feedforward: [false, true]
    planner_params: {gradient.settle_time: 0.05}
    pid: {params: PID}
    disturbance: {mz: 0.2}
    move: {type: random, x: [-0.15, 0.15], y: [-0.15, 0.15], alpha: [0.3, 0.7], time: [0.06, 0.09], hold: 0.02,
           min_distance: 0.03}
    model: {scale: {m1: {uniform: [0.9, 1.1]}, l3: {uniform: [0.95, 1.05]}}}
    """)
#: The controller options the comparison runs with: Table 3 (the studies'), and every PID feature the
#: compiled loop mirrors (clamps, back-calculation, deadband, derivative filter, backward difference).
PID_VARIANTS = {
    "table3": "{}",
    "clamps_filter_difference": "{rotary.i_clamp_min: -0.02, rotary.i_clamp_max: 0.02, linear.u_clamp_min: -15.0, "
                                "linear.u_clamp_max: 15.0, linear.antiwindup_strategy: back_calculation, "
                                "rotary.error_deadband: 1.0e-4, rotary.derivative_filter_time_constant: 5.0e-4, "
                                "derivative_source: difference}",
}
#: Relative tolerance of every float metric, and the absolute floor of each kind (see the test).
REL_TOL = 1e-8
ABS_TOL = {"max_constraint_residual_m": 1e-13}
ABS_FLOOR = 1e-12


@pytest.mark.parametrize("pid", list(PID_VARIANTS))
def test_compiled_loop_equals_the_python_loop(tmp_path, pid):
    """pkm sweep --loop compiled (the default) and --loop python give the same table: the same runs
    (3RRR, PRRR+2RRR and 3PRRR x fixed, gradient, optimized x feed-forward off and on, model errors,
    the 0.2 N m disturbance), every metric equal within REL_TOL = 1e-8 relative (and 1e-12 absolute,
    1e-13 m for the constraint residual, which both keep at rounding level, 1e-14 m), the counts, the
    crossing flags and the completed flags identical, an error in both or in neither.

    Why these tolerances: the two loops evaluate the same formulas in other orders (numpy's
    vectorised functions and LAPACK against scalar compiled code), so each evaluation differs by a few
    ulp (1e-16 relative); the closed loop passes such differences on, and over the 200 runs of the
    first 20 moves of config/studies/random_moves.yaml (crossings of type II included) the largest
    relative difference of a metric is of order 1e-11 (this comparison on that study).  1e-8 keeps a margin of 1000 over that,
    and is 1e5 finer than the 3 significant figures the report shows."""
    sf = tmp_path / "both.yaml"
    sf.write_text(BOTH_LOOPS.replace("PID", PID_VARIANTS[pid]))
    tables = {}
    for loop in ("python", "compiled"):
        out = tmp_path / loop
        assert run_sweep(sf, SweepOptions(out=out, serial=True, loop=loop)) == 0
        tables[loop] = read_table(out).to_pylist()
    py, co = tables["python"], tables["compiled"]
    assert len(py) == len(co) == 3 * (1 + 2 * 3) * 2
    floats = 0
    for a, b in zip(py, co):
        assert a["run"] == b["run"]
        for k, x in a.items():
            y = b[k]
            if k == "wall_time_s":
                continue
            if k == "error":
                assert bool(x) == bool(y) and x.split(":")[0] == y.split(":")[0], (a["run"], x, y)
            elif x is None or y is None or isinstance(x, (bool, int, str)):
                assert x == y, (a["run"], a["configuration"], a["planner"], k, x, y)
            else:
                floats += 1
                tol = max(REL_TOL * max(abs(x), abs(y)), ABS_TOL.get(k, ABS_FLOOR))
                assert abs(x - y) <= tol, (a["run"], a["configuration"], a["planner"], k, x, y, abs(x - y))
    assert floats > 1000  # the comparison is not vacuous
    assert any(r["crossed_plan"] for r in py)  # a 3RRR move of this seed crosses type II: the sensitive case


def test_report_intervals_cover_known_truths_and_the_findings_follow_them():
    """The report's 95 % bootstrap intervals over moves, on synthetic tables whose truth is known: a
    crossing rate of 0.3 over 2000 moves (the interval holds 0.3 and is as wide as the binomial's,
    2 x 1.96 sqrt(p (1 - p) / n) within 20 %), a median of normal margins (width 2 x 1.96 x 1.2533
    sigma / sqrt(n) within 20 %), and paired margin ratios of 1.1 (the interval excludes 1: "larger")
    and of 1 (it holds 1: "cannot be told apart")."""
    from pkm_tools.sweep.statistics import summarise

    rng = np.random.default_rng(4)
    n = 2000
    rows = []
    for s in range(n):
        m_fixed = float(rng.normal(1.0, 0.2))
        common = dict(sample=s, feedforward=False, pid_scale=1.0, mz_Nm=0.2, fx_N=0.0, fy_N=0.0, x0_m=0.0, completed=True,
                      peak_orientation_error_rad=0.01, peak_position_error_m=0.001, peak_force_N=5.0,
                      peak_carriage_acceleration_m_s2=1.0,
                      min_type2_margin_plan=1.0)
        rows.append({**common, "configuration": "3rrr", "planner": "none", "crossed_plan": bool(rng.random() < 0.3),
                     "crossed_actual": bool(rng.random() < 0.3), "min_type2_margin": m_fixed})
        rows.append({**common, "configuration": "3prrr", "planner": "fixed", "crossed_plan": False,
                     "crossed_actual": False, "min_type2_margin": m_fixed})
        rows.append({**common, "configuration": "3prrr", "planner": "gradient", "crossed_plan": False,
                     "crossed_actual": False, "min_type2_margin": m_fixed * 1.1 * float(rng.lognormal(0.0, 0.05))})
        rows.append({**common, "configuration": "3prrr", "planner": "optimized", "crossed_plan": False,
                     "crossed_actual": False, "min_type2_margin": m_fixed * float(rng.lognormal(0.0, 0.05))})
    summary = summarise(rows, seed=1)
    g = {(e["configuration"], e["planner"]): e for e in summary["groups"]}
    c = g[("3rrr", "none")]["crossed_actual"]
    assert c["lo"] < 0.3 < c["hi"]
    assert (c["hi"] - c["lo"]) == pytest.approx(2 * 1.96 * np.sqrt(0.3 * 0.7 / n), rel=0.2)
    med = g[("3rrr", "none")]["median_min_margin"]
    assert med["lo"] < 1.0 < med["hi"] and (med["hi"] - med["lo"]) == pytest.approx(2 * 1.96 * 1.2533 * 0.2 / np.sqrt(n),
                                                                                     rel=0.2)
    p = {(e["a"], e["b"]): e for e in summary["paired"]}
    assert p[("fixed", "gradient")]["median_margin_ratio_b_over_a"]["lo"] > 1.05
    r0 = p[("fixed", "optimized")]["median_margin_ratio_b_over_a"]
    assert r0["lo"] < 1.0 < r0["hi"]
    summary["manifest"] = {"study": "synthetic", "study_file": "-", "n_runs": 4 * n, "n_runs_study": 4 * n, "chunk": 64,
                           "n_tasks": 1, "tasks_finished": 1}
    from pkm_tools.sweep.study_doc import _findings

    words = " ".join(_findings(summary))
    assert "*gradient* keeps a larger minimum margin in motion than *fixed*" in words
    assert "*optimized* cannot be told apart, in the median minimum margin of the motion, from *fixed*" in words
    assert "3prrr crosses in motion, against the 3RRR on the same moves: with *fixed* less often" in words


# ----------------------------------------------------------------------------- the cluster path at scale
def test_scheduler_sizes_the_chunk_from_the_clusters_workers(study_file, reference, tmp_path):
    """With --scheduler and no --chunk the default chunk comes from the workers of that cluster (3 here),
    not from the driver's cores."""
    from distributed import Client, LocalCluster

    from pkm_tools.sweep.execute import default_chunk

    out = tmp_path / "sized"
    with LocalCluster(n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster):
        assert run_sweep(study_file, SweepOptions(out=out, scheduler=cluster.scheduler_address)) == 0
    m = Store(out).manifest()
    assert m["chunk"] == default_chunk(N_RUNS, 3) != default_chunk(N_RUNS, 2)
    assert "3 workers" in m["sessions"][-1]["mode"]
    assert _physics(read_table(out)).equals(_physics(reference))


def test_the_driver_holds_a_bounded_number_of_tasks_and_appends_one_line_per_task(study_file, reference, tmp_path):
    """At most ``in_flight`` tasks are submitted at a time and each result is released once its part is
    written (the client holds no more futures than that: their rows leave the workers), and finishing a
    task appends one line to tasks.jsonl while manifest.json is not rewritten: the driver's cost per task
    does not grow with the study."""
    from distributed import Client, LocalCluster

    out = tmp_path / "bounded"
    held, manifests, lines = [], [], []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        def on_task(t: int) -> None:
            held.append(sum(1 for k in client.futures if str(k).startswith("sweep-")))
            manifests.append((out / "manifest.json").stat().st_mtime_ns)
            lines.append(len((out / "tasks.jsonl").read_text().splitlines()))

        assert run_sweep(study_file, SweepOptions(out=out, scheduler=cluster.scheduler_address, chunk=1, in_flight=2),
                         on_task=on_task) == 0
    assert len(held) == N_RUNS and max(held) <= 2, held
    assert len(set(manifests)) == 1  # the manifest of the session's start, untouched until its end
    assert lines == list(range(1, N_RUNS + 1))
    assert _physics(read_table(out)).equals(_physics(reference))
