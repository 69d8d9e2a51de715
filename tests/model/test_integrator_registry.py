"""The integrator contract and registry (pkm_sim.integrators.Integrator, register_integrator)."""
from __future__ import annotations

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim import integrators as itg

P3 = pkm_sim.load_robot("3prrr")
X0, ZETA = [0.0, 0.0, 0.0], [0.05, -0.03, 0.02]
EFFORT = np.array([0.3, -0.2, 0.1, 2.0, -1.0, 0.5])


def test_registry_lists_the_public_names_default_first():
    assert itg.integrator_names() == pkm_sim.INTEGRATORS == ("kkt_rk4", "bdf2", "bdf1")
    assert all(issubclass(cls, itg.Integrator) and cls.name == name for name, cls in itg.METHODS.items())
    assert [itg.METHODS[n].order for n in pkm_sim.INTEGRATORS] == [4, 2, 1]


@pytest.mark.parametrize("bad", ["rk45", "", None, 3])
def test_unknown_name_lists_the_valid_ones(bad):
    with pytest.raises(ValueError, match=r"integrator: expected one of \['kkt_rk4', 'bdf2', 'bdf1'\]"):
        itg.make_integrator(bad, P3)
    with pytest.raises(ValueError, match=r"integrator: expected one of \['kkt_rk4', 'bdf2', 'bdf1'\]"):
        pkm_sim.Simulator(P3, integrator=bad, backend="numpy")


@pytest.mark.parametrize("name,option,value", [
    ("kkt_rk4", "projection_tol", 0.0), ("kkt_rk4", "projection_tol", float("nan")),
    ("kkt_rk4", "max_projection_iterations", -1), ("bdf2", "ftol", -1e-13), ("bdf2", "xtol", float("inf")),
    ("bdf1", "max_iterations", 0), ("bdf2", "initial_radius", 0.0), ("bdf2", "max_iterations", 2.5),
])
def test_bad_option_names_itself_and_its_value(name, option, value):
    with pytest.raises(ValueError, match=rf"^{option}: expected .*got {value!r}$"):
        itg.make_integrator(name, P3, **{option: value})


def test_a_family_member_is_its_family_with_the_order_as_data():
    """BDF2 and BDF1 are BDFIndex3 with the order fixed: the same step bit for bit."""
    k = dy.model_constants(P3)
    q, qd, _ = dy.complete_state(k, [0.05, 0.02, 0.3], [0.3, -0.2, 2.0], [0, 0, 0], ZETA, [0.2, -0.3, 0.1], [0, 0, 0])
    f = dy.generalized_force(k, EFFORT)
    for order, member in ((2, itg.BDF2), (1, itg.BDF1)):
        a, b = itg.BDFIndex3(k, order=order), itg.make_integrator(f"bdf{order}", k)
        assert type(b) is member and b.order == order and b.name == f"bdf{order}"
        sa, sb = a.initial_state(q, qd, f, 1e-3), b.initial_state(q, qd, f, 1e-3)
        for _ in range(3):
            sa, sb = a.step(0.0, 1e-3, sa, lambda t: f), b.step(0.0, 1e-3, sb, lambda t: f)
        assert np.array_equal(sa.q, sb.q) and np.array_equal(sa.lam, sb.lam)


def test_a_registered_method_is_usable_by_name_in_the_simulator():
    """One place to add a method: a class with the decorator.  Here semi-implicit Euler on the
    KKT form, whose first step from rest is checked by hand: qd1 = h qdd0, q1 = q0 + h qd1
    (then projected back onto g = 0, a change of O(h^2) only)."""

    class SemiImplicitEuler(itg.Integrator):
        order = 1

        def __init__(self, robot):
            self.k = dy.model_constants(robot)

        def initial_state(self, q, qd, f0, h):
            qdd, lam = itg.kkt_accelerations(self.k, q, qd, f0)
            return itg.IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, f_last=f0)

        def step(self, t, h, s, force, *, held=False):
            qdd, _ = itg.kkt_accelerations(self.k, s.q, s.qd, force(t))
            qd = s.qd + h * qdd
            q = itg.project_position(self.k, s.q + h * qd)
            qd = itg.project_velocity(self.k, q, qd)
            qdd, lam = itg.kkt_accelerations(self.k, q, qd, force(t + h))
            return itg.IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, f_last=force(t + h))

    itg.register_integrator("test_euler")(SemiImplicitEuler)
    try:
        assert itg.integrator_names()[-1] == "test_euler" and SemiImplicitEuler.name == "test_euler"
        with pytest.raises(ValueError, match="already registered"):
            itg.register_integrator("test_euler")(itg.KKTRungeKutta4)
        sim = pkm_sim.Simulator(P3, dt=1e-4, integrator="test_euler", backend="numpy")
        s0 = sim.reset(X0, ZETA)
        s1 = sim.step(EFFORT)
        h, k = 1e-4, dy.model_constants(P3)
        a0 = itg.kkt_accelerations(k, s0.q, s0.qd, dy.generalized_force(k, EFFORT))[0]
        assert np.allclose(s1.qd, h * a0, rtol=1e-6, atol=1e-9)
        assert np.allclose(s1.q, s0.q + h * h * a0, rtol=0, atol=1e-9)
        assert s1.constraint_residual <= 1e-13
    finally:
        del itg.METHODS["test_euler"]
    assert itg.integrator_names() == pkm_sim.INTEGRATORS
    with pytest.raises(TypeError, match="Integrator subclass"):
        itg.register_integrator("x")(dict)
