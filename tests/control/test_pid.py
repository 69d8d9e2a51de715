"""VectorPid: step responses against hand-computed values, clamps, anti-windup, filter,
and closed-loop stability of a sampled PID on a 1-DOF inertia (exact ZOH plant)."""
import math

import numpy as np
import pytest

from pkm_control.pid import PidGains, VectorPid


def pid(dt=0.1, antiwindup="none", **g):
    return VectorPid(PidGains.uniform(1, antiwindup_strategy=antiwindup, **g), dt)


def run(c, errors, error_dot=None):
    out = []
    for k, e in enumerate(errors):
        ed = None if error_dot is None else np.array([error_dot[k]])
        out.append(float(c.compute(np.array([e]), ed)[0]))
    return out


def test_constant_error_step_response_hand_computed():
    # u_k = p e + i_term_{k-1} + d * 0, i_term_k = i_term_{k-1} + dt i e
    c = pid(p=2.0, i=3.0, d=0.5)
    assert run(c, [1.0] * 4) == pytest.approx([2.0, 2.3, 2.6, 2.9])
    assert float(c.i_term[0]) == pytest.approx(1.2)


def test_ramp_error_backward_difference_no_kick():
    # first call: derivative 0 (no kick); then d (e_k - e_{k-1}) / dt = 0.5 * 10 = 5
    c = pid(p=2.0, i=3.0, d=0.5)
    assert run(c, [0.0, 1.0, 2.0]) == pytest.approx([0.0, 2.0 + 5.0, 4.0 + 0.3 + 5.0])
    c.reset()
    assert run(c, [1.0, 1.0]) == pytest.approx([2.0, 2.3])  # no derivative kick after reset either


def test_derivative_filter_first_order():
    # Tf = dt -> a = 1/2: y = 0, 1, 1.5, 1.75 for a rate step to 2 (y_0 = r_0 = 0)
    c = pid(d=1.0, derivative_filter_time_constant=0.1)
    assert run(c, [0.0] * 4, error_dot=[0.0, 2.0, 2.0, 2.0]) == pytest.approx([0.0, 1.0, 1.5, 1.75])


def test_integral_clamp():
    c = pid(p=2.0, i=3.0, i_clamp_min=-0.5, i_clamp_max=0.5)
    assert run(c, [1.0] * 4) == pytest.approx([2.0, 2.3, 2.5, 2.5])
    assert run(c, [-1.0] * 2) == pytest.approx([-2.0 + 0.5, -2.0 + 0.2])


def test_output_clamp_and_windup_none():
    c = pid(p=2.0, i=3.0, u_clamp_min=-2.5, u_clamp_max=2.5)
    assert run(c, [1.0] * 4) == pytest.approx([2.0, 2.3, 2.5, 2.5])
    assert c.saturated[0]
    assert float(c.i_term[0]) == pytest.approx(1.2)  # winds up: 4 * 0.3


def test_back_calculation_hand_computed():
    # d = 0 -> T_t = p / i = 2/3 s; i_term += dt (i e + (u - u_unsat) / T_t)
    c = pid(p=2.0, i=3.0, u_clamp_min=-2.5, u_clamp_max=2.5, antiwindup="back_calculation")
    assert run(c, [1.0] * 4) == pytest.approx([2.0, 2.3, 2.5, 2.5])
    i2 = 0.6 + 0.1 * (3.0 + (2.5 - 2.6) * 1.5)
    i3 = i2 + 0.1 * (3.0 + (2.5 - (2.0 + i2)) * 1.5)
    assert float(c.i_term[0]) == pytest.approx(i3)
    # steady state of the tracking loop: i e = (u_unsat - u) / T_t -> u_unsat = 2.5 + 2
    for _ in range(500):
        c.compute(np.array([1.0]))
    assert float(c.u_unsat[0]) == pytest.approx(4.5, rel=1e-6)
    # explicit T_t and control_toolbox's default sqrt(d / i) when d > 0
    g = PidGains.uniform(1, p=2.0, i=8.0, d=0.5, antiwindup_strategy="back_calculation")
    assert g.effective_tracking_time_constant()[0] == pytest.approx(0.25)
    g = PidGains.uniform(1, p=2.0, i=8.0, d=0.5, tracking_time_constant=0.7, antiwindup_strategy="back_calculation")
    assert g.effective_tracking_time_constant()[0] == 0.7


def test_conditional_integration_freezes_only_when_pushing_into_saturation():
    c = pid(p=2.0, i=3.0, u_clamp_min=-2.5, u_clamp_max=2.5, antiwindup="conditional_integration")
    assert run(c, [1.0] * 5) == pytest.approx([2.0, 2.3, 2.5, 2.5, 2.5])
    assert float(c.i_term[0]) == pytest.approx(0.6)  # frozen from the saturated step on
    # error reverses: not saturated, integrates again
    assert run(c, [-1.0]) == pytest.approx([-2.0 + 0.6])
    assert float(c.i_term[0]) == pytest.approx(0.3)


@pytest.mark.parametrize("strategy", ["none", "back_calculation", "conditional_integration"])
def test_error_deadband_holds_the_integral_of_small_errors(strategy):
    """|e| < error_deadband: no integration (control_toolbox), P and D unchanged; |e| >= it: as without."""
    c = pid(p=2.0, i=3.0, d=0.5, error_deadband=0.05, antiwindup=strategy)
    ref = pid(p=2.0, i=3.0, d=0.5, antiwindup=strategy)
    small = [0.04, -0.049, 0.03]
    out = run(c, small)
    assert float(c.i_term[0]) == 0.0  # hand-computed: nothing integrated
    # the output is P + D alone: p e_k + d (e_k - e_{k-1}) / dt (first step: no derivative)
    assert out == pytest.approx([2.0 * 0.04, 2.0 * -0.049 + 0.5 * (-0.089 / 0.1), 2.0 * 0.03 + 0.5 * (0.079 / 0.1)])
    # errors at or above the band integrate as without a deadband: i_term = dt i e per step
    run(c, [0.05, 0.2])
    assert float(c.i_term[0]) == pytest.approx(0.1 * 3.0 * (0.05 + 0.2))
    run(ref, small)
    assert float(ref.i_term[0]) == pytest.approx(0.1 * 3.0 * sum(small))


def test_strategies_per_channel_are_each_their_own():
    """Two channels with different strategies give what each gives alone (rotary vs linear groups)."""
    kw = dict(p=2.0, i=3.0, u_clamp_min=-2.5, u_clamp_max=2.5)
    g = PidGains.uniform(2, **kw)
    g.antiwindup_strategy = ("none", "conditional_integration")
    both = VectorPid(g, 0.1)
    a, b = pid(antiwindup="none", **kw), pid(antiwindup="conditional_integration", **kw)
    for e in [1.0] * 6 + [-1.0] * 3:
        u = both.compute(np.array([e, e]))
        assert u[0] == a.compute(np.array([e]))[0] and u[1] == b.compute(np.array([e]))[0]
    assert both.i_term[0] == a.i_term[0] and both.i_term[1] == b.i_term[0] and a.i_term[0] != b.i_term[0]


@pytest.mark.parametrize("strategy, max_steps", [("none", None), ("back_calculation", 3), ("conditional_integration", 3)])
def test_antiwindup_recovery(strategy, max_steps):
    """After 100 saturated steps, the error reverses: steps until the output leaves +u_max."""
    c = pid(p=2.0, i=3.0, u_clamp_min=-2.5, u_clamp_max=2.5, antiwindup=strategy)
    run(c, [1.0] * 100)
    n = 0
    while c.compute(np.array([-0.2]))[0] >= 2.5 - 1e-12:
        n += 1
        assert n < 1000
    if max_steps is None:
        assert n > 20  # wound up: i_term = 30, drains at 0.06 per step
    else:
        assert n <= max_steps


def test_gains_applied_at_next_step_and_validated():
    c = pid(p=1.0)
    assert run(c, [1.0]) == [1.0]
    c.set_gains(PidGains.uniform(1, p=5.0))
    assert float(c.gains.p[0]) == 1.0  # not yet
    assert run(c, [1.0]) == [5.0]
    bad = PidGains.uniform(1, p=1.0)
    bad.p = np.array([-1.0])
    with pytest.raises(ValueError, match=r"channel\[0\]\.p.*-1.*>= 0"):
        c.set_gains(bad)
    with pytest.raises(ValueError, match="i_clamp_min.*i_clamp_max"):
        PidGains.uniform(1, i_clamp_min=1.0, i_clamp_max=0.0)
    with pytest.raises(ValueError, match=r"channel\[0\]\.antiwindup_strategy.*legacy.*back_calculation"):
        PidGains.uniform(1, antiwindup_strategy="legacy")
    with pytest.raises(ValueError, match=r"error_deadband.*-0\.1.*>= 0"):
        PidGains.uniform(1, error_deadband=-0.1)
    with pytest.raises(ValueError, match="d.*nan"):
        PidGains.uniform(1, d=float("nan"))
    with pytest.raises(ValueError, match="dt"):
        VectorPid(PidGains.uniform(1), 0.0)
    with pytest.raises(ValueError, match="error"):
        c.compute(np.array([float("nan")]))


def test_vectorised_channels_independent():
    g = PidGains.uniform(3, p=1.0)
    g.p = np.array([1.0, 2.0, 3.0])
    c = VectorPid(g, 0.01)
    np.testing.assert_allclose(c.compute(np.array([1.0, 1.0, -1.0])), [1.0, 2.0, -3.0])


# --- closed loop on a 1-DOF inertia J, exact zero-order-hold plant ------------------------
J_ROT = 5e-3  # kg m^2: the lightest rotary mode of the robots (no rotor inertia)


def closed_loop(dt, p, i, d, derivative="velocity", T=0.3, x_set=0.01, J=J_ROT):
    """Peak |error| in the last third of T and overall, for a setpoint step of x_set (rad)."""
    c = VectorPid(PidGains.uniform(1, p=p, i=i, d=d), dt)
    x = v = 0.0
    n = int(round(T / dt))
    errs = np.empty(n)
    for k in range(n):
        e = x_set - x
        errs[k] = e
        u = c.compute(np.array([e]), np.array([-v]) if derivative == "velocity" else None)[0]
        # exact integration of J x'' = u over one period with u held
        x += dt * v + 0.5 * dt * dt * u / J
        v += dt * u / J
        if not math.isfinite(x) or abs(x) > 1e6:
            return math.inf, math.inf
    return float(np.max(np.abs(errs[2 * n // 3:]))), float(np.max(np.abs(errs)))


@pytest.mark.parametrize("derivative", ["velocity", "difference"])
def test_table3_rotary_stable_at_5khz(derivative):
    late, peak = closed_loop(2e-4, 113.4, 46.7, 12.3, derivative)
    assert peak <= 0.01 + 1e-12  # overdamped: no overshoot beyond the step
    assert late < 0.01 * 0.25  # decays (slow pole near P / D = 9 1/s)


@pytest.mark.parametrize("derivative", ["velocity", "difference"])
def test_table3_rotary_unstable_at_1khz(derivative):
    late, _ = closed_loop(1e-3, 113.4, 46.7, 12.3, derivative)
    assert late > 1.0  # grows from a 0.01 rad step (or diverges)


@pytest.mark.parametrize("derivative", ["velocity", "difference"])
@pytest.mark.parametrize("J", [3e-3, 5e-3, 5e-2])
def test_reduced_gains_stable_at_1khz(derivative, J):
    from pkm_control.controller import STABLE_1KHZ_GAINS

    g = STABLE_1KHZ_GAINS["rotary"]
    late, peak = closed_loop(1e-3, g.p, g.i, g.d, derivative, T=0.6, J=J)
    assert math.isfinite(peak) and peak < 0.02
    assert late < 0.01 * 0.25


def test_table3_linear_stable_at_1khz_on_carriage():
    late, peak = closed_loop(1e-3, 3360.0, 8774.0, 218.0, J=0.6, x_set=0.001)
    assert math.isfinite(peak) and late < 0.001 * 0.25
