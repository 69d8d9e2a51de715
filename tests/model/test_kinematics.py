"""Kinematics (paper eq. 1-8) against independent truths: tests/data/reference_cases.json, finite
differences, FK(IK(x)) = x, loop closure, random-start Newton, and the reference path of docs/model.md."""
from __future__ import annotations

import math

import numpy as np
import pytest

import pkm_sim
from pkm_sim import kinematics as kin
from reference_cases import reference_cases

ROBOTS = pkm_sim.robot_names()
CASES = reference_cases()
PATH_START = np.array([0.150, 0.000, math.radians(25.0)])
PATH_END = np.array([-0.190, 0.020, math.radians(37.0)])


def test_all_four_configurations_are_bundled():
    assert sorted(ROBOTS) == ["2prrr_rrr", "3prrr", "3rrr", "prrr_2rrr"]


def _admissible(robot, zeta) -> bool:
    lim = robot.zeta_limits
    return bool(np.all((np.asarray(zeta) >= lim[:, 0]) & (np.asarray(zeta) <= lim[:, 1])))


CASE_PARAMS = [
    (name, k)
    for name in ROBOTS
    for k, c in enumerate(CASES)
    if _admissible(pkm_sim.load_robot(name), c["zeta"])
]


def test_every_configuration_has_a_reference_case():
    assert {name for name, _ in CASE_PARAMS} == set(ROBOTS)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return pkm_sim.load_robot(request.param)


def _samples(robot, n=4, seed=7):
    """Deterministic reachable, well-conditioned configurations (pose, zeta, branches)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        pose = np.array([rng.uniform(-0.12, 0.12), rng.uniform(-0.12, 0.12), rng.uniform(-0.8, 0.8)])
        zeta = np.where(robot.prismatic_active, rng.uniform(-0.1, 0.1, 3), 0.0)
        branches = tuple(int(b) for b in rng.choice([-1, 1], 3))
        g = kin.evaluate_grid(robot, pose[None], zeta, branches)
        if g.reachable[0] and g.type2_margin[0] > 0.2 and g.type1_indicator[0] > 0.2:
            out.append((pose, zeta, branches))
    return out


# ----------------------------------------------------------------------------- reference values
@pytest.mark.parametrize("name,k", CASE_PARAMS)
def test_cases_json(name, k):
    robot = pkm_sim.load_robot(name)
    c = CASES[k]
    theta, beta = kin.inverse_kinematics(robot, c["pose"], c["zeta"], branches=c["branches"])
    np.testing.assert_allclose(theta, c["theta"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(beta, c["beta"], rtol=0, atol=1e-9)
    A, B = kin.jacobian_matrices(robot, c["pose"], theta, beta, c["zeta"])
    assert A.shape == (3, 3) and B.shape == (3, 6)
    np.testing.assert_allclose(A, c["A"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(B, c["B"], rtol=0, atol=1e-9)
    assert abs(kin.det_A_normalized(A, robot) - c["det_A_normalized"]) < 1e-9
    rep = kin.singularity_report(robot, c["pose"], c["zeta"], c["branches"])
    assert abs(rep.det_A_normalized - c["det_A_normalized"]) < 1e-9
    assert abs(rep.type2_margin - abs(c["det_A_normalized"])) < 1e-9


def test_angles_are_wrapped(robot):
    for pose, zeta, branches in _samples(robot, n=3, seed=3):
        theta, beta = kin.inverse_kinematics(robot, pose, zeta, branches)
        for v in (theta, beta):
            assert np.all(v > -math.pi) and np.all(v <= math.pi)
    assert kin.wrap_angle(-math.pi) == math.pi and kin.wrap_angle(3 * math.pi) == math.pi


# ----------------------------------------------------------------------------- FK, loop closure
def test_fk_of_ik_is_identity(robot):
    for pose, zeta, branches in _samples(robot):
        theta, _ = kin.inverse_kinematics(robot, pose, zeta, branches)
        got = kin.forward_kinematics(robot, theta, zeta, pose + np.array([0.004, -0.003, 0.02]))
        assert got.shape == (3,)
        np.testing.assert_allclose(got, pose, rtol=0, atol=1e-10)


def test_loop_closure(robot):
    for pose, zeta, branches in _samples(robot):
        theta, beta = kin.inverse_kinematics(robot, pose, zeta, branches)
        A_pts, B_pts, C_pts = kin.chain_points(robot, pose, theta, beta, zeta)
        np.testing.assert_allclose(np.linalg.norm(B_pts - A_pts, axis=1), robot.l2, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(C_pts - B_pts, axis=1), robot.l3, atol=1e-12)
        # the chain end meets the platform joint computed from the pose (independent formula)
        for i in range(3):
            phi = pose[2] + robot.gamma[i] + math.pi / 2
            platform = pose[:2] + robot.h * np.array([math.cos(phi), math.sin(phi)])
            np.testing.assert_allclose(C_pts[i], platform, atol=1e-12)
            # A_i on the slider line, zeta_i from its middle
            mid = robot.base_point(i)
            np.testing.assert_allclose(A_pts[i] - mid, zeta[i] * np.array([math.cos(robot.gamma[i]),
                                                                            math.sin(robot.gamma[i])]), atol=1e-15)
        np.testing.assert_allclose(kin.loop_residuals(robot, pose, theta, zeta), 0.0, atol=1e-12)


def test_assembly_modes(robot):
    rng = np.random.default_rng(11)
    for pose, zeta, branches in _samples(robot, n=3):
        theta, _ = kin.inverse_kinematics(robot, pose, zeta, branches)
        modes = kin.assembly_modes(robot, theta, zeta)
        assert modes.ndim == 2 and modes.shape[1] == 3 and 1 <= len(modes) <= 6
        for m in modes:
            _, B_pts, _ = kin.chain_points(robot, m, theta, np.zeros(3), zeta)  # beta unused here
            C_pts = kin.platform_points(robot, m)
            np.testing.assert_allclose(np.linalg.norm(C_pts - B_pts, axis=1), robot.l3, rtol=0, atol=1e-10)
        assert min(np.max(np.abs(kin.wrap_angle(m - pose))) for m in modes) < 1e-10
        # every mode Newton reaches from random starts is in the list (independent search)
        reached = 0
        for _ in range(25):
            guess = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-math.pi, math.pi)])
            try:
                X = kin.forward_kinematics(robot, theta, zeta, guess)
            except pkm_sim.ConvergenceError:
                continue
            reached += 1
            assert min(np.max(np.abs(kin.wrap_angle(m - X))) for m in modes) < 1e-8, X
        assert reached >= 5, reached  # the search compared something


def test_assembly_modes_do_not_depend_on_the_sweep_grid():
    """A coarse alpha grid (roots close to where the circles of chains 1-2 stop meeting) finds the same modes."""
    robot = pkm_sim.load_robot("3prrr")
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(60):
        theta, zeta = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-0.12, 0.12, 3)
        fine = kin.assembly_modes(robot, theta, zeta)
        if len(fine):
            compared += 1
            coarse = kin.assembly_modes(robot, theta, zeta, n_alpha=32)
            assert coarse.shape == fine.shape
            np.testing.assert_allclose(coarse, fine, rtol=0, atol=1e-9)
    assert compared >= 5


def test_assembly_modes_empty_when_the_legs_cannot_meet():
    robot = pkm_sim.load_robot("3rrr")
    theta = np.array([-math.pi / 2, 5 * math.pi / 6, math.pi / 6])  # every elbow pointing outward
    assert kin.assembly_modes(robot, theta, np.zeros(3)).shape == (0, 3)
    with pytest.raises(pkm_sim.ConvergenceError, match="did not converge"):
        kin.forward_kinematics(robot, theta, np.zeros(3), [0.0, 0.0, 0.0], max_iter=30)


# ----------------------------------------------------------------------------- velocities vs finite differences
def test_velocity_equation_against_fd_of_ik(robot):
    rng = np.random.default_rng(5)
    eps = 1e-6
    for pose, zeta, branches in _samples(robot):
        theta, beta = kin.inverse_kinematics(robot, pose, zeta, branches)
        A, B = kin.jacobian_matrices(robot, pose, theta, beta, zeta)
        for _ in range(3):
            xd = rng.normal(size=3) * np.array([0.1, 0.1, 1.0])
            zd = rng.normal(size=3) * 0.1  # all three zeta columns of B are checked (bare geometry)
            tp, _ = kin.inverse_kinematics(robot, pose + eps * xd, zeta + eps * zd, branches, check_stroke=False)
            tm, _ = kin.inverse_kinematics(robot, pose - eps * xd, zeta - eps * zd, branches, check_stroke=False)
            td = kin.wrap_angle(tp - tm) / (2 * eps)
            np.testing.assert_allclose(A @ xd, B @ np.r_[td, zd], rtol=0, atol=1e-8)


def test_jacobian_against_fd_of_fk(robot):
    rng = np.random.default_rng(6)
    eps = 1e-6
    for pose, zeta, branches in _samples(robot):
        theta, beta = kin.inverse_kinematics(robot, pose, zeta, branches)
        J = kin.jacobian(robot, pose, theta, beta, zeta)
        assert J.shape == (3, 6)
        for _ in range(3):
            rate = rng.normal(size=6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
            th_d, z_d = rate[:3], rate[3:]
            xp = kin.forward_kinematics(robot, theta + eps * th_d, zeta + eps * z_d, pose, check_stroke=False)
            xm = kin.forward_kinematics(robot, theta - eps * th_d, zeta - eps * z_d, pose, check_stroke=False)
            np.testing.assert_allclose(J @ rate, (xp - xm) / (2 * eps), rtol=1e-6, atol=1e-8)


def test_jacobian_matrices_batched_equal_pointwise(robot):
    samples = _samples(robot)
    P = np.array([p for p, _, _ in samples])
    Z = np.array([z for _, z, _ in samples])
    TB = [kin.inverse_kinematics(robot, p, z, b) for p, z, b in samples]
    T, Bt = np.array([t for t, _ in TB]), np.array([b for _, b in TB])
    A, B = kin.jacobian_matrices(robot, P, T, Bt, Z)
    J = kin.jacobian(robot, P, T, Bt, Z)
    assert A.shape == (len(P), 3, 3) and B.shape == (len(P), 3, 6) and J.shape == (len(P), 3, 6)
    for k in range(len(P)):
        Ak, Bk = kin.jacobian_matrices(robot, P[k], T[k], Bt[k], Z[k])
        np.testing.assert_array_equal(A[k], Ak)
        np.testing.assert_array_equal(B[k], Bk)
        np.testing.assert_allclose(J[k], kin.jacobian(robot, P[k], T[k], Bt[k], Z[k]), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(kin.det_A_normalized(A, robot), [kin.det_A_normalized(a, robot) for a in A],
                               rtol=1e-12)


def test_jacobian_singular_values_use_moving_actuators(robot):
    pose, zeta, branches = _samples(robot, n=1)[0]
    rep = kin.singularity_report(robot, pose, zeta, branches)
    cols = [0, 1, 2] + [3 + i for i in range(3) if robot.prismatic_active[i]]
    np.testing.assert_allclose(rep.sigma_J, np.linalg.svd(rep.J[:, cols], compute_uv=False), rtol=1e-12)


# ----------------------------------------------------------------------------- singularity measures
def test_det_normalized_and_sigma_margin_are_unit_free():
    """Scaling every length by k leaves the normalised measures unchanged (raw det(A) scales by k^4)."""
    import dataclasses

    robot = pkm_sim.load_robot("3prrr")
    big = dataclasses.replace(robot, h=2 * robot.h, a=2 * robot.a, l2=2 * robot.l2, l3=2 * robot.l3,
                              stroke=2 * robot.stroke)
    pose, zeta, br = _samples(robot, n=1)[0]
    r1 = kin.singularity_report(robot, pose, zeta, br)
    r2 = kin.singularity_report(big, pose * [2, 2, 1], 2 * zeta, br)
    assert abs(r2.det_A / r1.det_A - 16.0) < 1e-9
    assert abs(r2.det_A_normalized - r1.det_A_normalized) < 1e-12
    s1 = kin.type2_margin(r1.A, robot, measure="sigma")
    s2 = kin.type2_margin(r2.A, big, measure="sigma")
    assert abs(s1 - s2) < 1e-12 and s1 > 0


def test_path_reference_values():
    """docs/model.md, the reference pick-and-place path, branches (+1, +1, +1)."""
    t = np.linspace(0.0, 1.0, 601)[:, None]
    poses = PATH_START + (PATH_END - PATH_START) * t
    r3 = pkm_sim.load_robot("3rrr")
    g = kin.evaluate_grid(r3, poses, np.zeros(3), (1, 1, 1))
    assert g.reachable.all()
    assert round(float(g.det_A_normalized[0]), 2) == -1.39
    assert round(float(g.det_A_normalized[-1]), 2) == 0.15
    assert np.count_nonzero(np.diff(np.sign(g.det_A_normalized))) == 1
    rp = pkm_sim.load_robot("3prrr")
    g = kin.evaluate_grid(rp, poses, np.array([0.100, -0.050, 0.020]), (1, 1, 1))
    assert g.reachable.all()
    assert np.min(np.abs(g.det_A_normalized)) >= 1.06


def test_classification():
    r3 = pkm_sim.load_robot("3rrr")
    line = lambda s: PATH_START + (PATH_END - PATH_START) * s  # noqa: E731
    s = np.linspace(0, 1, 601)
    det = kin.evaluate_grid(r3, line(s[:, None]), np.zeros(3)).det_A_normalized
    j = int(np.argmin(np.abs(det)))
    near = kin.singularity_report(r3, line(s[j]), np.zeros(3))
    assert abs(near.det_A_normalized) < 0.01 and near.classification == "near_type_2"
    assert kin.singularity_report(r3, PATH_START, np.zeros(3)).classification == "regular"
    # close to a leg's reach limit: x such that chain 1 is just stretched
    xs = np.linspace(0.0, 0.4, 4001)
    g = kin.evaluate_grid(r3, np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)]), np.zeros(3))
    last = int(np.flatnonzero(g.reachable)[-1])
    rep = kin.singularity_report(r3, [xs[last], 0.0, 0.0], np.zeros(3))
    assert rep.type1_indicator < 0.05
    assert rep.classification == ("near_type_2" if rep.type2_margin < 0.05 else "near_type_1")
    assert kin.classify(0.5, 0.01) == "near_type_1"
    assert kin.classify(0.01, 0.01) == "near_type_2"
    assert kin.classify(0.5, 0.5) == "regular"
    assert kin.classify(0.5, 0.5, type2_threshold=0.6) == "near_type_2"
    assert kin.classify(0.5, 0.5, type1_threshold=0.6) == "near_type_1"


def test_jacobian_raises_on_exactly_singular_A():
    """All legs B_i C_i along x (beta_i = 0): the y column of A is exactly zero (type II)."""
    robot = pkm_sim.load_robot("3rrr")
    pose, theta, beta = np.zeros(3), np.ones(3), np.zeros(3)
    A, _ = kin.jacobian_matrices(robot, pose, theta, beta, np.zeros(3))
    assert np.all(A[:, 1] == 0.0) and kin.det_A_normalized(A, robot) == 0.0
    with pytest.raises(pkm_sim.SingularConfigurationError, match="singular"):
        kin.jacobian(robot, pose, theta, beta, np.zeros(3))
    assert kin.type2_margin(A, robot) == 0.0
    assert kin.type2_margin(A, robot, measure="sigma") < 1e-15


# ----------------------------------------------------------------------------- errors
def _unreachable_pose_for(chain: int) -> np.ndarray:
    """A pose out of reach of chain ``chain`` (1-based) only: the platform pushed away from its base."""
    rot = {1: 0.0, 3: 2 * math.pi / 3, 2: 4 * math.pi / 3}[chain]  # rotating the picture by 120 deg
    x, y = 0.0, 0.25
    return np.array([x * math.cos(rot) - y * math.sin(rot), x * math.sin(rot) + y * math.cos(rot), rot])


@pytest.mark.parametrize("chain", [1, 2, 3])
def test_unreachable_pose_names_the_chain(robot, chain):
    pose = _unreachable_pose_for(chain)
    zeta = np.zeros(3)
    # independent geometry: |A_i C_i| exceeds l2 + l3 for that chain only
    for i in range(3):
        g = robot.gamma[i]
        A_i = robot.a * np.array([math.cos(g + math.pi / 2), math.sin(g + math.pi / 2)])
        C_i = pose[:2] + robot.h * np.array([math.cos(pose[2] + g + math.pi / 2), math.sin(pose[2] + g + math.pi / 2)])
        assert (np.linalg.norm(C_i - A_i) > robot.l2 + robot.l3) == (i + 1 == chain)
    with pytest.raises(pkm_sim.UnreachablePoseError) as exc:
        kin.inverse_kinematics(robot, pose, zeta)
    msg = str(exc.value)
    assert f"chain {chain}" in msg and "discriminant" in msg and repr(float(pose[1])) in msg
    assert isinstance(exc.value, ValueError)
    g = kin.evaluate_grid(robot, pose[None], zeta)
    assert not g.reachable[0] and g.discriminant[0, chain - 1] < 0 and np.isnan(g.theta).all()


def test_bad_inputs_name_the_parameter():
    robot = pkm_sim.load_robot("3prrr")
    pose, zeta = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="pose"):
        kin.inverse_kinematics(robot, [0.0, np.nan, 0.0], zeta)
    with pytest.raises(ValueError, match="pose"):
        kin.inverse_kinematics(robot, [0.0, 0.0], zeta)
    with pytest.raises(ValueError, match="zeta"):
        kin.inverse_kinematics(robot, pose, [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="branches"):
        kin.inverse_kinematics(robot, pose, zeta, branches=(1, 0, 1))
    with pytest.raises(ValueError, match="theta"):
        kin.forward_kinematics(robot, [0.0, 0.0], zeta, pose)
    with pytest.raises(ValueError, match="guess"):
        kin.forward_kinematics(robot, [0.0, 0.0, 0.0], zeta, [np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="beta"):
        kin.jacobian_matrices(robot, pose, [0.0, 0.0, 0.0], [0.0, 0.0, np.nan], zeta)
    with pytest.raises(ValueError, match="measure"):
        kin.type2_margin(np.eye(3), robot, measure="cond")
    with pytest.raises(ValueError, match="poses"):
        kin.evaluate_grid(robot, np.zeros((4, 2)), zeta)
    with pytest.raises(ValueError, match="zeta"):
        kin.evaluate_grid(robot, np.zeros((4, 3)), np.zeros((5, 3)))


def test_stroke_check():
    half = 0.5 * 0.2492
    rp = pkm_sim.load_robot("3prrr")
    with pytest.raises(ValueError, match=r"chain 2 .*zeta_2 = 0\.13.*\[-0\.1246, 0\.1246\]"):
        kin.inverse_kinematics(rp, [0.0, 0.0, 0.0], [0.0, 0.13, 0.0])
    kin.inverse_kinematics(rp, [0.0, 0.0, 0.0], [half, -half, 0.0])  # the ends of the stroke are valid
    r1 = pkm_sim.load_robot("prrr_2rrr")
    with pytest.raises(ValueError, match=r"chain 3 .*locked"):
        kin.inverse_kinematics(r1, [0.0, 0.0, 0.0], [0.05, 0.0, 0.01])
    with pytest.raises(ValueError, match=r"chain 3"):
        kin.evaluate_grid(r1, np.zeros((2, 3)), [[0.05, 0.0, 0.0], [0.0, 0.0, 0.01]])
    theta, _ = kin.inverse_kinematics(r1, [0.0, 0.0, 0.0], [0.05, 0.0, 0.01], check_stroke=False)
    assert theta.shape == (3,)


# ----------------------------------------------------------------------------- grids
def test_evaluate_grid_matches_pointwise(robot):
    rng = np.random.default_rng(9)
    n = 40
    poses = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-1.5, 1.5, n)])
    zetas = np.where(robot.prismatic_active, rng.uniform(-0.12, 0.12, (n, 3)), 0.0)
    br = (1, -1, 1)
    for zeta_arg in (zetas, zetas[0]):
        for measure in ("det", "sigma"):
            g = kin.evaluate_grid(robot, poses, zeta_arg, br, measure=measure)
            assert 0 < g.reachable.sum() < n  # the sample mixes both kinds
            for k in range(n):
                z = zeta_arg[k] if zeta_arg.ndim == 2 else zeta_arg
                if not g.reachable[k]:
                    with pytest.raises(pkm_sim.UnreachablePoseError):
                        kin.inverse_kinematics(robot, poses[k], z, br)
                    assert np.isnan(g.theta[k]).all() and np.isnan(g.det_A_normalized[k])
                    continue
                rep = kin.singularity_report(robot, poses[k], z, br, measure=measure)
                np.testing.assert_allclose(g.theta[k], rep.theta, rtol=0, atol=1e-13)
                np.testing.assert_allclose(g.beta[k], rep.beta, rtol=0, atol=1e-13)
                assert abs(g.det_A_normalized[k] - rep.det_A_normalized) < 1e-12
                assert abs(g.type2_margin[k] - rep.type2_margin) < 1e-12
                assert abs(g.type1_indicator[k] - rep.type1_indicator) < 1e-13
            ok = g.reachable
            for field in (g.det_A_normalized, g.type2_margin, g.type1_indicator, g.theta, g.beta):
                assert not np.isnan(field[ok]).any() and np.isnan(field[~ok]).all()


def test_type2_locus_shape_and_sign_change():
    r3 = pkm_sim.load_robot("3rrr")
    x = np.linspace(-0.2, 0.2, 41)
    y = np.linspace(-0.1, 0.1, 21)
    X, Y, D = kin.type2_locus(r3, x, y, math.radians(30.0), np.zeros(3))
    assert X.shape == Y.shape == D.shape == (21, 41)
    finite = D[np.isfinite(D)]
    assert finite.size > 0 and finite.min() < 0 < finite.max()  # a zero contour exists


@pytest.mark.parametrize("name", ["3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr"])
def test_type1_indicator_is_the_rank_of_B(name):
    """The type-I indicator is the smallest norm of a chain's row of B (eq. 7, from jacobian_matrices)
    normalised (theta columns / (l2 l3), zeta columns / l3) over the actuators that move: B loses rank
    exactly where it is zero.  With an active slider a stretched leg (beta_i = theta_i) keeps B's rank
    (its row is [0, l3 cos(beta_i - gamma_i)]), so the indicator stays |cos(beta_i - gamma_i)| while
    the leg reach measure min |sin(beta_i - theta_i)| is 0; a chain without one loses a rank there."""
    robot = pkm_sim.load_robot(name)
    moving = np.r_[np.arange(3), 3 + np.flatnonzero(np.asarray(robot.prismatic_active, bool))]
    scale = np.r_[np.full(3, robot.l2 * robot.l3), np.full(3, robot.l3)][moving]
    rng = np.random.default_rng(3)
    pose, zeta = np.array([0.02, -0.01, 0.3]), np.zeros(3)
    for _ in range(50):
        th, be = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-math.pi, math.pi, 3)
        _, B = kin.jacobian_matrices(robot, pose, th, be, zeta)
        Bn = B[:, moving] / scale
        assert kin.type1_indicator(robot, th, be) == pytest.approx(np.linalg.norm(Bn, axis=1).min(), rel=1e-12)
    th = rng.uniform(-math.pi, math.pi, 3)
    be = th.copy()
    be[1:] += 0.7  # chain 1's leg stretched, the others not
    _, B = kin.jacobian_matrices(robot, pose, th, be, zeta)
    rank = np.linalg.matrix_rank(B[:, moving] / scale, tol=1e-9)
    assert kin.leg_reach_indicator(th, be) == pytest.approx(0.0, abs=1e-15)
    if robot.prismatic_active[0]:
        assert rank == 3
        assert kin.type1_indicator(robot, th, be) == pytest.approx(
            min(abs(math.cos(be[0] - robot.gamma[0])), np.linalg.norm(B[1:, moving] / scale, axis=1).min()), rel=1e-12)
    else:
        assert rank == 2 and kin.type1_indicator(robot, th, be) == pytest.approx(0.0, abs=1e-15)
