"""Forward dynamics (eq. 21 and the index-1 KKT form): step equations, projections, energy, order."""
from __future__ import annotations

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim import integrators as itg

P3 = pkm_sim.load_robot("3prrr")
R3 = pkm_sim.load_robot("3rrr")
K3 = dy.model_constants(P3)


def moving_state(robot=P3, seed=0):
    """A consistent state with every joint moving (locked sliders at rest)."""
    rng = np.random.default_rng(seed)
    active = np.asarray(robot.prismatic_active, float)
    return dy.complete_state(
        robot, [0.05, 0.02, 0.3], [0.3, -0.2, 2.0], rng.normal(0, 4.0, 3),
        np.array([0.05, -0.03, 0.02]) * active, np.array([0.2, -0.3, 0.1]) * active, rng.normal(0, 2.0, 3) * active,
    )


def test_integrator_names():
    assert pkm_sim.INTEGRATORS[0] == "kkt_rk4"
    assert set(pkm_sim.INTEGRATORS) == {"kkt_rk4", "bdf1", "bdf2"}
    with pytest.raises(ValueError, match="integrator"):
        itg.make_integrator("rk45", P3)


@pytest.mark.parametrize("name", ["3prrr", "3rrr", "2prrr_rrr"])
def test_kkt_reproduces_inverse_dynamics(name):
    """Feeding the eq. 20 efforts to the index-1 forward dynamics gives back qdd; the lock
    multipliers of locked sliders equal minus the eq. 20 zeta entries (the reactions)."""
    robot = pkm_sim.load_robot(name)
    q, qd, qdd = moving_state(robot)
    w = np.array([0.3, -0.5, 0.2])
    effort = dy.inverse_dynamics(robot, q, qd, qdd, w)
    k = dy.model_constants(robot)
    a, lam = itg.kkt_accelerations(k, q, qd, dy.generalized_force(k, effort, w))
    assert np.abs(a - qdd).max() <= 1e-9 * np.abs(qdd).max()
    locked = np.flatnonzero(robot.locked)
    assert lam.shape == (6 + locked.size,)
    assert np.allclose(-lam[6:], effort[3:][locked], rtol=1e-9, atol=1e-12)


def test_forward_dynamics_regular_at_type2_singularity():
    """At det(A) = 0 the inverse dynamics is singular but the KKT matrix with the lock rows is not."""
    q = np.array([0.0, 0.4, 0.7, 0.0, 2.0, 0.7, 0.0, -1.8, 0.7, 0.05, 0.01, 0.3])  # legs parallel
    k = dy.model_constants(R3)
    with pytest.raises(pkm_sim.SingularConfigurationError):
        dy.inverse_dynamics(R3, q, np.zeros(12), np.zeros(12))
    M, Ge = dy.mass_matrix(k, q), dy.extended_constraint_jacobian(k, q)
    K = np.block([[M, Ge.T], [Ge, np.zeros((9, 9))]])
    assert np.linalg.cond(K) < 1e6
    a, lam = itg.kkt_accelerations(k, q, np.zeros(12), dy.generalized_force(k, [0.1, 0.2, 0.3, 0, 0, 0]))
    assert np.isfinite(a).all() and np.isfinite(lam).all()


def test_projections():
    q, qd, _ = moving_state()
    rng = np.random.default_rng(3)
    dq = 1e-6 * rng.normal(size=12)
    qp = itg.project_position(K3, q + dq, tol=1e-14)
    assert np.abs(dy.constraints(K3, qp)).max() <= 1e-14
    # minimum-norm in the M metric: the correction is M-orthogonal to admissible motions
    corr = qp - (q + dq)
    G = dy.constraint_jacobian(K3, q)
    null = np.linalg.svd(G)[2][6:].T  # (12, 6) basis of G n = 0
    M = dy.mass_matrix(K3, q)
    assert np.abs(null.T @ M @ corr).max() <= 1e-4 * np.abs(M @ corr).max()
    v = qd + 1e-3 * rng.normal(size=12)
    vp = itg.project_velocity(K3, q, v)
    assert np.abs(G @ vp).max() <= 1e-14
    assert dy.kinetic_energy(K3, q, vp) <= dy.kinetic_energy(K3, q, v)
    assert np.abs(itg.project_velocity(K3, q, qd) - qd).max() <= 1e-14  # admissible: unchanged


@pytest.mark.parametrize("name", ["3prrr", "3rrr"])
def test_bdf_step_jacobian_against_finite_differences(name):
    robot = pkm_sim.load_robot(name)
    q, qd, qdd = moving_state(robot, seed=1)
    bdf = itg.BDFIndex3(robot, order=2)
    h, hb = 1e-3, 1e-3 * 2.0 / 3.0
    rng = np.random.default_rng(5)
    psi_q = q - 0.9 * hb * qd + 1e-4 * rng.normal(size=12)
    psi_u = qd + 0.1 * rng.normal(size=12)
    f = dy.generalized_force(robot, rng.normal(size=6), rng.normal(size=3))
    n_c = 6 + robot.locked.sum()
    z = np.concatenate([q + h * qd, hb**2 * rng.normal(0, 5.0, n_c)])
    F, cache = bdf.step_residual(z, psi_q, psi_u, hb, f)
    J = bdf.step_jacobian(z, psi_q, psi_u, hb, cache)
    eps = 1e-7
    Jfd = np.empty_like(J)
    for j in range(z.size):
        dz = np.zeros_like(z)
        dz[j] = eps
        r_plus = bdf.step_residual(z + dz, psi_q, psi_u, hb, f)[0]
        Jfd[:, j] = (r_plus - bdf.step_residual(z - dz, psi_q, psi_u, hb, f)[0]) / (2 * eps)
    assert np.abs(J - Jfd).max() <= 1e-8 * np.abs(J).max()


def test_dogleg_converges_from_a_poor_guess():
    """The trust region brings Newton home from a guess far outside the quadratic basin."""
    q, qd, _ = moving_state()
    bdf = itg.BDFIndex3(P3, order=1, max_iterations=60)
    h = 1e-3
    f = np.zeros(12)
    s = bdf.initial_state(q, qd, f, h)
    good = bdf.step(0.0, h, s, lambda t: f)
    z0 = np.concatenate([q + 0.3 * np.sin(np.arange(12.0)), np.zeros(6)])  # 0.3 rad/m off
    z, iters = bdf._dogleg(z0, q, qd, h, f, 0.0)
    # a root of the BDF1 step equations (history q, qd; h beta0 = h), not merely an assembled pose
    F, _ = bdf.step_residual(z, q, qd, h, f)
    assert np.abs(bdf._row_scale * F).max() <= bdf.ftol
    assert np.abs(z[:12] - good.q).max() <= 1e-10  # the same root as the step from its predictor
    assert iters > 3


def free_run(name, integrator, h, T, **opts):
    k = dy.model_constants(pkm_sim.load_robot(name))
    q, qd, _ = moving_state(k.robot)
    integ = itg.make_integrator(integrator, k, **opts)
    f = np.zeros(12)
    s = integ.initial_state(q, qd, f, h)
    worst_g = worst_v = 0.0
    for n in range(int(round(T / h))):
        s = integ.step(n * h, h, s, lambda t: f, held=True)
        worst_g = max(worst_g, np.abs(dy.extended_constraints(k, s.q)).max())
        worst_v = max(worst_v, np.abs(dy.extended_constraint_jacobian(k, s.q) @ s.qd).max())
    return s, dy.kinetic_energy(k, q, qd), dy.kinetic_energy(k, s.q, s.qd), worst_g, worst_v


@pytest.mark.parametrize("name", ["3prrr", "3rrr"])
def test_energy_conserved_kkt_rk4(name):
    """Zero efforts, no wrench, 1 s of free motion at h = 1 ms: |dT/T| <= 1e-6, constraints at round-off."""
    s, T0, T1, worst_g, worst_v = free_run(name, "kkt_rk4", 1e-3, 1.0)
    assert T0 > 0.05
    assert abs(T1 - T0) / T0 <= 1e-6
    assert worst_g <= 1e-12 and worst_v <= 1e-12


def test_energy_bdf2_dissipates_slightly():
    """BDF2 is dissipative: the drift over 1 s at 1 ms is small and negative. Its numerical damping
    of a mode of frequency w is O((w h)^4) per step, O(w^4 h^3) per second: doubling h multiplies
    the drift by about 2^3 = 8."""
    drifts = []
    for h in (1e-3, 2e-3):
        s, T0, T1, worst_g, _ = free_run("3prrr", "bdf2", h, 1.0)
        drifts.append((T1 - T0) / T0)
        assert worst_g <= 1e-12
    assert -1.1e-4 <= drifts[0] <= -2.7e-5
    assert 6.0 <= drifts[1] / drifts[0] <= 10.0


@pytest.mark.parametrize("integrator, order", [("kkt_rk4", 4), ("bdf2", 2), ("bdf1", 1)])
def test_convergence_order(integrator, order):
    """Halving the step divides the error at t = 0.1 s by about 2^order."""
    ref, *_ = free_run("3prrr", "kkt_rk4", 2.5e-4, 0.1)
    errs = [np.abs(free_run("3prrr", integrator, h, 0.1)[0].q - ref.q).max() for h in (4e-3, 2e-3)]
    rate = np.log2(errs[0] / errs[1])
    assert order - 0.4 <= rate <= order + 0.6, (errs, rate)


def test_bdf2_history_shift_restores_second_order_under_zero_order_hold():
    """Efforts jumping every step: with the history shift BDF2 stays second order; the textbook
    stencil across the jumps is first order and much less accurate."""
    k = K3
    q, qd, _ = moving_state()

    def run(h, shift):
        integ = itg.BDFIndex3(k, order=2, history_shift=shift)
        s = integ.initial_state(q, qd, np.zeros(12), h)
        for n in range(int(round(0.08 / h))):
            f = dy.generalized_force(k, 0.5 * np.sin(60.0 * (n + 0.5) * h + np.arange(6)))
            s = integ.step(n * h, h, s, lambda t, f=f: f, held=True)
        return s.q

    def exact(h):  # the same held efforts, RK4 with 8 substeps
        integ = itg.KKTRungeKutta4(k)
        s = integ.initial_state(q, qd, np.zeros(12), h / 8)
        for n in range(int(round(0.08 / h))):
            f = dy.generalized_force(k, 0.5 * np.sin(60.0 * (n + 0.5) * h + np.arange(6)))
            for m in range(8):
                s = integ.step(n * h + m * h / 8, h / 8, s, lambda t, f=f: f)
        return s.q

    e_shift = [np.abs(run(h, True) - exact(h)).max() for h in (2e-3, 1e-3)]
    e_plain = np.abs(run(1e-3, False) - exact(1e-3)).max()
    assert np.log2(e_shift[0] / e_shift[1]) > 1.6
    assert e_plain > 5 * e_shift[1]
