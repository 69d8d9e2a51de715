"""pkm_sim.Simulator: API, input checks, failure handling, feed-forward round trip, the 3RRR singularity."""
from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import pkm_sim
from pkm_sim import dynamics as dy
from pkm_sim.robot import ACTUATOR_IDX, POSE_IDX

P3 = pkm_sim.load_robot("3prrr")
R3 = pkm_sim.load_robot("3rrr")
X0 = np.array([0.150, 0.000, math.radians(25.0)])
X1 = np.array([-0.190, 0.020, math.radians(37.0)])
ZETA_P = (0.10, -0.05, 0.02)
T_MOVE = 0.3


def quintic(t: float, T: float = T_MOVE) -> tuple[float, float, float]:
    """Rest-to-rest quintic s(t) in [0, 1] with its first two derivatives (1/s, 1/s^2)."""
    tau = min(max(t / T, 0.0), 1.0)
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T,
            (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2)


def plan(robot, zeta, t):
    s, sd, sdd = quintic(t)
    return dy.complete_state(robot, X0 + s * (X1 - X0), sd * (X1 - X0), sdd * (X1 - X0), zeta)


def feedforward(robot, zeta):
    """Inverse-dynamics efforts of the plan as a function of time (N m, N)."""
    def effort(t: float) -> np.ndarray:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", dy.IllConditionedWarning)
            return dy.inverse_dynamics(robot, *plan(robot, zeta, t))
    return effort


# --------------------------------------------------------------------------- API


@pytest.mark.parametrize("integrator", pkm_sim.INTEGRATORS)
def test_reset_and_step_api(integrator):
    sim = pkm_sim.Simulator(P3, dt=1e-3, integrator=integrator)
    s0 = sim.reset(X0, ZETA_P, branches=(1, 1, 1))
    assert s0.t == 0.0 and sim.t == 0.0 and sim.state is s0
    assert np.allclose(s0.pose, X0) and np.allclose(s0.zeta, ZETA_P)
    assert np.abs(s0.qd).max() == 0.0 and s0.constraint_residual <= 1e-14
    effort = np.array([0.2, -0.1, 0.05, 1.0, -2.0, 0.5])
    s1 = sim.step(effort, wrench=(0.0, 0.0, 0.2))
    assert s1.t == pytest.approx(1e-3) and sim.state is s1
    for name, shape in [("q", (12,)), ("qd", (12,)), ("qdd", (12,)), ("lam", (6,)), ("pose", (3,)),
                        ("actuator_position", (6,)), ("actuator_velocity", (6,)), ("effort", (6,)), ("wrench", (3,))]:
        a = getattr(s1, name)
        assert a.shape == shape and np.isfinite(a).all(), name
    assert np.array_equal(s1.actuator_position, s1.q[ACTUATOR_IDX])
    assert np.array_equal(s1.effort, effort) and s1.wrench.tolist() == [0.0, 0.0, 0.2]
    assert s1.q.flags.writeable is False
    with pytest.raises(dataclasses.FrozenInstanceError):
        s1.t = 5.0  # frozen
    assert s1.det_A_normalized == pytest.approx(s0.det_A_normalized, abs=1e-3)
    assert s1.type2_margin == pytest.approx(abs(s1.det_A_normalized))
    assert s1.constraint_residual <= 1e-12
    assert (s1.newton_iterations > 0) == integrator.startswith("bdf")
    effort[0] = 99.0  # the state holds a copy
    assert s1.effort[0] == 0.2
    assert pkm_sim.Simulator("3prrr").integrator_name == "kkt_rk4"


def test_locked_zeta_efforts_ignored():
    runs = []
    for zeta_effort in (0.0, 500.0):
        sim = pkm_sim.Simulator(R3, dt=1e-3)
        sim.reset(X0)
        for _ in range(5):
            st = sim.step([0.1, 0.2, -0.1, zeta_effort, -zeta_effort, zeta_effort])
        runs.append(st)
    assert np.array_equal(runs[0].q, runs[1].q)
    assert runs[1].effort[3:].tolist() == [0.0, 0.0, 0.0]
    assert np.abs(runs[0].zeta).max() <= 1e-15 and runs[0].lam.shape == (9,)


def test_substeps_equal_finer_periods():
    effort = np.array([0.3, -0.2, 0.1, 2.0, -1.0, 0.5])
    a = pkm_sim.Simulator(P3, dt=2e-3, substeps=4)
    b = pkm_sim.Simulator(P3, dt=5e-4)
    a.reset(X0, ZETA_P)
    b.reset(X0, ZETA_P)
    for _ in range(3):
        sa = a.step(effort)
        for _ in range(4):
            sb = b.step(effort)
    assert sa.t == pytest.approx(sb.t) and np.abs(sa.q - sb.q).max() <= 1e-14


def test_reset_with_velocity_is_consistent():
    sim = pkm_sim.Simulator(P3)
    s = sim.reset(X0, ZETA_P, pose_rate=(0.1, -0.2, 1.0), zeta_rate=(0.05, 0.0, -0.1), t=2.0)
    assert s.t == 2.0 and s.velocity_residual <= 1e-14
    assert np.allclose(s.pose_velocity, [0.1, -0.2, 1.0])
    with pytest.raises(ValueError, match="zeta_rate"):
        pkm_sim.Simulator(R3).reset(X0, zeta_rate=(0.1, 0.0, 0.0))


def test_input_validation_names_the_parameter():
    with pytest.raises(ValueError, match="dt"):
        pkm_sim.Simulator(P3, dt=0.0)
    with pytest.raises(ValueError, match="substeps"):
        pkm_sim.Simulator(P3, substeps=0)
    with pytest.raises(ValueError, match="integrator"):
        pkm_sim.Simulator(P3, integrator="euler")
    sim = pkm_sim.Simulator(P3)
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros(6))
    s0 = sim.reset(X0, ZETA_P)
    with pytest.raises(ValueError, match="effort"):
        sim.step(np.zeros(5))
    with pytest.raises(ValueError, match="effort"):
        sim.step([0.0, math.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="wrench"):
        sim.step(np.zeros(6), wrench=(0.0, math.inf, 0.0))
    with pytest.raises(ValueError, match="effort"):
        sim.step(lambda t: np.full(6, math.nan))  # a callable is checked at every evaluation
    assert sim.state is s0
    with pytest.raises(pkm_sim.UnreachablePoseError):
        sim.reset([1.0, 0.0, 0.0], ZETA_P)


@pytest.mark.parametrize("integrator", ["bdf2", "kkt_rk4"])
def test_failed_step_keeps_last_good_state(integrator):
    opts = ({"max_iterations": 1, "ftol": 1e-16} if integrator == "bdf2"
            else {"max_projection_iterations": 0, "projection_tol": 1e-30})
    sim = pkm_sim.Simulator(P3, integrator=integrator, **opts)
    s0 = sim.reset(X0, ZETA_P)
    with pytest.raises(pkm_sim.ConvergenceError, match="state is left at t = 0"):
        sim.step([5.0, -5.0, 5.0, 50.0, -50.0, 50.0])
    assert sim.state is s0 and sim.t == 0.0


@pytest.mark.parametrize("integrator", ["bdf2", "kkt_rk4"])
def test_set_state_restores_exactly(integrator):
    effort = np.array([0.3, -0.2, 0.1, 2.0, -1.0, 0.5])
    sim = pkm_sim.Simulator(P3, integrator=integrator)
    sim.reset(X0, ZETA_P)
    for _ in range(5):
        sim.step(effort)
    saved = sim.state
    later = [sim.step(effort * (1 + 0.1 * n)).q for n in range(4)]
    sim.set_state(saved)
    assert sim.t == saved.t
    again = [sim.step(effort * (1 + 0.1 * n)).q for n in range(4)]
    assert all(np.array_equal(a, b) for a, b in zip(later, again))
    with pytest.raises(ValueError, match="state"):
        pkm_sim.Simulator(R3).set_state(saved)


def test_callable_wrench_time_dependent():
    """A moment switched on at t = 2 ms: the first two periods equal those without it."""
    a, b = pkm_sim.Simulator(P3), pkm_sim.Simulator(P3)
    a.reset(X0, ZETA_P)
    b.reset(X0, ZETA_P)
    for _ in range(2):
        sa, sb = a.step(np.zeros(6), wrench=lambda t: (0.0, 0.0, 0.2 if t > 2e-3 + 1e-12 else 0.0)), b.step(np.zeros(6))
    assert np.array_equal(sa.q, sb.q)
    sa = a.step(np.zeros(6), wrench=lambda t: (0.0, 0.0, 0.2 if t > 2e-3 + 1e-12 else 0.0))
    sb = b.step(np.zeros(6))
    assert sa.pose[2] > sb.pose[2] and sa.wrench[2] == 0.2


# --------------------------------------------------------------------------- round trip and singularity


def test_round_trip_feedforward_3prrr():
    """Inverse-dynamics efforts of the paper path, fed forward open loop at the integrator's
    stage times, reproduce the planned pose to <= 1e-6 m over the 0.3 s move."""
    zeta = ZETA_P
    sim = pkm_sim.Simulator(P3, dt=2e-3)
    sim.reset(X0, zeta)
    effort = feedforward(P3, zeta)
    worst = 0.0
    while sim.t < T_MOVE - 1e-9:
        st = sim.step(effort)
        worst = max(worst, np.abs(st.pose[:2] - plan(P3, zeta, st.t)[0][POSE_IDX][:2]).max())
    assert st.t == pytest.approx(T_MOVE)
    assert np.abs(st.pose[:2] - X1[:2]).max() <= 1e-6
    assert worst <= 1e-6
    assert abs(st.pose[2] - X1[2]) <= 1e-5  # rad
    assert np.abs(st.qd).max() <= 1e-4  # arrives at rest


@pytest.mark.parametrize("integrator", ["kkt_rk4", "bdf2"])
def test_3rrr_through_type2_singularity(integrator):
    """3RRR, zeta = 0, the paper path with its inverse-dynamics efforts (held per 1 ms period,
    sampled at mid-period) through t = 0.45 s: the run completes, the constraints hold, the
    state crosses det(A) = 0 near t = 0.26 s."""
    dt = 1e-3
    sim = pkm_sim.Simulator(R3, dt=dt, integrator=integrator)
    sim.reset(X0)
    effort = feedforward(R3, (0.0, 0.0, 0.0))
    states = [sim.step(effort(sim.t + 0.5 * dt)) for _ in range(450)]
    assert states[-1].t == pytest.approx(0.45)
    assert max(s.constraint_residual for s in states) <= 1e-12
    det = np.array([s.det_A_normalized for s in states])
    t = np.array([s.t for s in states])
    assert det[0] < -1.0 and det[-1] > 0.1
    crossings = t[np.flatnonzero(np.diff(np.sign(det)) != 0)]
    assert len(crossings) == 1 and 0.25 <= crossings[0] <= 0.27
    assert min(s.type2_margin for s in states) < 0.02
    assert max(np.abs(s.effort[:3]).max() for s in states) > 50.0  # the torque spike was fed through
    assert all(np.isfinite(s.q).all() and np.isfinite(s.qd).all() for s in states)
