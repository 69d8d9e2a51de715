"""Each formula once: the shared definitions agree with independent truths, the scalar twin with
the vectorised functions, the compiled twins with the readable ones, and the callers call them."""
from __future__ import annotations

import math

import numpy as np
import pytest

import pkm_sim
from pkm_sim import kinematics as K
from pkm_ros.colours import margin_colour

ROBOTS = ("3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr")


def _poses(n=200, seed=1):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.12, 0.12, n), rng.uniform(-0.12, 0.12, n), rng.uniform(-0.6, 0.9, n)])


@pytest.mark.parametrize("name", ROBOTS)
def test_scalar_chains_twin(name):
    """kinematics.ScalarChains (plain floats) equals rho / ik_coefficients / theta_eq4 / beta_eq5 /
    normalized_A_rows(_dbeta) to rounding, and its unreachable chains are exactly those with D < 0."""
    robot = pkm_sim.load_robot(name)
    rng = np.random.default_rng(2)
    P = _poses()
    Z = rng.uniform(-0.1, 0.1, (P.shape[0], 3)) * np.asarray(robot.prismatic_active, float)
    ch = K.ScalarChains(robot, (1, -1, 1))
    r = K.rho(robot, P, Z, check_stroke=False)
    e1, e2, e3 = K.ik_coefficients(robot, r)
    D = K.ik_discriminant(e1, e2, e3)
    with np.errstate(invalid="ignore"):
        th = K.theta_eq4(e1, e2, e3, np.where(D >= 0, D, np.nan), np.array([1.0, -1.0, 1.0]))
    be = K.beta_eq5(robot, r, th)
    n, dn = K.normalized_A_rows(robot, P[:, 2:3], be), K.normalized_A_rows_dbeta(robot, P[:, 2:3], be)
    n_closed = 0
    for k in range(P.shape[0]):
        for i in range(3):
            rx, ry = ch.rho(i, *P[k], Z[k, i])
            assert abs(rx - r[k, i, 0]) <= 1e-15 and abs(ry - r[k, i, 1]) <= 1e-15
            d, t, b = ch.ik(i, rx, ry)
            assert abs(d - D[k, i]) <= 1e-15 and (d < 0.0) == (D[k, i] < 0.0)
            if d < 0.0:
                assert math.isnan(t) and math.isnan(b)
                continue
            n_closed += 1
            assert abs(K.wrap_angle(t - th[k, i])) <= 1e-12 and abs(K.wrap_angle(b - be[k, i])) <= 1e-12
            row, drow = ch.a_row(i, P[k, 2], b)
            assert np.allclose(row, n[k, i], rtol=0, atol=1e-12) and np.allclose(drow, dn[k, i], rtol=0, atol=1e-12)
    assert n_closed > 300  # most chains close on this grid: the comparison is not vacuous


def test_normalized_rows_are_A_and_their_derivative():
    """A of jacobian_matrices is the rows scaled by [l3, l3, l3 h]; the beta-derivative matches a
    central difference; normalized_A is the same unit-free matrix."""
    robot = pkm_sim.load_robot("3prrr")
    X, z = np.array([0.03, -0.02, 0.4]), np.array([0.05, -0.03, 0.02])
    th, be = K.inverse_kinematics(robot, X, z)
    A, _ = K.jacobian_matrices(robot, X, th, be, z)
    rows = K.normalized_A_rows(robot, X[2], be)
    assert np.allclose(A, rows * np.array([robot.l3, robot.l3, robot.l3 * robot.h]), rtol=0, atol=1e-15)
    assert np.allclose(K.normalized_A(A, robot), rows, rtol=0, atol=1e-15)
    eps = 1e-6
    fd = (K.normalized_A_rows(robot, X[2], be + eps) - K.normalized_A_rows(robot, X[2], be - eps)) / (2 * eps)
    assert np.allclose(K.normalized_A_rows_dbeta(robot, X[2], be), fd, rtol=0, atol=1e-9)


def test_wrap_angle_one_definition():
    """(-pi, pi], by hand; values inside come back unchanged (bit for bit); the controller's and the
    kinematics' names are the one function, and its compiled twin returns the same bits."""
    from pkm_control.controller import wrap_angle as controller_wrap
    from pkm_sim.compiled import numerics as compiled
    from pkm_sim.numerics import wrap_angle

    assert controller_wrap is wrap_angle and K.wrap_angle is wrap_angle
    a = np.array([-math.pi, math.pi, 3 * math.pi, -3 * math.pi + 1e-3, 0.1, 7.0])
    want = np.array([math.pi, math.pi, math.pi, -math.pi + 1e-3, 0.1, 7.0 - 2 * math.pi])
    assert np.allclose(wrap_angle(a), want, rtol=0, atol=1e-12)
    inside = np.array([0.1, -3.0, math.pi, 1e-20, -math.pi + 1e-15])
    assert np.array_equal(wrap_angle(inside), inside)
    grid = np.concatenate([np.linspace(-40.0, 40.0, 2001), a, inside, [-math.pi, math.inf, math.nan]])
    scalar = [wrap_angle(float(v)) for v in grid]
    assert all(type(v) is float for v in scalar)
    with np.errstate(invalid="ignore"):  # inf wraps to NaN
        vector = wrap_angle(grid)
    np.testing.assert_array_equal(np.array(scalar), vector)
    np.testing.assert_array_equal(np.array([compiled.wrap_angle(float(v)) for v in grid]), vector)


def test_det3_one_definition():
    """det3 of rows equals numpy's determinant, on scalars and on arrays of rows, and its compiled twin
    (the kernels') returns the same bits; the kernels' 3x3 inverse and solve equal numpy's."""
    from pkm_sim.compiled import numerics as compiled
    from pkm_sim.numerics import det3

    rng = np.random.default_rng(7)
    A = rng.normal(size=(200, 3, 3))
    batch = det3(*(A[:, r, :].T for r in range(3)))
    np.testing.assert_allclose(batch, np.linalg.det(A), rtol=1e-12, atol=1e-12)
    for a, d in zip(A, batch):
        rows = [[float(v) for v in r] for r in a]
        assert det3(*rows) == d == compiled.det3(*(v for r in rows for v in r))
        out = compiled.inverse3(*a.ravel())
        assert out[0] == pytest.approx(np.linalg.det(a), rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(np.array(out[1:]).reshape(3, 3), np.linalg.inv(a), rtol=1e-9, atol=1e-9)
        b = rng.normal(size=3)
        np.testing.assert_allclose(compiled.solve3(*a.ravel(), *b)[:3], np.linalg.solve(a, b), rtol=1e-9, atol=1e-9)


def test_start_pose_one_definition():
    """The paper's start (0.150 m, 0 m, 25 deg) and end (-0.190 m, 0.020 m, 37 deg), one object each."""
    import pkm_planner
    from pkm_sim import robot, workspace
    from pkm_tools import kinematic_report as report

    assert robot.PAPER_START == pytest.approx((0.150, 0.0, math.radians(25.0)), abs=1e-15)
    assert robot.PAPER_END == pytest.approx((-0.190, 0.020, math.radians(37.0)), abs=1e-15)
    assert pkm_planner.PAPER_START is robot.PAPER_START and pkm_planner.PAPER_END is robot.PAPER_END
    assert dict(report.POSES)["path start"] is robot.PAPER_START and dict(report.POSES)["path end"] is robot.PAPER_END
    assert workspace.DEFAULT_ALPHA == robot.PAPER_START[2]
    assert tuple(pkm_planner.paper_path().poses[0]) == robot.PAPER_START


def test_margin_colour_map():
    """Red at a singularity, yellow half way, green from 0.5 on; continuous and clamped below 0."""
    assert margin_colour(-1.0) == margin_colour(0.0) == (1.0, 0.0, 0.1)
    assert margin_colour(0.25) == (1.0, 1.0, 0.1)
    assert margin_colour(0.5) == margin_colour(10.0) == (0.0, 1.0, 0.1)
    m = np.linspace(0.0, 0.6, 601)
    c = np.array([margin_colour(v) for v in m])
    assert np.abs(np.diff(c, axis=0)).max() <= 2 * 0.001 / 0.5 + 1e-12
    from pkm_tools.experiment import animation

    assert animation.margin_colour is margin_colour


@pytest.mark.parametrize("name", ROBOTS)
def test_scalar_singular_values_twin(name):
    """ScalarChains.singular_values_and_type1 (the simulator node's 3x3 eigenproblem of A^-1 D A^-T)
    equals the SVD of J = A^-1 B over the moving actuators (jacobian_singular_values) and
    type1_indicator, over IK solutions at random poses and slider positions."""
    from pkm_sim.errors import UnreachablePoseError

    robot = pkm_sim.load_robot(name)
    rng = np.random.default_rng(3)
    ch = K.ScalarChains(robot, (1, 1, 1))
    n = 0
    for pose in _poses(80, seed=4):
        zeta = rng.uniform(-0.1, 0.1, 3) * np.asarray(robot.prismatic_active, float)
        try:
            theta, beta = K.inverse_kinematics(robot, pose, zeta, (1, 1, 1), check_stroke=False)
        except UnreachablePoseError:
            continue
        ref = K.jacobian_singular_values(K.jacobian(robot, pose, theta, beta, zeta, check_stroke=False), robot)
        sv, t1 = ch.singular_values_and_type1(float(pose[2]), theta.tolist(), beta.tolist())
        assert sv.shape == ref.shape == (3,)
        np.testing.assert_allclose(sv, ref, rtol=1e-9, atol=1e-7 * ref[0])
        assert abs(t1 - K.type1_indicator(robot, theta, beta)) <= 1e-15
        n += 1
    assert n > 30  # most poses are reachable: the comparison is not vacuous


def test_disturbance_schedule_one_definition():
    """The schedule of pkm_sim.disturbance, by hand: ramps, sums, drops expired ones, clears; the
    experiment's ROS-free runs (RunSpec.disturbance_at) and the start-up parameters use it."""
    from pkm_sim.disturbance import DisturbanceSchedule, startup_disturbance
    from pkm_tools.experiment.spec import RunSpec

    sch = DisturbanceSchedule()
    a = sch.inject((2.0, 0.0, 0.0), start_ns=1_000, duration_ns=1_000, ramp_ns=100)  # 2 N, ramp 100 ns
    b = sch.inject((0.0, 0.0, 0.2), start_ns=1_050, duration_ns=None, ramp_ns=0)  # 0.2 N m until cleared
    assert (a.id, b.id) == (1, 2)
    by_hand = {999: [0.0, 0.0, 0.0], 1_025: [0.5, 0.0, 0.0], 1_050: [1.0, 0.0, 0.2], 1_100: [2.0, 0.0, 0.2],
               2_100: [2.0, 0.0, 0.2], 2_150: [1.0, 0.0, 0.2], 2_200: [0.0, 0.0, 0.2]}
    for t, w in by_hand.items():
        assert sch.wrench_at(t).tolist() == w, t
    assert sch.ids() == [2]  # the ramped one expired at start + 2 ramp + duration = 2200 ns
    assert sch.clear(7) == 0 and sch.clear(2) == 1 and not sch and sch.wrench_at(3_000).tolist() == [0.0] * 3
    assert sch.inject((1.0, 0.0, 0.0), 0, None, 0).id == 3  # ids keep counting

    spec = RunSpec("3prrr", "fixed", False, disturbance_start=0.1, disturbance_duration=0.2)
    ref = DisturbanceSchedule()
    ref.reset(startup_disturbance({"disturbance.wrench": [0.0, 0.0, 0.2], "disturbance.start_time": 0.1,
                                   "disturbance.duration": 0.2, "disturbance.ramp": 0.0}))
    for k in range(spec.n_steps):
        assert spec.disturbance_at(k * 2e-4) == tuple(ref.wrench_at(k * 200_000)), k
    assert spec.disturbance_at(0.2999) == (0.0, 0.0, 0.2) and spec.disturbance_at(0.3) == (0.0, 0.0, 0.0)
    d = startup_disturbance({"disturbance.wrench": [1.0, 0.0, 0.0], "disturbance.start_time": 0.5,
                             "disturbance.duration": -1.0, "disturbance.ramp": 0.01})
    assert (d.id, d.start_ns, d.duration_ns, d.ramp_ns) == (0, 500_000_000, None, 10_000_000)
    assert startup_disturbance({"disturbance.wrench": [0.0, 0.0, 0.0], "disturbance.start_time": 0.0,
                                "disturbance.duration": -1.0, "disturbance.ramp": 0.0}) is None


def test_planner_reach_check_is_the_ik_discriminant():
    """pkm_planner.unreachable_reason flags the first sampled pose of a path at which inverse
    kinematics fails (checked here by IK itself), and passes the paper path."""
    from pkm_planner import Planner, PosePath, paper_path, unreachable_reason
    from pkm_sim.errors import UnreachablePoseError

    robot = pkm_sim.load_robot("3rrr")
    assert unreachable_reason(Planner(robot, paper_path(), "none")) is None
    P = np.array([(0.15, 0.0, 0.4), (0.6, 0.0, 0.4)])
    why = unreachable_reason(Planner(robot, PosePath(P, [0.3]), "none"))
    first = None
    for s in np.linspace(0.0, 1.0, 25):
        x = P[0] + s * (P[1] - P[0])
        try:
            K.inverse_kinematics(robot, x, np.zeros(3), (1, 1, 1))
        except UnreachablePoseError:
            first = x
            break
    assert first is not None and why is not None
    assert f"x = {first[0]:.4f} m" in why and "unreachable for chain" in why, why


@pytest.mark.parametrize("name", ("3rrr", "3prrr"))
def test_sigma_margin_one_definition(name):
    """The 'sigma' type-II margin (smallest singular value of the unit-free A) has one home,
    kinematics.sigma_min_normalized: it is the square root of the smallest eigenvalue of An^T An
    (an independent route), and type2_margin, evaluate_grid and the planner's phi_terms give it."""
    from pkm_planner.phi import PhiParams, phi_terms

    robot = pkm_sim.load_robot(name)
    rng = np.random.default_rng(5)
    P = _poses(60, seed=6)
    zeta = rng.uniform(-0.05, 0.05, 3) * np.asarray(robot.prismatic_active, float)
    grid = K.evaluate_grid(robot, P, zeta, (1, 1, 1), measure="sigma", check_stroke=False)
    ok = grid.reachable
    assert ok.sum() > 20  # the comparison is not vacuous
    An = K.normalized_A_rows(robot, P[ok, 2:3], grid.beta[ok])
    truth = np.sqrt(np.maximum(np.linalg.eigvalsh(np.swapaxes(An, -1, -2) @ An)[:, 0], 0.0))
    np.testing.assert_allclose(K.sigma_min_normalized(An), truth, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(grid.type2_margin[ok], truth, rtol=1e-9, atol=1e-12)
    active = np.asarray(robot.prismatic_active, dtype=bool)
    for k in np.flatnonzero(ok)[:10]:
        A, _ = K.jacobian_matrices(robot, P[k], grid.theta[k], grid.beta[k], zeta, check_stroke=False)
        m_grid = grid.type2_margin[k]
        assert abs(K.type2_margin(A, robot, "sigma") - m_grid) <= 1e-12
        m_phi = phi_terms(robot, P[k], zeta[None], (1, 1, 1), PhiParams(measure="sigma"), active, gradient=False)[3]
        assert abs(m_phi[0] - m_grid) <= 1e-12


@pytest.mark.parametrize("name", ("3rrr", "3prrr"))
def test_elbow_cosine_one_definition(name):
    """kinematics.elbow_cosine (the law of cosines the planners use for the reach penalty) is
    cos and sin^2 of beta_i - theta_i at IK solutions, its zeta-derivative a central difference,
    and phi.evaluate_chains returns exactly its values."""
    from pkm_planner.phi import evaluate_chains

    robot = pkm_sim.load_robot(name)
    rng = np.random.default_rng(7)
    P = _poses(40, seed=8)
    Z = rng.uniform(-0.05, 0.05, (P.shape[0], 3)) * np.asarray(robot.prismatic_active, float)
    grid = K.evaluate_grid(robot, P, Z, (1, 1, 1), check_stroke=False)
    assert grid.reachable.sum() > 15  # the comparison is not vacuous
    c, u, du = K.elbow_cosine(robot, K.rho(robot, P, Z, check_stroke=False))
    d = grid.beta - grid.theta
    ok = grid.reachable
    np.testing.assert_allclose(c[ok], np.cos(d[ok]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[ok], np.sin(d[ok]) ** 2, rtol=0, atol=1e-12)
    eps = 1e-7
    for i in range(3):
        dz = np.zeros(3)
        dz[i] = eps
        up = K.elbow_cosine(robot, K.rho(robot, P, Z + dz, check_stroke=False))[1][:, i]
        dn = K.elbow_cosine(robot, K.rho(robot, P, Z - dz, check_stroke=False))[1][:, i]
        np.testing.assert_allclose(du[:, i], (up - dn) / (2 * eps), rtol=0, atol=1e-6)
    ev = evaluate_chains(robot, P[0], Z[:5], (1, 1, 1))
    c0, u0, du0 = K.elbow_cosine(robot, K.rho(robot, P[0], Z[:5], check_stroke=False))
    assert np.array_equal(ev.cos_q, c0) and np.array_equal(ev.sin2, u0) and np.array_equal(ev.dsin2_dzeta, du0)


def test_beta_rate_by_zeta_is_the_ik_derivative():
    """kinematics.beta_rate_by_zeta (d beta_i / d zeta_i at a fixed pose, used by both planners'
    margin gradients) is a central difference of inverse kinematics in zeta_i."""
    robot = pkm_sim.load_robot("3prrr")
    P = _poses(30, seed=9)
    z0 = np.array([0.02, -0.01, 0.03])
    grid = K.evaluate_grid(robot, P, z0, (1, 1, 1), check_stroke=False)
    ok = grid.reachable
    assert ok.sum() > 10
    rate = K.beta_rate_by_zeta(robot, grid.theta, grid.beta)
    eps = 1e-7
    for i in range(3):
        dz = np.zeros(3)
        dz[i] = eps
        up = K.evaluate_grid(robot, P, z0 + dz, (1, 1, 1), check_stroke=False).beta[:, i]
        dn = K.evaluate_grid(robot, P, z0 - dz, (1, 1, 1), check_stroke=False).beta[:, i]
        fd = K.wrap_angle(up - dn) / (2 * eps)
        np.testing.assert_allclose(rate[ok, i], fd[ok], rtol=1e-5, atol=1e-5)


# -------------------------------------------------------------------- the compiled loops' twins
@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_chain_kinematics_twin(name):
    """pkm_sim.compiled.chains (the compiled study loop's IK and rates) equals rho / the IK of eq. 2-5 and
    the batched rate completion of pkm_planner.setpoints.complete_states, chain by chain, to rounding;
    a chain flagged unreachable there is one with D < 0."""
    from pkm_planner.setpoints import complete_states
    from pkm_sim.compiled import chains as fc
    from pkm_sim.compiled.layout import pack_params

    robot = pkm_sim.load_robot(name)
    w = pack_params(robot)
    rng = np.random.default_rng(5)
    P = _poses(150, seed=6)
    act = np.asarray(robot.prismatic_active, float)
    Z, Zd, Zdd = (rng.uniform(-0.1, 0.1, (P.shape[0], 3)) * act for _ in range(3))
    Pd, Pdd = rng.normal(0, 0.3, P.shape), rng.normal(0, 3.0, P.shape)
    branches = np.array([1.0, -1.0, 1.0])
    q, qd, qdd, ok = complete_states(robot, P, Pd, Pdd, Z, Zd, Zdd, branches)
    r = K.rho(robot, P, Z)
    n_ok = 0
    for k in range(P.shape[0]):
        ca, sa = math.cos(P[k, 2]), math.sin(P[k, 2])
        closed = True
        for i in range(3):
            rx, ry = fc.chain_rho(w, i, P[k, 0], P[k, 1], ca, sa, Z[k, i])
            assert abs(rx - r[k, i, 0]) <= 1e-15 and abs(ry - r[k, i, 1]) <= 1e-15
            d, th, be = fc.chain_ik(w, rx, ry, branches[i])
            if d < 0.0:
                closed = False
                continue
            good, thd, bd, thdd, bdd = fc.chain_rates(w, i, th, be, ca, sa, *Pd[k], *Pdd[k], Zd[k, i], Zdd[k, i])
            assert good
            if ok[k]:
                assert abs(K.wrap_angle(th - q[k, 3 * i + 1])) <= 1e-12 and abs(K.wrap_angle(be - q[k, 3 * i + 2])) <= 1e-12
                scale = 1.0 + np.abs(qdd[k]).max()
                np.testing.assert_allclose([thd, bd, thdd, bdd], [qd[k, 3 * i + 1], qd[k, 3 * i + 2], qdd[k, 3 * i + 1],
                                                                  qdd[k, 3 * i + 2]], rtol=0, atol=1e-11 * scale)
        assert closed == bool(ok[k])
        n_ok += closed
    assert n_ok > 50


@pytest.mark.parametrize("moving", [False, True])
def test_compiled_path_twin(moving):
    """compiled.chains.path_point on the rows of pack_path equals PosePath.evaluate at every time: holds,
    moves, before the start and after the end, and a path that starts moving (a goal's move)."""
    from pkm_planner.trajectory import PosePath
    from pkm_sim.compiled.chains import pack_path, path_point

    poses = [[0.1, 0.0, 0.4], [-0.05, 0.08, 0.6], [0.02, -0.03, 0.3]]
    if moving:
        path = PosePath(poses, [0.3, 0.2], [0.0, 0.05, 0.2], start_time=0.02, start_velocity=[-0.3, 0.1, 0.8],
                        start_acceleration=[2.0, -1.5, 4.0])
    else:
        path = PosePath(poses, [0.3, 0.2], [0.1, 0.05, 0.2], start_time=0.02)
    starts = [path.start_time + path.holds[0], path.start_time + path.holds[0] + path.durations[0] + path.holds[1]]
    rows = pack_path(path.poses, starts, path.durations, path.start_velocity, path.start_acceleration)
    np.testing.assert_array_equal(rows, path.compiled_rows())
    out = np.zeros(9)
    for t in np.linspace(-0.1, 1.2, 1301):
        path_point(rows, float(t), out)
        np.testing.assert_allclose(out, np.concatenate(path.evaluate(float(t))), rtol=0, atol=1e-13)


@pytest.mark.parametrize("params", [dict(measure="det"), dict(measure="log_det"), dict(measure="det", margin_target=0.8)])
def test_compiled_phi_gradient_twin(params):
    """flow.phi_gradient (the compiled flow's) equals the analytic gradient of phi_terms, the
    leg reach penalty included (reachable and unreachable slider positions)."""
    from pkm_planner.phi import PhiParams, phi_terms
    from pkm_sim.compiled import flow
    from pkm_sim.compiled.layout import pack_params

    for name in ("3prrr", "2prrr_rrr", "prrr_2rrr"):
        robot = pkm_sim.load_robot(name)
        p = PhiParams(**params)
        lim = robot.zeta_limits
        f = flow.pack_flow(gain=1.0, damping=0.0, stroke_stiffness=0.0, stroke_damping=0.0, max_acceleration=0.0,
                                step=1e-3, measure=p.measure, margin_target=p.margin_target, weight_type2=p.weight_type2,
                                weight_leg_reach=p.weight_leg_reach, leg_reach_threshold=p.leg_reach_threshold, preview_time=0.0,
                                soft=lim, stop=lim, limits=lim, active=robot.prismatic_active, branches=(1, 1, 1))
        w = pack_params(robot)
        rng = np.random.default_rng(8)
        active = np.asarray(robot.prismatic_active, bool)
        out, work = np.zeros(3), np.zeros(33)
        for pose in _poses(40, seed=9):
            Z = rng.uniform(-0.12, 0.12, (1, 3)) * active
            _, g, _, _, _ = phi_terms(robot, pose, Z, (1, 1, 1), p, active)
            flow.phi_gradient(w, f, *pose, Z[0], out, work)
            np.testing.assert_allclose(out, g[0], rtol=1e-11, atol=1e-11 * (1.0 + np.abs(g[0]).max()))


def test_compiled_hermite_quintic_twin():
    """flow.hermite_quintic (the compiled flow's sampling between its grid nodes) equals
    pkm_planner.gradient_flow.hermite_quintic, coordinate by coordinate."""
    from pkm_planner.gradient_flow import hermite_quintic
    from pkm_sim.compiled import flow

    rng = np.random.default_rng(11)
    for _ in range(50):
        t0, h = rng.uniform(-1.0, 1.0), rng.uniform(1e-4, 1e-2)
        ends = rng.normal(0.0, [0.1, 1.0, 10.0, 0.1, 1.0, 10.0], (3, 6))
        t = t0 + rng.uniform(0.0, 1.0) * h
        ref = hermite_quintic(t, t0, h, *(ends[:, c] for c in range(6)))
        got = np.array([flow.hermite_quintic(t, t0, h, *ends[i]) for i in range(3)]).T
        np.testing.assert_allclose(got, np.array(ref), rtol=1e-13, atol=1e-13)
