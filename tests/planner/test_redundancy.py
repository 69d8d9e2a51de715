"""Redundancy strategies: the phi evaluator against the kinematics module and tests/data/reference_cases.json,
analytic gradients against finite differences, the gradient flow of eq. 22 on the paper path."""
import math

import numpy as np
import pytest

from pkm_planner import paper_path
from pkm_planner.gradient_flow import GradientFlow, hermite_quintic
from pkm_planner.phi import PhiParams, ScalarPhi, evaluate_chains, phi_terms
from pkm_planner.redundancy import STRATEGIES, FixedZeta, RedundancyStrategy, make_strategy, register_strategy, strategy_names
from pkm_planner.trajectory import PosePath
from pkm_sim import kinematics as K
from pkm_sim import load_robot
from pkm_sim.errors import ConfigError
from reference_cases import reference_cases

R3P = load_robot("3prrr")


def test_evaluate_chains_matches_reference_cases():
    for c in reference_cases():
        ev = evaluate_chains(R3P, np.array(c["pose"]), np.array([c["zeta"]]), c["branches"])
        np.testing.assert_allclose(ev.theta[0], c["theta"], atol=1e-12)
        np.testing.assert_allclose(ev.beta[0], c["beta"], atol=1e-12)
        assert ev.det_n[0] == pytest.approx(c["det_A_normalized"], abs=1e-12)
        np.testing.assert_allclose(ev.sin2[0], np.sin(np.array(c["beta"]) - np.array(c["theta"])) ** 2, atol=1e-12)


def test_evaluate_chains_matches_kinematics_module_and_flags_unreachable():
    rng = np.random.default_rng(3)
    X = paper_path().evaluate(1.0)[0]
    Z = rng.uniform(-0.12, 0.12, (40, 3))
    ev = evaluate_chains(R3P, X, Z, (1, 1, 1))
    n_bad = 0
    for k in range(len(Z)):
        try:
            th, be = K.inverse_kinematics(R3P, X, Z[k], (1, 1, 1))
        except K.UnreachablePoseError:
            assert not ev.reachable[k] and math.isnan(ev.det_n[k])
            assert np.min(ev.sin2[k]) < 0.0  # continued beyond the reach limit
            n_bad += 1
            continue
        A, _ = K.jacobian_matrices(R3P, X, th, be, Z[k])
        assert ev.reachable[k]
        np.testing.assert_allclose(ev.theta[k], th, atol=1e-12)
        np.testing.assert_allclose(ev.beta[k], be, atol=1e-12)
        assert ev.det_n[k] == pytest.approx(K.det_A_normalized(A, R3P), abs=1e-12)
    assert 0 < n_bad < len(Z)  # both cases exercised


def fd_grad(params, X, z, active, h=1e-6):
    g = np.zeros(3)
    for i in range(3):
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        f = phi_terms(R3P, X, np.array([zp, zm]), (1, 1, 1), params, active)[0]
        g[i] = (f[0] - f[1]) / (2 * h)
    return g


@pytest.mark.parametrize("params", [
    PhiParams(),
    PhiParams(measure="log_det"),
    PhiParams(margin_target=3.0),
    PhiParams(leg_reach_threshold=0.9, weight_leg_reach=2.0),  # makes the type-I factor and penalty active
    PhiParams(measure="log_det", leg_reach_threshold=0.9),
])
def test_phi_gradient_matches_finite_differences(params):
    rng = np.random.default_rng(7)
    X = np.array([-0.1, 0.02, 0.6])
    active = np.ones(3, bool)
    checked = 0
    for z in rng.uniform(-0.12, 0.12, (12, 3)):
        phi, g, M, m, ev = phi_terms(R3P, X, z[None], (1, 1, 1), params, active)
        if not ev.reachable[0]:
            continue
        np.testing.assert_allclose(g[0], fd_grad(params, X, z, active), rtol=1e-6, atol=1e-6)
        # the plain-float fast path gives the same gradient
        np.testing.assert_allclose(ScalarPhi(R3P, (1, 1, 1), params, active).grad(X, z), g[0], rtol=1e-12, atol=1e-12)
        checked += 1
    assert checked >= 5


def test_phi_gradient_zero_for_locked_chains():
    r = load_robot("prrr_2rrr")
    X = paper_path().evaluate(0.2)[0]
    _, g, _, _, _ = phi_terms(r, X, np.array([[0.05, 0.0, 0.0]]), (1, 1, 1), PhiParams(), r.locked == False)  # noqa: E712
    assert g[0, 1] == 0.0 and g[0, 2] == 0.0 and g[0, 0] != 0.0


def test_hermite_quintic_reproduces_a_quintic():
    c = np.array([0.3, -1.0, 2.0, 0.5, -4.0, 3.0])
    f = lambda t: sum(c[k] * t**k for k in range(6))  # noqa: E731
    df = lambda t: sum(k * c[k] * t ** (k - 1) for k in range(1, 6))  # noqa: E731
    ddf = lambda t: sum(k * (k - 1) * c[k] * t ** (k - 2) for k in range(2, 6))  # noqa: E731
    t0, h = 0.2, 0.5
    for t in (0.2, 0.31, 0.5, 0.7):
        p, v, a = hermite_quintic(t, t0, h, f(t0), df(t0), ddf(t0), f(t0 + h), df(t0 + h), ddf(t0 + h))
        assert (p, v, a) == pytest.approx((f(t), df(t), ddf(t)), rel=1e-12, abs=1e-12)


# ------------------------------------------------------------------ flow on the paper path
def margins_along(robot, strategy_or_zeta, ts):
    path = paper_path()
    X, _, _ = path.sample(ts)
    if isinstance(strategy_or_zeta, RedundancyStrategy):
        Z = np.array([strategy_or_zeta.sample(t)[0] for t in ts])
    else:
        Z = np.broadcast_to(np.asarray(strategy_or_zeta, float), X.shape)
    res = K.evaluate_grid(robot, X, Z, (1, 1, 1))  # checks the stroke too
    assert np.all(res.reachable)
    return res.det_A_normalized, Z, res.leg_reach


@pytest.fixture(scope="module")
def flow_3prrr():
    s = make_strategy("gradient", R3P, paper_path(), (1, 1, 1))
    s.reset(0.0)
    ts, Z, V, A = s.grid(1.2)
    return s, ts, Z, V, A


def test_gradient_flow_keeps_margin_and_stroke_on_paper_path_3prrr(flow_3prrr):
    s, ts, Z, V, A = flow_3prrr
    half = 0.5 * R3P.stroke
    assert np.all(np.abs(Z) <= half) and s.stroke_hits == 0
    det, _, t1 = margins_along(R3P, s, ts[::5])
    det0, _, _ = margins_along(R3P, np.zeros(3), ts[::5])
    assert np.min(np.abs(det0)) < 0.02 and det0[0] < 0 < det0[-1]  # zeta = 0 crosses the singularity
    assert np.all(det < 0)  # never crosses
    assert np.min(np.abs(det)) >= 1.06  # at least the fixed-zeta baseline of docs/model.md
    assert np.min(t1) > 0.2  # and away from the legs' reach limits
    assert np.max(np.abs(A)) <= 80.0 + 1e-9  # the acceleration bound holds


@pytest.mark.parametrize("name, min_margin", [("2prrr_rrr", 1.0), ("prrr_2rrr", 0.25)])
def test_gradient_flow_intermediate_configurations(name, min_margin):
    r = load_robot(name)
    s = make_strategy("gradient", r, paper_path())
    ts = np.arange(0.0, 0.6 + 1e-9, 1e-3)
    det, Z, _ = margins_along(r, s, ts)
    assert np.all(Z[:, r.locked] == 0.0)
    assert np.all(np.abs(Z) <= 0.5 * r.stroke) and s.stroke_hits == 0
    assert np.all(det < 0) and np.min(np.abs(det)) >= min_margin
    det0, _, _ = margins_along(r, np.zeros(3), ts)
    assert np.min(np.abs(det)) > 10 * np.min(np.abs(det0))


def test_gradient_flow_is_deterministic_and_sampling_independent(flow_3prrr):
    _, ts, Z, V, A = flow_3prrr
    s2 = make_strategy("gradient", R3P, paper_path(), (1, 1, 1))
    # sample off the grid first: the grid values must not depend on it
    for t in (0.01234, 0.1, 0.2777):
        s2.sample(t)
    ts2, Z2, V2, A2 = s2.grid(1.2)
    np.testing.assert_array_equal(ts2, ts)
    np.testing.assert_array_equal(Z2, Z)
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(A2, A)
    k = 1234
    z, v, a = s2.sample(ts[k])
    np.testing.assert_array_equal(z, Z[k])


def test_flow_samples_are_consistent_derivatives(flow_3prrr):
    s, *_ = flow_3prrr
    h = 1e-6
    for t in np.linspace(0.003, 0.6, 37) + 3.3e-5:
        z, v, a = s.sample(t)
        zp, vp, _ = s.sample(t + h)
        zm, vm, _ = s.sample(t - h)
        np.testing.assert_allclose((zp - zm) / (2 * h), v, atol=1e-7)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=2e-4 * max(1.0, np.abs(a).max()))


def test_central_difference_mode_matches_analytic():
    kw = dict(preview_time=0.15)
    sa = make_strategy("gradient", R3P, paper_path(), **kw)
    sf = make_strategy("gradient", R3P, paper_path(), gradient="central_difference", **kw)
    for t in np.linspace(0.0, 0.25, 6):
        np.testing.assert_allclose(sf.sample(t)[0], sa.sample(t)[0], atol=1e-6)


def test_flow_recovers_from_an_unreachable_start():
    X = paper_path().evaluate(1.0)[0]
    hold = PosePath([X], [], [1.0])
    z0 = np.array([-0.12, -0.12, 0.09])
    assert not evaluate_chains(R3P, X, z0[None], (1, 1, 1)).reachable[0]
    s = make_strategy("gradient", R3P, hold, initial_zeta=z0.tolist())
    z = s.sample(0.5)[0]
    assert np.all(np.isfinite(z))
    assert evaluate_chains(R3P, X, z[None], (1, 1, 1)).reachable[0]


def test_settle_time_starts_at_rest_near_a_maximiser():
    s = make_strategy("gradient", R3P, paper_path(), settle_time=0.5)
    z0, v0, _ = s.sample(0.0)
    assert np.all(v0 == 0.0)
    X0 = paper_path().evaluate(0.0)[0]
    p0 = PhiParams(measure="log_det")
    act = np.ones(3, bool)
    assert phi_terms(R3P, X0, z0[None], (1, 1, 1), p0, act)[0][0] > phi_terms(R3P, X0, np.zeros((1, 3)), (1, 1, 1), p0, act)[0][0]


# ------------------------------------------------------------------ simple strategies, registry
def test_none_and_fixed():
    r = load_robot("prrr_2rrr")
    z, v, a = make_strategy("none", r, paper_path()).sample(0.2)
    assert np.all(z == 0) and np.all(v == 0) and np.all(a == 0)
    s = make_strategy("fixed", r, paper_path(), zeta=[0.1, -0.05, 0.02])
    z, v, a = s.sample(0.7)
    np.testing.assert_array_equal(z, [0.1, 0.0, 0.0])  # locked chains stay 0
    det, _, _ = margins_along(R3P, np.array([0.1, -0.05, 0.02]), np.linspace(0, 1.2, 121))
    assert np.min(np.abs(det)) >= 1.05  # the docs/model.md baseline (|det| >= 1.06)
    with pytest.raises(ConfigError, match=r"zeta\[0\].*0\.2.*-0\.1246, 0\.1246"):
        FixedZeta(R3P, paper_path(), zeta=[0.2, 0.0, 0.0])


@pytest.mark.parametrize("kw, fragment", [
    (dict(gain=-1.0), "gain"), (dict(damping=float("nan")), "damping"), (dict(step=0.0), "step"),
    (dict(measure="svd"), "measure"), (dict(measure="sigma"), "central_difference"),
    (dict(initial_zeta=[0.0, 0.5, 0.0]), r"initial_zeta\[1\]"), (dict(speed=1.0), "unknown"),
    (dict(leg_reach_threshold=0.0), "leg_reach_threshold"),
])
def test_gradient_parameter_validation(kw, fragment):
    with pytest.raises(ConfigError, match=fragment):
        GradientFlow(R3P, paper_path(), **kw)


def test_registry_accepts_new_strategies():
    @register_strategy("test_constant_offset")
    class Offset(FixedZeta):
        pass

    try:
        assert "test_constant_offset" in strategy_names()
        s = make_strategy("test_constant_offset", R3P, paper_path(), zeta=[0.01, 0.0, 0.0])
        assert s.sample(0.0)[0][0] == 0.01
    finally:
        STRATEGIES.pop("test_constant_offset")
    with pytest.raises(ConfigError, match="valid: one of"):
        make_strategy("nope", R3P, paper_path())
