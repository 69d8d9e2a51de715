"""Speed and accuracy of the simulation paths, side by side in one run.

Scenario (docs/model.md, reference path): the 3PRRR on the paper's pick-and-place path with the sliders held
at zeta = (0.10, -0.05, 0.02) m; the inverse-dynamics efforts of the planned motion
(eq. 20) sampled at t_k = k T and held over each period T (zero-order hold), fed forward
open loop from the planned start state.  Every method integrates *the same held efforts*;
its error is the deviation from a tight reference integration of them (our index-1 KKT
form, RK4 with 32 sub-steps per period, checked against 64 sub-steps and against scipy's
DOP853 on the numpy model).

Deviation = max over the periods of max(|(x, y) - (x, y)_ref|, h |alpha - alpha_ref|) in m
(alpha converted by the platform radius h = 0.0597 m, the displacement of the points C_i).
Residual = max |g(q)| (m) for ours, the largest opening of the loop-closing connect
constraints for MuJoCo.  Times are medians over repeated runs of the whole scenario, in
microseconds per control period (including the Python call of each period); the real-time
factor is T / (time per period).

Run ``python bench/run_all.py`` (``make bench``) for the table.
"""
from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import pkm_sim  # noqa: E402
from pkm_sim import dynamics as dy  # noqa: E402
from pkm_sim.compiled import closed_loop, layout, stepper  # noqa: E402
from pkm_sim.robot import ACTUATOR_IDX  # noqa: E402

ZETA = (0.10, -0.05, 0.02)  # m, the fixed-zeta baseline of docs/model.md (constant slider positions)
#: MuJoCo settings reaching <= 1e-6 m on the scenario (found by a sweep of timestep, integrator
#: and constraint stiffness; stiffer solref is unstable at this step, softer is less accurate).
MUJOCO_TIGHT = dict(integrator="RK4", solref=(-3e7, -1.1e4), solimp=(0.9999, 0.9999, 0.001, 0.5, 2.0),
                    tolerance=1e-12, iterations=100)
MUJOCO_TIGHT_SUBSTEPS = 4  # 0.25 ms steps per 1 ms period


@dataclass
class Scenario:
    """Held efforts E (K, 6) over periods T (s) from the consistent start (q0, qd0)."""

    robot: Any
    T: float
    q0: np.ndarray
    qd0: np.ndarray
    E: np.ndarray
    ref_pose: np.ndarray  # (K + 1, 3) tight reference poses at t_0 .. t_K

    @property
    def K(self) -> int:
        return self.E.shape[0]


@dataclass
class Row:
    method: str
    h: float  # s, internal step
    us_per_period: float
    rtf: float
    deviation: float  # m
    residual: float  # m
    note: str = ""
    best_us: float = math.nan  # us / period, best run


def paper_feedforward(robot_name: str = "3prrr", T: float = 1e-3, duration: float = 0.45,
                      zeta: tuple[float, float, float] = ZETA, ref_substeps: int = 32) -> Scenario:
    """The scenario of the module docstring with its tight reference."""
    from pkm_planner.trajectory import paper_path

    robot = pkm_sim.load_robot(robot_name)
    path = paper_path()
    K = int(round(duration / T))
    E = np.zeros((K, 6))
    for k in range(K):
        X, Xd, Xdd = path.evaluate(k * T)
        q, qd, qdd = dy.complete_state(robot, X, Xd, Xdd, zeta)
        E[k] = dy.inverse_dynamics(robot, q, qd, qdd)
    q0, qd0, _ = dy.complete_state(robot, path.evaluate(0.0)[0], (0, 0, 0), (0, 0, 0), zeta)
    ref = reference_poses(robot, T, q0, qd0, E, ref_substeps)
    return Scenario(robot, T, q0, qd0, E, ref)


def reference_poses(robot: Any, T: float, q0: np.ndarray, qd0: np.ndarray, E: np.ndarray, substeps: int) -> np.ndarray:
    st = stepper.CompiledStepper(robot, "kkt_rk4", T, substeps)
    st.reset(q0, qd0)
    out = [q0[9:12].copy()]
    for e in E:
        out.append(st.step(e)[layout.ST_Q + 9:layout.ST_Q + 12])
    return np.array(out)


def deviation(robot: Any, poses: np.ndarray, ref: np.ndarray) -> float:
    """max_k max(|(x, y) - ref|, h |alpha - ref|) (m)."""
    d = poses - ref[: len(poses)]
    return float(max(np.sqrt((d[:, :2] ** 2).sum(axis=1)).max(), robot.h * np.abs(d[:, 2]).max()))


@dataclass
class Pending:
    """A row whose accuracy is known and whose timing is still to be measured by :func:`measure`."""

    row: Row
    run: Callable[[], float]  # one whole run; returns the seconds spent stepping (set-up excluded)
    n_periods: int
    repeats: int
    period: float  # s, control period of the scenario


def _pending(row: Row, run: Callable[[], float], n_periods: int, repeats: int, period: float) -> Pending:
    return Pending(row, run, n_periods, repeats, period)


def measure(items: list[Pending]) -> list[Row]:
    """Time every item, interleaved: round r runs each item whose ``repeats`` > r once, so a
    burst of load from other processes hits all rows alike.  Median (and best) wall time per
    control period of the stepping loop (the reset to the start state is not timed); the
    real-time factor from the median."""
    times: list[list[float]] = [[] for _ in items]
    for r in range(max(p.repeats for p in items)):
        for j, p in enumerate(items):
            if r < p.repeats:
                times[j].append(p.run() / p.n_periods)
    rows = []
    for p, t in zip(items, times):
        us = statistics.median(t) * 1e6
        p.row.us_per_period, p.row.best_us, p.row.rtf = us, min(t) * 1e6, p.period / (us * 1e-6)
        rows.append(p.row)
    return rows


# ------------------------------------------------------------------ our methods
def bench_fast(sc: Scenario, integrator: str, substeps: int, repeats: int = 41) -> Pending:
    """The compiled stepper (CompiledStepper.step per period)."""
    st = stepper.CompiledStepper(sc.robot, integrator, sc.T, substeps)
    blocks: list[np.ndarray] = []

    def run() -> float:
        st.reset(sc.q0, sc.qd0)
        blocks.clear()
        step, append = st.step, blocks.append
        t0 = time.perf_counter()
        for e in sc.E:
            append(step(e))
        return time.perf_counter() - t0

    run()
    poses = np.array([sc.q0[9:12]] + [b[layout.ST_Q + 9:layout.ST_Q + 12] for b in blocks])
    res = max(b[layout.ST_RESG] for b in blocks)
    return _pending(Row(f"fast {integrator}", sc.T / substeps, math.nan, math.nan,
                        deviation(sc.robot, poses, sc.ref_pose), res), run, sc.K, repeats, sc.T)


def bench_simulator(sc: Scenario, integrator: str, substeps: int, repeats: int = 3, max_periods: int | None = None,
                    label: str | None = None, **kw: Any) -> Pending:
    """The public :class:`pkm_sim.Simulator` (whatever backend it uses by default, or ``kw``)."""
    from pkm_planner.trajectory import paper_path

    sim = pkm_sim.Simulator(sc.robot, dt=sc.T, integrator=integrator, substeps=substeps, **kw)
    pose0 = paper_path().evaluate(0.0)[0]
    E = sc.E if max_periods is None else sc.E[:max_periods]
    states: list[Any] = []

    def run() -> float:
        sim.reset(pose0, ZETA)
        states.clear()
        step, append = sim.step, states.append
        t0 = time.perf_counter()
        for e in E:
            append(step(e))
        return time.perf_counter() - t0

    run()
    poses = np.array([sc.q0[9:12]] + [np.asarray(s.pose) for s in states])
    res = max(float(s.constraint_residual) for s in states)
    backend = getattr(sim, "backend", None)
    name = label or f"pkm_sim.Simulator {integrator}" + (f" ({backend})" if backend else "")
    note = "" if max_periods is None else f"first {len(E)} periods"
    return _pending(Row(name, sc.T / substeps, math.nan, math.nan, deviation(sc.robot, poses, sc.ref_pose), res, note),
                    run, len(E), repeats, sc.T)


def bench_numpy(sc: Scenario, integrator: str, substeps: int, max_periods: int = 60, repeats: int = 3) -> Pending:
    """The readable numpy reference (pkm_sim.integrators), driven period by period."""
    from pkm_sim import integrators as itg

    k = dy.model_constants(sc.robot)
    integ = itg.make_integrator(integrator, k)
    h = sc.T / substeps
    E = sc.E[:max_periods]
    out: list[np.ndarray] = []
    res = [0.0]

    def run() -> float:
        y = integ.initial_state(sc.q0, sc.qd0, dy.generalized_force(k, np.zeros(6)), h)
        out.clear()
        t0 = time.perf_counter()
        for e in E:
            f = dy.generalized_force(k, e)
            for j in range(substeps):
                y = integ.step(j * h, h, y, lambda _t, f=f: f, held=(j == 0))
            out.append(y.q)
        return time.perf_counter() - t0

    run()
    res = max(float(np.abs(dy.extended_constraints(k, q)).max()) for q in out)
    poses = np.array([sc.q0[9:12]] + [q[9:12] for q in out])
    return _pending(Row(f"numpy reference {integrator}", h, math.nan, math.nan, deviation(sc.robot, poses, sc.ref_pose),
                        res, f"first {len(E)} periods"), run, len(E), repeats, sc.T)


# ------------------------------------------------------------------ MuJoCo
def bench_mujoco(sc: Scenario, label: str, substeps: int, repeats: int = 7, **options: Any) -> Pending:
    """MuJoCo on the same mechanism (bench/mujoco_model.py), ``substeps`` mj_step per period."""
    import mujoco

    from mujoco_model import MujocoPkm

    mj = MujocoPkm(sc.robot, timestep=sc.T / substeps, **options)
    poses: list[np.ndarray] = []

    def run() -> float:
        mj.set_state(sc.q0, sc.qd0)
        poses.clear()
        m, d, step, set_effort = mj.model, mj.data, mujoco.mj_step, mj.set_effort
        t0 = time.perf_counter()
        for e in sc.E:
            set_effort(e)
            step(m, d, substeps)
            poses.append(d.qpos[mj.pose_adr].copy())
        return time.perf_counter() - t0

    # accuracy pass with the loop residual (not timed)
    mj.set_state(sc.q0, sc.qd0)
    res = 0.0
    for e in sc.E:
        mj.set_effort(e)
        mujoco.mj_step(mj.model, mj.data, substeps)
        res = max(res, mj.loop_residual())
    run()
    dev = deviation(sc.robot, np.array([sc.q0[9:12]] + poses), sc.ref_pose)
    return _pending(Row(label, sc.T / substeps, math.nan, math.nan, dev, res), run, sc.K, repeats, sc.T)


# ------------------------------------------------------------------ start-up
_START_CODE = """
import time
t0 = time.perf_counter()
import numpy as np
import pkm_sim
t1 = time.perf_counter()
sim = pkm_sim.Simulator("3prrr", dt=1e-3)
sim.reset((0.0, 0.0, 0.0), (0.10, -0.05, 0.02))
sim.step(np.zeros(6))
t2 = time.perf_counter()
from pkm_sim.compiled import step
print(sum(step.step_out_kernel.stats.cache_misses.values()), t1 - t0, t2 - t1)
"""


def bench_startup(repeats: int = 7) -> list[dict[str, Any]]:
    """A cached start in a fresh process (the kernels loaded from numba's on-disk cache):
    median seconds of the imports (numpy, pkm_sim), of Simulator() + reset + first step,
    their sum, and the process wall time (interpreter start and exit included)."""
    import subprocess

    runs: list[tuple[float, float, float]] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _START_CODE], capture_output=True, text=True, check=True,
                             timeout=900)
        wall = time.perf_counter() - t0
        misses, a, b = out.stdout.split()
        if int(misses):
            raise RuntimeError("bench_startup: the step kernel was compiled, not loaded (run python -m pkm_sim.compiled.warmup)")
        runs.append((float(a), float(b), wall))
    imp, first, wall = (statistics.median(x) for x in zip(*runs))
    return [dict(kernels="numba JIT, on-disk cache", imports=imp, first_step=first, total=imp + first, wall=wall,
                 n=repeats)]


# ------------------------------------------------------------------ closed loop and batch
def closed_loop_inputs(robot_name: str = "3prrr", dt: float = 2e-4, duration: float = 1.2,
                       zeta: tuple[float, float, float] = ZETA):
    """Setpoints (actuator positions and rates) of the paper path with constant zeta, at the
    control period dt (s), the desired poses, and the 0.2 N m disturbance over the whole run."""
    from pkm_planner.trajectory import paper_path

    robot = pkm_sim.load_robot(robot_name)
    path = paper_path()
    K = int(round(duration / dt))
    sp, sv, des = np.zeros((K, 6)), np.zeros((K, 6)), np.zeros((K + 1, 3))
    for k in range(K + 1):
        X, Xd, Xdd = path.evaluate(k * dt)
        des[k] = X
        if k < K:
            q, qd, _ = dy.complete_state(robot, X, Xd, Xdd, zeta)
            sp[k], sv[k] = q[ACTUATOR_IDX], qd[ACTUATOR_IDX]
    q0, qd0, _ = dy.complete_state(robot, path.evaluate(0.0)[0], (0, 0, 0), (0, 0, 0), zeta)
    wrench = np.tile([0.0, 0.0, 0.2], (K, 1))
    return robot, q0, qd0, sp, sv, des, wrench


TABLE3 = np.array([[113.4, 46.7, 12.3]] * 3 + [[3360.0, 8774.0, 218.0]] * 3)  # [P, I, D] per actuator


def bench_closed_loop(repeats: int = 3) -> dict[str, Any]:
    """The 1.2 s paper scenario (3PRRR, Table 3 PID at 0.2 ms, 0.2 N m disturbance on):
    compiled PID + step (run_batch, N = 1) and pkm_control.Controller + Simulator in Python."""
    from pkm_control.controller import Controller

    robot, q0, qd0, sp, sv, des, wrench = closed_loop_inputs()
    dt, K = 2e-4, sp.shape[0]
    walls, res = [], None
    for _ in range(repeats):
        res = closed_loop.run_batch(robot, q0, qd0, sp, sv, TABLE3, wrench=wrench, desired_pose=des, dt=dt, threads=1)
        walls.append(res.wall_time)
    compiled = dict(wall=statistics.median(walls), err=float(res.max_position_error[0]),
                    err_alpha=float(res.max_alpha_error[0]), status=int(res.status[0]))
    # Python controller + public Simulator, the way run_core drives them (one repeat: slower)
    sim = pkm_sim.Simulator(robot, dt=dt)
    from pkm_planner.trajectory import paper_path

    ctl = Controller(robot)
    s = sim.reset(paper_path().evaluate(0.0)[0], ZETA)
    t0 = time.perf_counter()
    err = 0.0
    for k in range(K):
        e = ctl.step(sp[k], sv[k], s.actuator_position, s.actuator_velocity)
        s = sim.step(e, wrench[k])
        err = max(err, float(np.hypot(*(np.asarray(s.pose[:2]) - des[k + 1, :2]))))
    py_wall = time.perf_counter() - t0
    backend = getattr(sim, "backend", "default")
    return dict(duration=K * dt, dt=dt, compiled=compiled, python=dict(wall=py_wall, err=err, backend=backend))


def bench_batch(n: int = 64, threads: tuple[int, ...] = (1, 2)) -> list[dict[str, Any]]:
    """A gain sweep of the closed-loop paper scenario: N simulations with gains scaled 0.5..1.5."""
    robot, q0, qd0, sp, sv, des, wrench = closed_loop_inputs()
    gains = np.stack([TABLE3 * s for s in np.linspace(0.5, 1.5, n)])
    out = []
    for th in threads:
        r = closed_loop.run_batch(robot, q0, qd0, sp, sv, gains, wrench=wrench, desired_pose=des, dt=2e-4, threads=th)
        out.append(dict(n=n, threads=th, wall=r.wall_time, sims_per_second=r.simulations_per_second,
                        steps_per_second=r.steps_per_second, ok=int((r.status == 0).sum()),
                        duration=sp.shape[0] * 2e-4))
    return out


# ------------------------------------------------------------------ machine
def machine() -> dict[str, str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba

    versions = f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}"
    try:
        import mujoco

        versions += f", mujoco {mujoco.__version__}"
    except ImportError:
        versions += ", mujoco not installed"
    load = " / ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    return dict(date=time.strftime("%Y-%m-%d %H:%M %Z"), cpu=cpu, cores=str(os.cpu_count()), versions=versions,
                load=load)


def fmt_row(r: Row) -> str:
    h = f"{r.h * 1e3:g} ms"
    return (f"| {r.method} | {h} | {r.us_per_period:.2f} | {r.best_us:.2f} | {r.rtf:,.0f}x | {r.deviation:.1e} | "
            f"{r.residual:.1e} | {r.note} |")


def reference_self_check(sc: Scenario, substeps: int = 32) -> float:
    """Deviation (m) between the reference (``substeps``) and one with twice the sub-steps."""
    finer = reference_poses(sc.robot, sc.T, sc.q0, sc.qd0, sc.E, 2 * substeps)
    return deviation(sc.robot, sc.ref_pose, finer)


def reference_vs_dop853(sc: Scenario, periods: int = 60, rtol: float = 1e-12, atol: float = 1e-14) -> float:
    """Deviation (m) of the reference from scipy's DOP853 on the numpy model's index-1 ODE
    (pkm_sim.integrators.kkt_accelerations), restarted at every effort jump: an independent
    integrator and implementation of the same equations."""
    from scipy.integrate import solve_ivp

    from pkm_sim import integrators as itg

    k = dy.model_constants(sc.robot)
    y = np.concatenate([sc.q0, sc.qd0])
    poses = [sc.q0[9:12].copy()]
    for j in range(periods):
        f = dy.generalized_force(k, sc.E[j])

        def rhs(_t, yy, f=f):
            return np.concatenate([yy[12:], itg.kkt_accelerations(k, yy[:12], yy[12:], f)[0]])

        sol = solve_ivp(rhs, (0.0, sc.T), y, method="DOP853", rtol=rtol, atol=atol)
        y = sol.y[:, -1]
        poses.append(y[9:12].copy())
    return deviation(sc.robot, np.array(poses), sc.ref_pose)
