"""The compiled backend (pkm_sim.compiled) against the readable numpy reference and against
independent truths (tests/data/reference_cases.json, the equations of motion, energy).  No timing assertions."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim.compiled import cache, closed_loop, inverse_dynamics, layout, model, numerics, stepper
from pkm_sim import integrators as itg
from pkm_sim.robot import ACTUATOR_IDX, ZETA_IDX
from reference_cases import reference_cases

ROBOTS = ["3prrr", "3rrr", "prrr_2rrr", "2prrr_rrr"]


def moving_state(robot, seed=0):
    """A consistent state (g = 0, G qd = 0) with every joint moving, locked sliders at 0."""
    rng = np.random.default_rng(seed)
    active = np.asarray(robot.prismatic_active, float)
    pose = np.array([0.05, 0.02, 0.3]) + rng.normal(0, [0.03, 0.03, 0.1])
    return dy.complete_state(
        robot, pose, rng.normal(0, 0.3, 3), rng.normal(0, 3.0, 3),
        np.array([0.05, -0.03, 0.02]) * active, rng.normal(0, 0.3, 3) * active, rng.normal(0, 2.0, 3) * active,
    )


def effort_sequence(n, seed=1):
    """Piecewise-constant efforts that change every period (N m, N): exercises the ZOH jumps."""
    rng = np.random.default_rng(seed)
    return rng.normal(0, [0.5, 0.5, 0.5, 3.0, 3.0, 3.0], (n, 6))


def test_cache_is_outside_the_source_tree():
    """The JIT cache lives in the virtual environment or a user cache folder, never next to
    the sources (numba's default is __pycache__ beside the module)."""
    import sys

    root = Path(__file__).resolve().parents[2]
    folder = cache.cache_dir().resolve()
    pkg = Path(cache.__file__).resolve().parent
    assert pkg not in folder.parents and folder != pkg
    assert root not in folder.parents or Path(sys.prefix).resolve() in folder.parents


_CACHED_START = """
import numpy as np
from numba.core import event
compiled = []
class _Listener(event.Listener):
    def on_start(self, ev):
        compiled.append(str(ev.data["dispatcher"].py_func.__qualname__))
    def on_end(self, ev):
        pass
event.register("numba:compile", _Listener())
import pkm_sim
from pkm_sim.compiled import step
sim = pkm_sim.Simulator("3prrr", dt=1e-3)
sim.reset((0.0, 0.0, 0.0), (0.10, -0.05, 0.02))
s = sim.step(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
hits = {k: sum(getattr(step, k).stats.cache_hits.values()) for k in ("step_kernel", "step_out_kernel", "load_kernel")}
print(repr((compiled, hits, s.t)))
"""


def test_a_second_start_loads_the_kernels_from_the_disk_cache_without_compiling():
    """A fresh process (the user's start) after one that may have compiled: numba compiles
    nothing (no ``numba:compile`` event) and the stepper's kernels are cache hits."""
    import ast
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[2])] + sys.path))
    runs = [subprocess.run([sys.executable, "-c", _CACHED_START], capture_output=True, text=True, env=env,
                           timeout=900) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr[-2000:]
    compiled, hits, t = ast.literal_eval(runs[1].stdout.strip().splitlines()[-1])
    assert compiled == [], f"the second start compiled {compiled}"
    assert hits == {"step_kernel": 1, "step_out_kernel": 1, "load_kernel": 1} and t == pytest.approx(1e-3)


def test_terms_and_accelerations_against_cases_json():
    """M, b, G, g of the independent implementation; forward dynamics under the case's
    inverse-dynamics efforts (with and without the wrench) returns the case's qdd."""
    robot = pkm_sim.load_robot("3prrr")
    for case in reference_cases():
        q, qd, qdd = (np.array(case[k]) for k in ("q", "qd", "qdd"))
        t = model.model_terms(robot, q, qd)
        for k in ("M", "b", "G", "g"):
            np.testing.assert_allclose(t[k], np.array(case[k]), rtol=0, atol=1e-12)
        for effort, wrench in ((case["effort"], (0.0, 0.0, 0.0)), (case["effort_with_wrench"], case["wrench"])):
            for dense in (False, True):
                a, _ = model.accelerations(robot, q, qd, effort, wrench, dense=dense)
                np.testing.assert_allclose(a, qdd, rtol=0, atol=1e-11 * np.abs(qdd).max())


# -- every compiled twin (pkm_sim.compiled) beside the readable function it mirrors
def _pid_pair(robot, k, q, qd, rng):
    """pid_update (run_batch's PID) against pkm_control.pid.VectorPid over 40 periods that
    saturate now and then, for both anti-windup modes of the batch."""
    from pkm_control.pid import PidGains, VectorPid

    got, ref = [], []
    for aw_name, aw in (("none", 0), ("conditional_integration", 2)):
        p, i, d = rng.uniform(0.5, 50.0, (3, 6))
        gains = PidGains.uniform(6, antiwindup_strategy=aw_name)
        gains.p, gains.i, gains.d = p.copy(), i.copy(), d.copy()
        pid, dt, i_term = VectorPid(gains, 2e-4), 2e-4, np.zeros(6)
        for _ in range(40):
            e, ed = rng.normal(0, 0.3, 6), rng.normal(0, 3.0, 6)
            lo, hi = -rng.uniform(1.0, 10.0, 6), rng.uniform(1.0, 10.0, 6)
            ref.append(np.concatenate([pid.compute(e, ed, u_min=lo, u_max=hi), pid.i_term]))
            out = [closed_loop.pid_update(p[j], i[j], d[j], e[j], ed[j], lo[j], hi[j], aw, dt, i_term[j]) for j in range(6)]
            i_term = np.array([o[1] for o in out])
            got.append(np.concatenate([[o[0] for o in out], i_term]))
    return np.array(got), np.array(ref)


def _pid_clamps_pair(robot, k, q, qd, rng):
    """pid_update with integral and command clamps, back-calculation and a deadband (the study loop's
    PID) against VectorPid, channel strategies mixed, over 60 periods that saturate now and then."""
    from pkm_control.pid import ANTIWINDUP_STRATEGIES, PidGains, VectorPid

    p, i, d = rng.uniform(0.5, 50.0, (3, 6))
    gains = PidGains.uniform(6)
    gains.p, gains.i, gains.d = p.copy(), i.copy(), d.copy()
    gains.i_clamp_min, gains.i_clamp_max = -rng.uniform(0.01, 0.2, 6), rng.uniform(0.01, 0.2, 6)
    gains.u_clamp_min, gains.u_clamp_max = -rng.uniform(2.0, 8.0, 6), rng.uniform(2.0, 8.0, 6)
    gains.error_deadband = np.array([0.0, 0.05, 0.0, 0.1, 0.0, 0.02])
    gains.tracking_time_constant = np.array([0.0, 0.5, 0.0, 0.2, 0.0, 0.0])
    gains.antiwindup_strategy = ("back_calculation", "back_calculation", "conditional_integration", "none",
                                 "conditional_integration", "back_calculation")
    dt = 2e-4
    pid = VectorPid(gains, dt)
    codes = [ANTIWINDUP_STRATEGIES.index(a) for a in gains.antiwindup_strategy]
    tt = pid.tracking_inverse
    i_term = np.zeros(6)
    got, ref = [], []
    for _ in range(60):
        e, ed = rng.normal(0, 0.3, 6), rng.normal(0, 3.0, 6)
        lo, hi = -rng.uniform(1.0, 10.0, 6), rng.uniform(1.0, 10.0, 6)
        u_ref = pid.compute(e, ed, u_min=lo, u_max=hi)
        ref.append(np.concatenate([u_ref, pid.i_term, pid.saturated]))
        out = [closed_loop.pid_update(p[j], i[j], d[j], e[j], ed[j], max(gains.u_clamp_min[j], lo[j]),
                               min(gains.u_clamp_max[j], hi[j]), codes[j], dt, i_term[j], gains.i_clamp_min[j],
                               gains.i_clamp_max[j], tt[j], gains.error_deadband[j]) for j in range(6)]
        i_term = np.array([o[1] for o in out])
        got.append(np.concatenate([[o[0] for o in out], i_term, [o[2] for o in out]]))
    return np.array(got), np.array(ref, dtype=float)


def _inverse_dynamics_pair(robot, k, q, qd, rng):
    """inverse_dynamics_kernel (the study loop's feed-forward and its inverse dynamics along the plan)
    against the readable eq. 20 at a consistent moving state, the locked sliders' reactions included."""
    _, _, qdd = moving_state(robot, int(rng.integers(100)))
    qq, qqd, qqdd = dy.complete_state(robot, q[9:12], qd[9:12], qdd[9:12], q[ZETA_IDX], qd[ZETA_IDX], qdd[ZETA_IDX])
    effort = np.zeros(6)
    assert inverse_dynamics.inverse_dynamics_kernel(layout.pack_params(robot), qq, qqd, qqdd, effort) == 0
    return effort, dy.inverse_dynamics_full(k, qq, qqd, qqdd).effort


def _type1_pair(robot, k, q, qd, rng):
    """_finish's type-I indicator of a loaded state = kinematics.type1_indicator (the rank of B)."""
    v = stepper.state_views(stepper.CompiledStepper(robot).reset(q, qd), int(robot.locked.sum()))
    return [v["type1_indicator"]], [pkm_sim.kinematics.type1_indicator(robot, q[[1, 4, 7]], q[[2, 5, 8]])]


def _kkt_pair(robot, k, q, qd, rng):
    effort, wrench = rng.normal(0, [1, 1, 1, 5, 5, 5]), rng.normal(0, [1, 1, 0.2])
    a, lam = model.accelerations(robot, q, qd, effort, wrench)
    a_ref, lam_ref = itg.kkt_accelerations(k, q, qd, dy.generalized_force(k, effort, wrench))
    return np.concatenate([a, lam]), np.concatenate([a_ref, lam_ref])


def _state_outputs_pair(robot, k, q, qd, rng):
    """_finish and _set_tau through a state load: det(A) normalised, max |g|, the force in q order."""
    effort, wrench = rng.normal(0, [1, 1, 1, 5, 5, 5]) * np.r_[1, 1, 1, ~robot.locked], rng.normal(0, [1, 1, 0.2])
    v = stepper.state_views(stepper.CompiledStepper(robot).reset(q, qd, 0.0, effort, wrench), int(robot.locked.sum()))
    A, _ = pkm_sim.kinematics.jacobian_matrices(robot, q[9:], q[[1, 4, 7]], q[[2, 5, 8]], q[ZETA_IDX],
                                                check_stroke=False)
    got = np.r_[v["det_A_normalized"], v["constraint_residual"], v["f_last"]]
    ref = np.r_[pkm_sim.kinematics.det_A_normalized(A, robot), np.abs(dy.extended_constraints(k, q)).max(),
                dy.generalized_force(k, effort, wrench)]
    return got, ref


def _constraints_pair(robot, k, q, qd, rng):
    dq = rng.normal(0, 1e-3, 12)  # off the constraint manifold: g != 0
    return model.constraints(robot, q + dq), dy.constraints(k, q + dq)


def _wrap_pair(robot, k, q, qd, rng):
    x = np.r_[rng.uniform(-20.0, 20.0, 50), math.pi, -math.pi, 3 * math.pi]
    return np.array([numerics.wrap_angle(a) for a in x]), pkm_sim.kinematics.wrap_angle(x)


TWINS = {  # compiled twin in pkm_sim.compiled -> (its outputs, the readable function's) at a consistent state
    "dense_terms M = dynamics.mass_matrix": lambda r, k, q, qd, g: (model.mass_matrix(r, q), dy.mass_matrix(k, q)),
    "dense_terms b = dynamics.bias_forces": lambda r, k, q, qd, g: (model.bias_forces(r, q, qd), dy.bias_forces(k, q, qd)),
    "dense_terms g = dynamics.constraints": _constraints_pair,
    "dense_terms G = dynamics.constraint_jacobian": lambda r, k, q, qd, g: (model.constraint_jacobian(r, q),
                                                                           dy.constraint_jacobian(k, q)),
    "dense_terms Gdot qd = dynamics.constraint_bias": lambda r, k, q, qd, g: (model.constraint_bias(r, q, qd),
                                                                             dy.constraint_bias(k, q, qd)),
    "_accel_kernel = integrators.kkt_accelerations": _kkt_pair,
    "_finish, _set_tau = kinematics.det_A_normalized, dynamics.generalized_force": _state_outputs_pair,
    "wrap_angle = kinematics.wrap_angle": _wrap_pair,
    "pid_update = pkm_control.pid.VectorPid.compute": _pid_pair,
    "pid_update with clamps = VectorPid.compute": _pid_clamps_pair,
    "inverse_dynamics_kernel = dynamics.inverse_dynamics_full": _inverse_dynamics_pair,
    "_finish type-I = kinematics.type1_indicator": _type1_pair,
}


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("twin", list(TWINS))
def test_compiled_twins_equal_the_readable_functions(twin, name):
    """Each compiled twin and the readable function it mirrors give the same outputs (to
    round-off, 1e-12 relative) on random consistent states of every robot."""
    robot = pkm_sim.load_robot(name)
    k = dy.model_constants(robot)
    for seed in range(4):
        q, qd, _ = moving_state(robot, seed)
        got, ref = TWINS[twin](robot, k, q, qd, np.random.default_rng(seed))
        got, ref = np.asarray(got, float), np.asarray(ref, float)
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * (1.0 + np.abs(ref).max()))


@pytest.mark.parametrize("name", ROBOTS)
def test_accelerations_against_reference_and_equations(name):
    """Structured (chains eliminated onto the platform) and dense Schur solves agree with the
    reference KKT solve, and satisfy eq. 17 and G qdd = -Gdot qd (locks included)."""
    robot = pkm_sim.load_robot(name)
    k = dy.model_constants(robot)
    rng = np.random.default_rng(3)
    for seed in range(5):
        q, qd, _ = moving_state(robot, seed)
        effort = rng.normal(0, [1, 1, 1, 5, 5, 5])
        wrench = rng.normal(0, [1, 1, 0.2])
        f = dy.generalized_force(k, effort, wrench)
        a_ref, lam_ref = itg.kkt_accelerations(k, q, qd, f)
        scale_a, scale_l = 1.0 + np.abs(a_ref).max(), 1.0 + np.abs(lam_ref).max()
        for dense in (False, True):
            a, lam = model.accelerations(robot, q, qd, effort, wrench, dense=dense)
            assert lam.shape == lam_ref.shape == (6 + int(robot.locked.sum()),)
            np.testing.assert_allclose(a, a_ref, rtol=0, atol=1e-12 * scale_a)
            np.testing.assert_allclose(lam, lam_ref, rtol=0, atol=1e-12 * scale_l)
            # the equations themselves, with the reference matrices
            Ge = dy.extended_constraint_jacobian(k, q)
            res = dy.mass_matrix(k, q) @ a + dy.bias_forces(k, q, qd) + Ge.T @ lam - f
            assert np.abs(res).max() <= 1e-12 * scale_l
            assert np.abs(Ge @ a + dy.extended_constraint_bias(k, q, qd)).max() <= 1e-12 * scale_a


def test_inverse_dynamics_round_trip():
    """The compiled forward dynamics under eq. 20 efforts returns the planned accelerations."""
    for name in ROBOTS:
        robot = pkm_sim.load_robot(name)
        q, qd, qdd = moving_state(robot, 7)
        effort = dy.inverse_dynamics(robot, q, qd, qdd, (0.2, -0.1, 0.05))
        a, _ = model.accelerations(robot, q, qd, effort, (0.2, -0.1, 0.05))
        np.testing.assert_allclose(a, qdd, rtol=0, atol=1e-10 * (1 + np.abs(qdd).max()))


def _run_both(name, integrator, substeps, n=25, dense_tol=None, **options):
    robot = pkm_sim.load_robot(name)
    k = dy.model_constants(robot)
    q, qd, _ = moving_state(robot, 11)
    dt = 1e-3
    h = dt / substeps
    ref = itg.make_integrator(integrator, k, **options)
    y = ref.initial_state(q, qd, dy.generalized_force(k, np.zeros(6)), h)
    st = stepper.CompiledStepper(robot, integrator, dt, substeps, **options,
                          **({} if dense_tol is None else {"dense_tol": dense_tol}))
    block = st.reset(q, qd)
    np.testing.assert_allclose(block[layout.ST_QDD:layout.ST_QDD + 12], y.qdd, rtol=0, atol=1e-12 * (1 + np.abs(y.qdd).max()))
    worst = dict(q=0.0, qd=0.0, lam=0.0)
    iteration_mismatches = 0
    for e in effort_sequence(n):
        f = dy.generalized_force(k, e)
        iters = 0
        for j in range(substeps):
            y = ref.step(j * h, h, y, lambda _t, f=f: f, held=(j == 0))
            iters += y.newton_iterations
        block = st.step(e)
        v = stepper.state_views(block, st.n_locked)
        worst["q"] = max(worst["q"], np.abs(v["q"] - y.q).max())
        worst["qd"] = max(worst["qd"], np.abs(v["qd"] - y.qd).max() / (1 + np.abs(y.qd).max()))
        worst["lam"] = max(worst["lam"], np.abs(v["lam"] - y.lam).max() / (1 + np.abs(y.lam).max()))
        if integrator != "kkt_rk4":  # the same Newton iterations, but where a residual lands on the tolerance
            assert abs(v["newton_iterations"] - iters) <= 1
            iteration_mismatches += v["newton_iterations"] != iters
        np.testing.assert_array_equal(v["effort"][3:][robot.locked], 0.0)
        assert v["constraint_residual"] <= 1e-13
        assert abs(v["constraint_residual"] - np.abs(dy.extended_constraints(k, v["q"])).max()) <= 1e-15
    assert iteration_mismatches <= 1  # (their rounding differs: one of the two may take one more)
    return worst


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("substeps", [1, 3])
def test_kkt_rk4_trajectory_matches_reference(name, substeps):
    worst = _run_both(name, "kkt_rk4", substeps)
    assert worst["q"] <= 1e-13 and worst["qd"] <= 1e-12 and worst["lam"] <= 1e-11, worst


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("integrator,options", [("bdf2", {}), ("bdf1", {}), ("bdf2", {"history_shift": False})])
def test_bdf_trajectory_matches_reference(name, integrator, options):
    """Same fixed point as the reference's dogleg Newton (to its tolerances), same number of
    Newton iterations, the BDF2 start-up and zero-order-hold history shift included."""
    worst = _run_both(name, integrator, 2, **options)
    assert worst["q"] <= 1e-11 and worst["qd"] <= 1e-7 and worst["lam"] <= 1e-6, worst


@pytest.mark.parametrize("integrator", layout.COMPILED_INTEGRATORS)
def test_dense_fallback_path_matches_reference(integrator):
    """The dense 6x6 Schur solve (forced everywhere) gives the same trajectories."""
    worst = _run_both("2prrr_rrr", integrator, 2, n=10, dense_tol=1e300)
    assert worst["q"] <= 1e-11 and worst["qd"] <= 1e-7, worst


@pytest.mark.parametrize("integrator", layout.COMPILED_INTEGRATORS)
def test_state_metrics_are_the_reference_ones(integrator):
    robot = pkm_sim.load_robot("2prrr_rrr")
    k = dy.model_constants(robot)
    q, qd, _ = moving_state(robot, 5)
    st = stepper.CompiledStepper(robot, integrator, 1e-3, 2)
    st.reset(q, qd)
    v = stepper.state_views(st.step(np.array([0.1, -0.2, 0.3, 2.0, -1.0, 5.0]), np.array([0.1, 0.2, 0.05])), st.n_locked)
    A, _ = pkm_sim.kinematics.jacobian_matrices(robot, v["q"][9:], v["q"][[1, 4, 7]], v["q"][[2, 5, 8]],
                                                v["q"][ZETA_IDX], check_stroke=False)
    assert v["det_A_normalized"] == pytest.approx(pkm_sim.kinematics.det_A_normalized(A, robot), abs=1e-13)
    Ge = dy.extended_constraint_jacobian(k, v["q"])
    assert v["velocity_residual"] == pytest.approx(np.abs(Ge @ v["qd"]).max(), abs=1e-15)
    assert v["t"] == pytest.approx(1e-3, abs=1e-18)
    np.testing.assert_array_equal(v["wrench"], [0.1, 0.2, 0.05])
    np.testing.assert_array_equal(v["effort"], [0.1, -0.2, 0.3, 2.0, -1.0, 0.0])  # chain 3 locked
    np.testing.assert_allclose(v["f_last"], dy.generalized_force(k, v["effort"], v["wrench"]), atol=0)


def test_load_restores_a_state_exactly():
    robot = pkm_sim.load_robot("3prrr")
    q, qd, _ = moving_state(robot, 2)
    a = stepper.CompiledStepper(robot, "bdf2", 1e-3, 2)
    a.reset(q, qd)
    for e in effort_sequence(3):
        a.step(e)
    v = stepper.state_views(a.state_block(), 0)
    b = stepper.CompiledStepper(robot, "bdf2", 1e-3, 2)
    b.load(v["t"], v["q"], v["qd"], v["qdd"], v["lam"], v["memory"], v["f_last"])
    e = effort_sequence(4)[3]
    np.testing.assert_array_equal(a.step(e), b.step(e))


def test_kinetic_energy_is_conserved_in_free_motion():
    """Zero effort, no wrench: T = 1/2 qd^T M qd is an invariant (truth of the physics)."""
    robot = pkm_sim.load_robot("3prrr")
    k = dy.model_constants(robot)
    q, qd, _ = moving_state(robot, 4)
    st = stepper.CompiledStepper(robot, "kkt_rk4", 1e-3, 2)
    st.reset(q, qd)
    T0 = dy.kinetic_energy(k, q, qd)
    zero = np.zeros(6)
    for _ in range(300):
        v = stepper.state_views(st.step(zero), 0)
    assert abs(dy.kinetic_energy(k, v["q"], v["qd"]) / T0 - 1.0) <= 1e-6
    assert v["constraint_residual"] <= 1e-13 and v["velocity_residual"] <= 1e-12


def test_bad_input_and_failures_keep_the_state():
    robot = pkm_sim.load_robot("3prrr")
    q, qd, _ = moving_state(robot, 1)
    st = stepper.CompiledStepper(robot, "bdf2", 1e-3, 1, max_iterations=2)
    before = st.reset(q, qd)
    with pytest.raises(ValueError, match="effort"):
        st.step(np.array([0.0, math.nan, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        st.step(np.zeros(5))
    with pytest.raises(pkm_sim.ConvergenceError, match="bdf2"):
        st.step(np.full(6, 1e7))  # far beyond what 2 Newton iterations can absorb
    np.testing.assert_array_equal(st.state_block(), before)
    with pytest.raises(ValueError, match="integrator"):
        stepper.CompiledStepper(robot, "rk45")
    with pytest.raises(ValueError, match="substeps"):
        stepper.CompiledStepper(robot, "kkt_rk4", 1e-3, 0)


def test_batch_matches_the_python_controller_loop():
    """run_batch (compiled PID + step, threads) equals pkm_control.Controller + CompiledStepper."""
    from pkm_control.controller import Controller

    robot = pkm_sim.load_robot("prrr_2rrr")
    q0, qd0, _ = moving_state(robot, 9)
    n_k, dt = 60, 2e-4
    rng = np.random.default_rng(0)
    sp = q0[ACTUATOR_IDX] + np.cumsum(rng.normal(0, 1e-4, (n_k, 6)), axis=0)
    sp[:, 3:][:, robot.locked] = 0.0
    sv = rng.normal(0, 0.05, (n_k, 6))
    wrench = np.tile([0.0, 0.0, 0.2], (n_k, 1))
    base = np.array([[113.4, 46.7, 12.3]] * 3 + [[3360.0, 8774.0, 218.0]] * 3)
    scales = [1.0, 0.5, 2.0]
    gains = np.stack([base * s for s in scales])
    res = closed_loop.run_batch(robot, q0, qd0, sp, sv, gains, wrench=wrench, dt=dt, threads=2, record_every=20)
    assert res.status.tolist() == [0, 0, 0] and res.steps.tolist() == [n_k] * 3
    assert res.poses.shape == (3, n_k // 20 + 1, 3) and res.simulations_per_second > 0
    for j, s in enumerate(scales):
        c = Controller(robot)
        c.set_parameters({f"{a}.{g}": base[0 if a == "rotary" else 3][m] * s
                          for a in ("rotary", "linear") for m, g in enumerate("pid")})
        st = stepper.CompiledStepper(robot, "kkt_rk4", dt, 1)
        b = st.reset(q0, qd0)
        for kk in range(n_k):
            qq, vv = b[layout.ST_Q:layout.ST_Q + 12], b[layout.ST_QD:layout.ST_QD + 12]
            b = st.step(c.step(sp[kk], sv[kk], qq[ACTUATOR_IDX], vv[ACTUATOR_IDX]), wrench[kk])
        np.testing.assert_allclose(res.final_q[j], b[layout.ST_Q:layout.ST_Q + 12], rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.poses[j, -1], b[layout.ST_Q + 9:layout.ST_Q + 12], rtol=0, atol=1e-12)


@pytest.mark.parametrize("integrator,measure", [("kkt_rk4", "det"), ("bdf2", "sigma")])
def test_simstate_hook_matches_the_numpy_simulator(integrator, measure):
    """CompiledStepper.reset_state/step_state/load_state (the Simulator hook) give SimStates with
    the reference Simulator's values; they are immutable with read-only arrays."""
    import dataclasses
    import inspect

    robot = pkm_sim.load_robot("prrr_2rrr")
    kw = {"backend": "numpy"} if "backend" in inspect.signature(pkm_sim.Simulator.__init__).parameters else {}
    sim = pkm_sim.Simulator(robot, dt=1e-3, integrator=integrator, substeps=2, margin_measure=measure, **kw)
    pose, zeta = (0.05, 0.02, 0.3), (0.05, 0.0, 0.0)
    ref = [sim.reset(pose, zeta)]
    q0, qd0 = ref[0].q, ref[0].qd
    st = stepper.CompiledStepper(robot, integrator, 1e-3, 2, margin_measure=measure)
    got = [st.reset_state(q0, qd0)]
    efforts = effort_sequence(6)
    for e in efforts:
        ref.append(sim.step(e, (0.0, 0.0, 0.1)))
        got.append(st.step_state(e, np.array([0.0, 0.0, 0.1])))
    for a, b in zip(got, ref):
        assert isinstance(a, pkm_sim.SimState)
        assert a.t == pytest.approx(b.t, abs=1e-15)
        for name in ("q", "qd", "pose", "actuator_position", "actuator_velocity"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-11)
        np.testing.assert_allclose(a.lam, b.lam, rtol=0, atol=1e-6 * (1 + np.abs(b.lam).max()))
        for name in ("effort", "wrench", "f_last"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=0)
        assert a.det_A_normalized == pytest.approx(b.det_A_normalized, abs=1e-10)
        assert a.type2_margin == pytest.approx(b.type2_margin, abs=1e-10)
        assert a.newton_iterations == b.newton_iterations
        assert a.constraint_residual <= 1e-13 and b.constraint_residual <= 1e-13
        assert a.velocity_residual == pytest.approx(b.velocity_residual, abs=1e-9)
        assert len(a.memory) == len(b.memory)
        assert not a.q.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        got[-1].q = np.zeros(12)
    import pickle

    plain = pickle.loads(pickle.dumps(got[-1]))
    assert type(plain) is pkm_sim.SimState and plain.t == got[-1].t
    np.testing.assert_array_equal(plain.q, got[-1].q)
    # restoring a reference SimState continues exactly as the reference does
    st.load_state(ref[3])
    sim.set_state(ref[3])
    a, b = st.step_state(efforts[0]), sim.step(efforts[0])
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)


def test_states_survive_the_state_pool_rollover():
    """step_state hands out read-only rows of a pool; a full pool is replaced, never reused."""
    robot = pkm_sim.load_robot("3prrr")
    q, qd, _ = moving_state(robot, 3)
    st = stepper.CompiledStepper(robot)
    st.reset(q, qd)
    e = np.array([0.05, -0.05, 0.02, 0.5, -0.5, 0.2])
    states = [st.step_state(e) for _ in range(stepper._POOL_ROWS + 10)]
    first = states[0].q.copy()
    more = [st.step_state(e) for _ in range(stepper._POOL_ROWS)]
    np.testing.assert_array_equal(states[0].q, first)
    assert all(b.t > a.t for a, b in zip(states + more, (states + more)[1:]))


def test_a_cache_compiled_from_other_sources_is_dropped(monkeypatch, tmp_path):
    """numba checks a cached kernel only against the time stamp of its own file, but kernels inline
    kernels of the other modules of pkm_sim.compiled and the offsets of its layout: the cache compares the
    fingerprint of all of them with the one the cache was written with, and drops the package's
    cache files when it differs."""
    import numba

    folder = tmp_path / "pkm_sim_cache"
    monkeypatch.setattr(cache, "package_cache_dir", lambda: folder)
    dropped: list[str] = []
    monkeypatch.setattr(numba.core.dispatcher.Dispatcher, "recompile", lambda d: dropped.append(d.py_func.__name__))
    cache.drop_stale_cache()  # no stamp yet: a cache of unknown sources
    assert (folder / "backend.fingerprint").read_text() == cache.backend_fingerprint()
    dropped.clear()
    (folder / "study_loop.plan_setpoints-86.py311.nbi").write_bytes(b"x")
    cache.drop_stale_cache()
    assert dropped == [] and (folder / "study_loop.plan_setpoints-86.py311.nbi").exists()
    monkeypatch.setattr(cache, "LAYOUT_FINGERPRINT", cache.LAYOUT_FINGERPRINT + 1)  # as after an edit of the offsets
    cache.drop_stale_cache()
    assert not (folder / "study_loop.plan_setpoints-86.py311.nbi").exists()
    assert {"step_kernel", "step_out_kernel", "load_kernel", "batch_kernel", "factor_mass_kkt"} <= set(dropped)


def test_the_backend_fingerprint_covers_every_compiled_module(monkeypatch):
    """An edit of any module of pkm_sim.compiled, here the path kernel that the planner's and the study's loops
    inline, changes the fingerprint."""
    from pathlib import Path

    before = cache.backend_fingerprint()
    read = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda p: read(p) + (b"#" if p.name == "chains.py" else b""))
    assert cache.backend_fingerprint() != before
