"""Offline-optimised slider profiles: boundary conditions by finite differences, stroke, margins
checked with independent per-pose kinematics calls, caching, determinism, errors."""
import math

import numpy as np
import pytest

from pkm_planner import redundancy as R
from pkm_planner import optimized as O
from pkm_planner.optimized.basis import path_moves
from pkm_planner.optimized.samples import ProfileSamples
from pkm_planner.trajectory import PosePath, paper_path
from pkm_sim import kinematics as K
from pkm_sim.errors import ConfigError, UnreachablePoseError
from pkm_sim.robot import load_robot

FIXED = (0.10, -0.05, 0.02)  # docs/model.md baseline, m


@pytest.fixture(scope="module")
def path():
    return paper_path()


@pytest.fixture(scope="module")
def opt3(path):
    return R.make_strategy("optimized", "3prrr", path, cache_dir="")


def _margins(robot, path, zeta_of_t, ts):
    """Type-II margin and leg reach measure by per-pose IK + eq. 7 (None where IK fails)."""
    out, t1 = [], []
    for t in ts:
        X = path.evaluate(float(t))[0]
        z = zeta_of_t(float(t))
        th, be = K.inverse_kinematics(robot, X, z)
        A, _ = K.jacobian_matrices(robot, X, th, be, z)
        out.append(K.type2_margin(A, robot))
        t1.append(K.leg_reach_indicator(th, be))
    return np.array(out), np.array(t1)


def test_rest_to_rest_and_stroke_by_finite_differences(opt3, path):
    robot = opt3.robot
    s = opt3
    h = 1e-4
    z = lambda t: s.sample(t)[0]  # noqa: E731
    for t0 in (path.start_time, path.motion_end_time):
        v_fd = (z(t0 + h) - z(t0 - h)) / (2 * h)
        a_fd = (z(t0 + h) - 2 * z(t0) + z(t0 - h)) / h**2
        assert np.max(np.abs(v_fd)) < 1e-4, (t0, v_fd)  # m/s; a jerk J gives J h^2 / 12
        assert np.max(np.abs(a_fd)) < 0.2, (t0, a_fd)  # m/s^2; J h / 6, against peaks of several m/s^2
        _, zd, zdd = s.sample(t0)
        assert np.all(zd == 0.0) and np.all(zdd == 0.0)
    # the analytic rates match finite differences of the positions inside the move
    for t in np.linspace(0.01, 0.29, 15):
        _, zd, zdd = s.sample(t)
        np.testing.assert_allclose((z(t + h) - z(t - h)) / (2 * h), zd, atol=1e-5)
        np.testing.assert_allclose((z(t + h) - 2 * z(t) + z(t - h)) / h**2, zdd, atol=2e-3)
    # held before and after the move
    np.testing.assert_array_equal(z(-0.5), z(0.0))
    np.testing.assert_array_equal(z(0.3), z(0.7))
    np.testing.assert_array_equal(z(0.7), z(1.2))
    # the stroke on a 0.1 ms grid, and the carriage acceleration bound (finite differences)
    ts = np.arange(0.0, 0.3 + 1e-12, 1e-4)
    Z = opt3.profile.sample(ts)[0]
    assert np.all(np.abs(Z) <= robot.stroke / 2)
    acc = np.diff(Z, 2, axis=0) / 1e-8
    assert np.max(np.abs(acc)) <= opt3.options.max_acceleration * 1.001
    assert np.max(np.abs(acc)) > 0.5  # the sliders do move (not a disguised constant)


def test_min_margin_beats_fixed_and_zero_zeta(opt3, path):
    robot = opt3.robot
    ts = np.arange(0.0, 0.3 + 1e-12, 2e-3)
    m_opt, t1_opt = _margins(robot, path, lambda t: opt3.sample(t)[0], ts)
    m_fix, _ = _margins(robot, path, lambda t: np.array(FIXED), ts)
    m_zero, _ = _margins(robot, path, lambda t: np.zeros(3), ts)
    assert m_zero.min() < 0.01  # the 3RRR's singularity crossing
    assert m_fix.min() == pytest.approx(1.06, abs=0.01)  # docs/model.md
    assert m_opt.min() >= m_fix.min() and m_opt.min() >= m_zero.min()
    assert m_opt.min() > 1.3  # measurably better, not a tie
    assert t1_opt.min() >= 0.99 * opt3.options.leg_reach_threshold  # away from type I
    assert opt3.result.feasible and opt3.result.min_margin == pytest.approx(m_opt.min(), abs=0.01)
    assert opt3.result.min_margin >= opt3.result.best_constant_margin


def test_margin_gradients_match_finite_differences(path):
    robot = load_robot("3prrr")
    moves = path_moves(path)
    smp = ProfileSamples(robot, path, robot.default_branches, moves, 0.03)
    rng = np.random.default_rng(1)
    Z = rng.uniform(-0.1, 0.1, size=(smp.X.shape[0], 3))
    m, dm, s2, ds2, ok = smp.evaluate(Z)
    assert 8 <= ok.sum() < ok.size  # mostly reachable, one sample not
    # an unreachable sample is "strongly infeasible": margin -1, a negative sin^2 for the failing chain
    assert np.all(m[~ok] == -1.0) and np.all(dm[~ok] == 0.0) and np.all(s2[~ok].min(axis=1) < 0.0)
    h = 1e-7
    for i in range(3):
        Zp, Zm = Z.copy(), Z.copy()
        Zp[:, i] += h
        Zm[:, i] -= h
        mp, _, s2p, _, _ = smp.evaluate(Zp, gradient=False)
        mm, _, s2m, _, _ = smp.evaluate(Zm, gradient=False)
        np.testing.assert_allclose(dm[ok, i], ((mp - mm) / (2 * h))[ok], rtol=1e-5, atol=1e-6)
        # sin^2 is smooth through the reach limit: its derivative holds everywhere
        np.testing.assert_allclose(ds2[:, i], (s2p[:, i] - s2m[:, i]) / (2 * h), rtol=1e-5, atol=1e-6)
    # sin^2 is |sin(beta - theta)|^2 of the IK
    ev = K.evaluate_grid(robot, smp.X, Z)
    np.testing.assert_allclose(np.sqrt(s2[ok].min(axis=1)), ev.leg_reach[ok], atol=1e-12)


def test_locked_chains_stay_zero_and_configurations(path):
    s1 = R.make_strategy("optimized", "prrr_2rrr", path, cache_dir="")
    s2 = R.make_strategy("optimized", "2prrr_rrr", path, cache_dir="")
    ts = np.linspace(-0.1, 1.2, 200)
    Z1 = s1.profile.sample(ts)[0]
    Z2 = s2.profile.sample(ts)[0]
    assert np.all(Z1[:, 1:] == 0.0) and np.all(Z2[:, 2] == 0.0)
    for s in (s1, s2):
        robot = s.robot
        m, _ = _margins(robot, path, lambda t, s=s: s.sample(t)[0], np.arange(0.0, 0.301, 5e-3))
        m0, _ = _margins(robot, path, lambda t: np.zeros(3), np.arange(0.0, 0.301, 5e-3))
        mf, _ = _margins(robot, path, lambda t, robot=robot: np.where(robot.prismatic_active, FIXED, 0.0),
                         np.arange(0.0, 0.301, 5e-3))
        assert m.min() >= mf.min() and m.min() > m0.min()


def test_not_applicable_to_the_3rrr(path):
    with pytest.raises(ConfigError, match="not applicable.*3rrr.*'none'"):
        R.make_strategy("optimized", "3rrr", path)
    with pytest.raises(ConfigError, match="not applicable"):
        O.optimize_zeta_profile("3rrr", path)


def test_cache_determinism_and_disk_roundtrip(path, tmp_path):
    O.clear_cache()
    a = O.optimize_zeta_profile("prrr_2rrr", path, cache_dir=tmp_path)
    assert a.from_cache == "" and len(list(tmp_path.glob("optimized_*.npz"))) == 1
    b = O.optimize_zeta_profile("prrr_2rrr", path, cache_dir=tmp_path)
    assert b.from_cache == "memory"
    O.clear_cache()
    c = O.optimize_zeta_profile("prrr_2rrr", path, cache_dir=tmp_path)
    assert c.from_cache == "disk"
    O.clear_cache()
    d = O.optimize_zeta_profile("prrr_2rrr", path, cache_dir=None)  # recomputed: bit for bit
    for r in (b, c, d):
        np.testing.assert_array_equal(r.profile.knots, a.profile.knots)
        np.testing.assert_array_equal(r.profile.bumps, a.profile.bumps)
        assert r.min_margin == a.min_margin
    # a different option is a different plan (a different key)
    e = O.optimize_zeta_profile("prrr_2rrr", path, options=O.OptimizerOptions(n_bumps=2), cache_dir=None)
    assert e.from_cache == "" and e.options.n_bumps == 2


def test_reset_with_another_start_replans_from_rest(path):
    s = R.make_strategy("optimized", "2prrr_rrr", path, cache_dir="")
    knots = s.profile.knots.copy()
    s.reset(0.0, zeta0=s.initial_zeta())  # the profile's own start: nothing changes
    np.testing.assert_array_equal(s.profile.knots, knots)
    z0 = np.array([0.0, 0.0, 0.0])
    s.reset(0.0, zeta0=z0)  # the robot parked mid-stroke: re-plan from there
    np.testing.assert_array_equal(s.initial_zeta(), z0)
    zd, zdd = s.sample(0.0)[1:]
    assert np.all(zd == 0.0) and np.all(zdd == 0.0)
    m, _ = _margins(s.robot, path, lambda t: s.sample(t)[0], np.arange(0.0, 0.301, 5e-3))
    assert m.min() > 1.0
    with pytest.raises(ConfigError, match="zeta0"):
        s.reset(0.1, zeta0=[0.05, 0.0, 0.0])
    with pytest.raises(ConfigError, match="zeta_d0"):
        s.reset(0.0, zeta_d0=[0.1, 0.0, 0.0])


def test_tighter_acceleration_bound_is_respected(path):
    s = R.make_strategy("optimized", "2prrr_rrr", path, max_acceleration=4.0, cache_dir="")
    ts = np.arange(0.0, 0.3 + 1e-12, 1e-4)
    Z = s.profile.sample(ts)[0]
    assert np.max(np.abs(np.diff(Z, 2, axis=0) / 1e-8)) <= 4.0 * 1.001
    assert s.result.feasible and s.result.peak_acceleration <= 4.004


def test_unreachable_path_is_a_clear_error():
    far = PosePath([(0.15, 0.0, 0.4), (0.6, 0.0, 0.4)], [0.3])
    with pytest.raises(UnreachablePoseError, match="unreachable"):
        O.optimize_zeta_profile("prrr_2rrr", far, cache_dir=None)


@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(max_acceleration=-1.0), "max_acceleration"),
        (dict(n_bumps=2.5), "n_bumps"),
        (dict(sample_dt=0.0), "sample_dt"),
        (dict(bogus=1), "bogus"),
        (dict(start_zeta=[0.3, 0.0, 0.0]), "start_zeta"),
        (dict(cache_dir=3), "cache_dir"),
    ],
)
def test_bad_parameters_name_themselves(path, kw, word):
    with pytest.raises(ConfigError, match=word):
        R.make_strategy("optimized", "3prrr", path, **kw)


def test_planner_core_accepts_the_strategy(path):
    from pkm_planner.setpoints import Planner

    p = Planner("2prrr_rrr", path, strategy="optimized", strategy_params={"cache_dir": ""})
    q, qd = p.initial_state()
    assert np.all(qd == 0.0)
    sp = p.setpoint(0.15)
    assert sp.valid and np.all(np.abs(sp.zeta) <= 0.2492 / 2)
    assert math.isfinite(float(np.sum(sp.acceleration)))


def test_deflected_margin_is_the_margin_where_the_wrench_pushes_the_platform():
    """kinematics.deflected_margin against its definition computed here: the static deflection of a
    spring-held mechanism solves K dTheta = J^T w with J = A^-1 B, so it is checked against the finite
    difference of the actuators' forward kinematics (a small wrench: dX = J dTheta to first order); the
    optimiser's compiled twin (pkm_sim.compiled.profile) equals the readable function; and the paper path's
    optimised profiles keep the default floor (0.1) with the default design wrench (Mz = 0.2 N m)."""
    from pkm_sim.compiled import profile as fast_profile
    from pkm_sim.compiled.layout import pack_params

    robot = load_robot("3prrr")
    X, z = np.array([0.03, -0.02, 0.4]), np.array([0.05, -0.03, 0.02])
    th, be = K.inverse_kinematics(robot, X, z)
    w, stiff = np.array([0.3, -0.2, 0.01]), (113.4, 3360.0)
    dX, dT = K.static_deflection(robot, X, th, be, stiff, w * 1e-4)
    # the actuators moved by dT: forward kinematics of the deflected actuators (from X) moves the pose by dX
    X2 = K.forward_kinematics(robot, th + dT[:3], z + dT[3:], X)
    np.testing.assert_allclose(X2 - X, dX, rtol=1e-3, atol=1e-12)
    # and dT = K^-1 J^T w: the virtual work of the wrench equals that of the actuator loads
    tau = np.r_[np.full(3, stiff[0]), np.full(3, stiff[1])] * dT
    J = K.jacobian(robot, X, th, be, z)
    np.testing.assert_allclose(tau, J.T @ (w * 1e-4), rtol=1e-10, atol=1e-15)
    # the compiled twin
    P = paper_path().sample(np.linspace(0.0, 0.3, 31))[0]
    Z = np.tile(z, (31, 1))
    m, dm = np.zeros((31, 2)), np.zeros((31, 2, 3))
    kinv = np.r_[np.full(3, 1 / stiff[0]), np.full(3, 1 / stiff[1])]
    fast_profile.profile_deflected(pack_params(robot), P, Z, np.ones(3), kinv, w, np.ones(3, bool), 1e-6, False, m, dm)
    ref = np.array([K.deflected_margin(robot, P[k], z, None, stiff, w) for k in range(31)])
    np.testing.assert_allclose(m.min(axis=1), ref, rtol=0, atol=1e-12)
    for name in ("3prrr", "2prrr_rrr", "prrr_2rrr"):
        res = R.make_strategy("optimized", name, paper_path(), cache_dir="").result
        assert res.feasible and res.min_deflected_margin >= 0.1, (name, res.min_deflected_margin)


def test_a_profile_that_misses_the_deflected_floor_is_reoptimised_robust_and_its_motion_keeps_the_margin():
    """Sample 5 of config/studies/random_moves.yaml, the 3PRRR with the study's optimiser options
    (docs/model.md, "A margin on paper and in motion"): the nominal optimum (design wrench 0) keeps a
    margin on paper, its deflected states cross type II and so does its motion in the study's compiled
    loop; the robust attempt starts from the most robust constant slider position, keeps the floor (0.1)
    on the dense grid, and its motion keeps a margin."""
    import warnings
    from pathlib import Path

    from pkm_tools.experiment.runs import make_planner
    from pkm_tools.sweep import runner
    from pkm_tools.sweep.study import load_study, nominal_robot

    st = load_study(Path(__file__).resolve().parents[2] / "config/studies/random_moves.yaml")
    combo = next(i for i, c in enumerate(st.combinations) if c["configuration"] == "3prrr" and c["planner"] == "optimized")
    p = st.run(5 * len(st.combinations) + combo)
    rows, results = {}, {}
    for label, extra in (("nominal", {"optimized.design_wrench": [0.0, 0.0, 0.0]}), ("robust", {})):
        st.planner_params.update(extra)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            rows[label] = runner.run_one(st, p)
            results[label] = make_planner(st.spec(p), nominal_robot("3prrr"), runner.planner_overrides(st, p))
        for k in extra:
            st.planner_params.pop(k)
    nominal, robust = results["nominal"].strategy.result, results["robust"].strategy.result
    ts = np.linspace(0.0, p.move_time, 101)
    X, Z = results["nominal"].path.sample(ts)[0], nominal.profile.sample(ts)[0]
    defl = min(K.deflected_margin(nominal_robot("3prrr"), x, z, None, robust.options.design_stiffness, p.wrench)
               for x, z in zip(X, Z))
    assert nominal.min_margin > 0.2 and defl < 0.0  # the plan keeps its margin, its deflected states do not
    assert rows["nominal"]["crossed_plan"] is False and rows["nominal"]["crossed_actual"] is True
    assert "robust_constant" in robust.history and robust.feasible and robust.min_deflected_margin >= 0.099
    assert rows["robust"]["crossed_actual"] is False and rows["robust"]["min_type2_margin"] > 0.1
