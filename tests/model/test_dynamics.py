"""The dynamic model (eq. 9-20) against tests/data/reference_cases.json, finite differences and energy balance."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim.robot import ACTUATOR_IDX, BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX
from reference_cases import CASES_PATH, reference_cases

CASES = reference_cases()
P3 = pkm_sim.load_robot("3prrr")
R3 = pkm_sim.load_robot("3rrr")


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def random_state(seed: int, robot=P3):
    """A consistent (q, qd, qdd) near the middle of the workspace, with moving sliders."""
    rng = np.random.default_rng(seed)
    pose = np.array([0.05, 0.02, 0.3]) + rng.uniform(-0.03, 0.03, 3)
    active = np.asarray(robot.prismatic_active, float)
    zeta = rng.uniform(-0.08, 0.08, 3) * active
    return dy.complete_state(
        robot, pose, rng.normal(0, 0.5, 3), rng.normal(0, 5.0, 3),
        zeta, rng.normal(0, 0.3, 3) * active, rng.normal(0, 3.0, 3) * active,
    )


# --------------------------------------------------------------------------- reference values


def test_cases_file_present():
    assert len(CASES) >= 4, f"fewer than 4 reference cases in {CASES_PATH}"


@pytest.mark.parametrize("n", range(len(CASES)))
def test_reference_cases(n):
    c = CASES[n]
    q, qd, qdd = (np.array(c[k]) for k in ("q", "qd", "qdd"))
    assert rel_err(dy.mass_matrix(P3, q), c["M"]) <= 1e-9
    assert rel_err(dy.bias_forces(P3, q, qd), c["b"]) <= 1e-9
    assert rel_err(dy.constraint_jacobian(P3, q), c["G"]) <= 1e-9
    assert np.abs(dy.constraints(P3, q) - np.array(c["g"])).max() <= 1e-12
    assert rel_err(dy.inverse_dynamics(P3, q, qd, qdd), c["effort"]) <= 1e-9
    assert rel_err(dy.inverse_dynamics(P3, q, qd, qdd, wrench=c["wrench"]), c["effort_with_wrench"]) <= 1e-9


@pytest.mark.parametrize("n", range(len(CASES)))
def test_complete_state_reproduces_cases(n):
    """IK + velocity/acceleration constraints give back the case's q, qd, qdd."""
    c = CASES[n]
    q, qd, qdd = (np.array(c[k]) for k in ("q", "qd", "qdd"))
    q2, qd2, qdd2 = dy.complete_state(
        P3, q[POSE_IDX], qd[POSE_IDX], qdd[POSE_IDX], q[ZETA_IDX], qd[ZETA_IDX], qdd[ZETA_IDX], c["branches"]
    )
    assert np.allclose(q2, q, atol=1e-12, rtol=0)
    assert np.allclose(qd2, qd, atol=1e-10, rtol=0)
    assert np.allclose(qdd2, qdd, atol=1e-8 * np.abs(qdd).max(), rtol=0)


# --------------------------------------------------------------------------- structure of M


@pytest.mark.parametrize("seed", range(4))
def test_mass_matrix_symmetric_positive_definite(seed):
    q, qd, _ = random_state(seed)
    rng = np.random.default_rng(seed)
    q = q + rng.normal(0, 1.0, 12)  # M must be SPD at any q, not only assembled ones
    M = dy.mass_matrix(P3, q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 1e-5
    # T is the sum of the body energies of eq. 9-13, computed here from the point velocities
    r = P3
    T = 0.5 * (r.mn * (qd[9] ** 2 + qd[10] ** 2) + r.In * qd[11] ** 2)
    for i in range(3):
        z, t, b = 3 * i, 3 * i + 1, 3 * i + 2
        eg = np.array([math.cos(r.gamma[i]), math.sin(r.gamma[i])])
        ep_t = np.array([-math.sin(q[t]), math.cos(q[t])])
        ep_b = np.array([-math.sin(q[b]), math.cos(q[b])])
        v1 = qd[z] * eg
        v2 = v1 + r.s2 * qd[t] * ep_t
        v3 = v1 + r.l2 * qd[t] * ep_t + r.s3 * qd[b] * ep_b
        T += 0.5 * (r.m1 * v1 @ v1 + r.m2 * v2 @ v2 + r.I2 * qd[t] ** 2 + r.m3 * v3 @ v3 + r.I3 * qd[b] ** 2)
    assert dy.kinetic_energy(P3, q, qd) == pytest.approx(T, rel=1e-13)


# --------------------------------------------------------------------------- finite differences


def fd_jacobian(f, x, eps=1e-6):
    x = np.asarray(x, float)
    cols = []
    for k in range(x.size):
        dx = np.zeros_like(x)
        dx[k] = eps
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("seed", range(3))
def test_G_and_Gdot_qd_against_finite_differences(seed):
    q, qd, _ = random_state(seed)
    G = dy.constraint_jacobian(P3, q)
    assert np.abs(G - fd_jacobian(lambda x: dy.constraints(P3, x), q)).max() <= 1e-9
    eps = 1e-6  # Gdot qd = d/ds [G(q + s qd)] qd
    Gdot = (dy.constraint_jacobian(P3, q + eps * qd) - dy.constraint_jacobian(P3, q - eps * qd)) / (2 * eps)
    assert np.abs(dy.constraint_bias(P3, q, qd) - Gdot @ qd).max() <= 1e-8 * max(1.0, np.abs(Gdot @ qd).max())


@pytest.mark.parametrize("seed", range(3))
def test_bias_forces_are_Mdot_qd_minus_dT_dq(seed):
    q, qd, _ = random_state(seed)
    eps = 1e-6
    Mdot = (dy.mass_matrix(P3, q + eps * qd) - dy.mass_matrix(P3, q - eps * qd)) / (2 * eps)
    dTdq = fd_jacobian(lambda x: dy.kinetic_energy(P3, x, qd), q)
    expected = Mdot @ qd - dTdq
    assert np.abs(dy.bias_forces(P3, q, qd) - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max())


@pytest.mark.parametrize("seed", range(3))
def test_newton_derivatives_against_finite_differences(seed):
    """dM/dq v, db/dq, db/dqd and d(G^T lam)/dq used by the BDF Newton Jacobian."""
    q, qd, _ = random_state(seed)
    rng = np.random.default_rng(100 + seed)
    v = rng.normal(0, 2.0, 12)
    lam = rng.normal(0, 3.0, 6)
    fd = fd_jacobian(lambda x: dy.mass_matrix(P3, x) @ v, q)
    assert np.abs(dy.mass_matrix_derivative_product(P3, q, v) - fd).max() <= 1e-9
    Bq, Bv = dy.bias_jacobians(P3, q, qd)
    assert np.abs(Bq - fd_jacobian(lambda x: dy.bias_forces(P3, x, qd), q)).max() <= 1e-9
    assert np.abs(Bv - fd_jacobian(lambda x: dy.bias_forces(P3, q, x), qd)).max() <= 1e-9
    fd = fd_jacobian(lambda x: dy.constraint_jacobian(P3, x).T @ lam, q)
    assert np.abs(dy.constraint_force_jacobian(P3, q, lam) - fd).max() <= 1e-9


# --------------------------------------------------------------------------- locks and forces


def test_lock_matrix_selects_locked_zeta():
    assert dy.lock_matrix(P3).shape == (0, 12)
    L = dy.lock_matrix(R3)
    assert L.shape == (3, 12)
    assert np.array_equal(np.flatnonzero(L.sum(axis=0)), ZETA_IDX)
    L1 = dy.lock_matrix(pkm_sim.load_robot("prrr_2rrr"))
    assert L1.shape == (2, 12) and np.array_equal(np.flatnonzero(L1.sum(axis=0)), ZETA_IDX[1:])
    q = np.arange(12.0)
    Ge = dy.extended_constraint_jacobian(R3, q)
    assert Ge.shape == (9, 12) and np.array_equal(Ge[6:], L)
    assert np.array_equal(dy.extended_constraints(R3, q)[6:], q[ZETA_IDX])


def test_generalized_force_orders_and_locks():
    effort = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    f = dy.generalized_force(P3, effort, (7.0, 8.0, 9.0))
    assert f[THETA_IDX].tolist() == [1.0, 2.0, 3.0]
    assert f[ZETA_IDX].tolist() == [4.0, 5.0, 6.0]
    assert f[BETA_IDX].tolist() == [0.0, 0.0, 0.0]
    assert f[POSE_IDX].tolist() == [7.0, 8.0, 9.0]
    f = dy.generalized_force(pkm_sim.load_robot("prrr_2rrr"), effort)
    assert f[ZETA_IDX].tolist() == [4.0, 0.0, 0.0]


@pytest.mark.parametrize("seed", range(3))
def test_virtual_work_of_wrench(seed):
    """The wrench enters like the efforts that replace it: ID(w) - ID(0) is linear in w
    and does the same virtual work as w on every admissible velocity."""
    q, qd, qdd = random_state(seed)
    w = np.array([1.5, -0.7, 0.2])
    d = dy.inverse_dynamics(P3, q, qd, qdd, w) - dy.inverse_dynamics(P3, q, qd, qdd)
    # admissible velocity: any (pose_d, zeta_d); the efforts' power must cancel the wrench's
    _, v, _ = dy.complete_state(P3, q[POSE_IDX], [0.3, -0.1, 0.7], [0, 0, 0], q[ZETA_IDX], [0.1, 0.2, -0.3], [0, 0, 0])
    assert d @ v[ACTUATOR_IDX] == pytest.approx(-w @ v[POSE_IDX], rel=1e-10)


def test_inverse_dynamics_full_reports_multipliers():
    c = CASES[0]
    q, qd, qdd = (np.array(c[k]) for k in ("q", "qd", "qdd"))
    res = dy.inverse_dynamics_full(P3, q, qd, qdd, c["wrench"])
    M, G = dy.mass_matrix(P3, q), dy.constraint_jacobian(P3, q)
    f = dy.generalized_force(P3, res.effort, c["wrench"])
    # eq. 17 holds on all 12 rows with these multipliers
    assert np.abs(M @ qdd + dy.bias_forces(P3, q, qd) + G.T @ res.lam - f).max() <= 1e-12
    assert 1.0 <= res.cond_Gkc < 1e4 and not res.ill_conditioned


def _parallel_legs_q(beta_offsets):
    """q with all legs B_iC_i parallel: G_kc (and A) singular whatever the rest."""
    q = np.array([0.01, 0.4, 0.7, -0.02, 2.0, 0.7, 0.03, -1.8, 0.7, 0.05, 0.01, 0.3])
    q[BETA_IDX] += beta_offsets
    return q


def test_inverse_dynamics_singular_raises():
    q = _parallel_legs_q([0.0, 0.0, 0.0])
    with pytest.raises(pkm_sim.SingularConfigurationError, match="singular"):
        dy.inverse_dynamics(P3, q, np.zeros(12), np.ones(12))


def test_inverse_dynamics_ill_conditioned_flag_and_warning():
    q = _parallel_legs_q([0.0, 1e-7, -2e-7])
    res = dy.inverse_dynamics_full(P3, q, np.zeros(12), np.ones(12))
    assert res.ill_conditioned and res.cond_Gkc > 1e6
    assert np.isfinite(res.effort).all() and np.abs(res.effort).max() > 1e3
    with pytest.warns(dy.IllConditionedWarning):
        dy.inverse_dynamics(P3, q, np.zeros(12), np.ones(12))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not dy.inverse_dynamics_full(P3, q, np.zeros(12), np.ones(12), cond_threshold=1e12).ill_conditioned


def test_bad_input_names_parameter():
    with pytest.raises(ValueError, match="qdd"):
        dy.inverse_dynamics(P3, np.zeros(12), np.zeros(12), np.zeros(11))
    with pytest.raises(ValueError, match="wrench"):
        dy.inverse_dynamics(P3, np.zeros(12), np.zeros(12), np.zeros(12), wrench=(0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="pose_d"):
        dy.complete_state(P3, [0.1, 0, 0], [0, 0], [0, 0, 0], [0, 0, 0])


# --------------------------------------------------------------------------- power balance along a plan


def quintic(t: float, T: float) -> tuple[float, float, float]:
    """Rest-to-rest quintic s(t) in [0, 1] with its first two derivatives (1/s, 1/s^2)."""
    tau = min(max(t / T, 0.0), 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    return s, sd, sdd


X0 = np.array([0.150, 0.000, math.radians(25.0)])
X1 = np.array([-0.190, 0.020, math.radians(37.0)])


def planned(t, robot=P3, zeta0=(0.10, -0.05, 0.02), dzeta=(0.0, 0.0, 0.0)):
    """(q, qd, qdd) on the paper path, with zeta moving by dzeta on the same time law."""
    s, sd, sdd = quintic(t, 0.3)
    z0, dz = np.asarray(zeta0), np.asarray(dzeta)
    return dy.complete_state(robot, X0 + s * (X1 - X0), sd * (X1 - X0), sdd * (X1 - X0), z0 + s * dz, sd * dz, sdd * dz)


@pytest.mark.parametrize("t", [0.05, 0.12, 0.2, 0.27])
def test_power_balance_along_plan(t):
    """efforts . Thetadot + wrench . Xdot = dT/dt, dT/dt by central differences in time."""
    w = np.array([0.8, -1.2, 0.2])
    dz = (-0.04, 0.03, -0.02)
    q, qd, qdd = planned(t, dzeta=dz)
    effort = dy.inverse_dynamics(P3, q, qd, qdd, w)
    power = effort @ qd[ACTUATOR_IDX] + w @ qd[POSE_IDX]
    eps = 1e-6
    Tp = dy.kinetic_energy(P3, *planned(t + eps, dzeta=dz)[:2])
    Tm = dy.kinetic_energy(P3, *planned(t - eps, dzeta=dz)[:2])
    dTdt = (Tp - Tm) / (2 * eps)
    assert abs(dTdt) > 1e-2  # the check is not vacuous
    assert power == pytest.approx(dTdt, rel=1e-7, abs=1e-9)


def test_paper_path_peak_efforts_3prrr():
    """docs/model.md, reference path: zeta held at (0.10, -0.05, 0.02): peaks about 1.43 N m and 8.8 N on the move."""
    ts = np.linspace(0.0, 0.3, 301)
    eff = np.array([dy.inverse_dynamics(P3, *planned(t)) for t in ts])
    assert np.abs(eff[:, :3]).max() == pytest.approx(1.43, abs=0.01)
    assert np.abs(eff[:, 3:]).max() == pytest.approx(8.8, abs=0.1)


@pytest.mark.parametrize("name", ["3rrr", "prrr_2rrr", "2prrr_rrr"])
def test_locked_chain_reaction_is_eq20_zeta_entry(name):
    """Robots with locked sliders: eq. 20 gives the slider reactions in the zeta entries. Truth:
    the independent implementation's efforts of the reference cases, whose zeta entries of a
    locked chain are the reaction force of the locked slider (the cases' note); all six agree.
    On a plan with the locks (zetadot = 0) the reactions are non-zero and do no work."""
    robot = pkm_sim.load_robot(name)
    locked = np.flatnonzero(robot.locked)
    assert locked.size
    for c in CASES:
        q, qd, qdd = (np.array(c[k]) for k in ("q", "qd", "qdd"))
        for w, ref in (((0.0, 0.0, 0.0), c["effort"]), (c["wrench"], c["effort_with_wrench"])):
            effort = dy.inverse_dynamics(robot, q, qd, qdd, w)
            ref = np.asarray(ref)
            np.testing.assert_allclose(effort[3:][locked], ref[3:][locked], rtol=1e-12, atol=1e-12 * np.abs(ref).max())
            assert rel_err(effort, ref) <= 1e-12
    q, qd, qdd = planned(0.1, robot=robot, zeta0=(0.0, 0.0, 0.0))
    effort = dy.inverse_dynamics(robot, q, qd, qdd)
    assert np.abs(effort[3:][locked]).min() > 1e-3
    assert np.abs(qd[ZETA_IDX][locked]).max() == 0.0
