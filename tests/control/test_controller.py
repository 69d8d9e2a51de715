"""Controller: Table 3 gains, angle wrapping, locked sliders, saturation, run-time gains,
inverse-dynamics feed-forward, diagnostics, the YAML file."""
import math
from pathlib import Path

import numpy as np
import pytest

from pkm_control import Controller, ControllerConfig, load_controller_config, wrap_angle
from pkm_control.controller import STABLE_1KHZ_GAINS, THETA_SETPOINT_LIMIT, ActuatorGains
from pkm_planner import Planner, paper_path
from pkm_sim import dynamics as D
from pkm_sim import kinematics as K
from pkm_sim import load_robot
from pkm_sim.robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX

ROOT = Path(__file__).resolve().parents[2]
Z6 = np.zeros(6)


def test_wrap_angle_half_open_interval():
    a = wrap_angle(np.array([0.1, math.pi, -math.pi, 3 * math.pi, -3 * math.pi + 1e-9, 6.2]))
    np.testing.assert_allclose(a, [0.1, math.pi, math.pi, math.pi, -math.pi + 1e-9, 6.2 - 2 * math.pi], atol=1e-12)
    assert wrap_angle(0.1) == 0.1  # unchanged bit for bit inside the interval


def test_table3_proportional_response_and_angle_wrap():
    c = Controller("3prrr")
    assert c.dt == 2e-4
    sp = np.array([3.1, 0.2, 0.0, 0.01, 0.0, 0.0])
    meas = np.array([-3.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    u = c.step(sp, Z6, meas, Z6)
    e0 = 6.2 - 2 * math.pi  # -0.083 rad the short way round, not 6.2 rad
    np.testing.assert_allclose(u, [113.4 * e0, 113.4 * 0.2, 0.0, 3360.0 * 0.01, 0.0, 0.0], rtol=1e-12)
    d = c.diagnostics
    assert d.error[0] == pytest.approx(e0)
    # next step: the integral term of the first step appears (forward Euler), D acts on the velocity error
    u2 = c.step(sp, Z6, meas, np.array([0.0, 1.0, 0, 0, 0, 0]))
    assert u2[1] == pytest.approx(113.4 * 0.2 + 46.7 * 0.2 * 2e-4 - 12.3 * 1.0)
    assert c.diagnostics.d_term[1] == pytest.approx(-12.3)


def test_locked_sliders_output_zero():
    c = Controller("prrr_2rrr")
    u = c.step(np.array([0, 0, 0, 0.01, 0.01, 0.01]), np.ones(6), Z6, Z6)
    assert u[3] != 0.0 and u[4] == 0.0 and u[5] == 0.0
    assert not c.diagnostics.saturated[4]


def test_saturation_at_robot_limits_and_antiwindup():
    r = load_robot("3prrr")
    c = Controller(r)
    u = c.step(np.array([3.0, 0, 0, 0.1, 0, 0]), Z6, Z6, Z6)  # 340 N m and 336 N demanded
    assert u[0] == pytest.approx(r.rotary_effort_limit) and c.diagnostics.saturated[0]
    assert u[3] == pytest.approx(336.0) and not c.diagnostics.saturated[3]
    for _ in range(2000):
        c.step(np.array([3.0, 0, 0, 0, 0, 0]), Z6, Z6, Z6)
    # conditional integration (default) freezes the integral while saturated and pushing on
    # (without anti-windup it would reach 46.7 N m/(rad s) * 3 rad * 0.4 s = 56 N m)
    assert c.config.rotary.antiwindup_strategy == c.config.linear.antiwindup_strategy == "conditional_integration"
    assert c._pid.i_term[0] == 0.0
    cn = Controller(r, ControllerConfig(rotary=ActuatorGains(p=113.4, i=46.7, d=12.3, antiwindup_strategy="none")))
    for _ in range(2001):
        cn.step(np.array([3.0, 0, 0, 0, 0, 0]), Z6, Z6, Z6)
    assert cn._pid.i_term[0] == pytest.approx(46.7 * 3.0 * 2001 * 2e-4)


def test_run_time_gain_changes_apply_at_next_step_and_are_validated():
    c = Controller("3prrr")
    sp = np.array([0.1, 0, 0, 0, 0, 0])
    assert c.step(sp, Z6, Z6, Z6)[0] == pytest.approx(11.34)
    c.set_parameters({"rotary.p": 200.0, "rotary.i": 0.0})
    assert c.config.rotary.p == 113.4  # not yet
    c.reset()
    assert c.step(sp, Z6, Z6, Z6)[0] == pytest.approx(20.0)
    assert c.config.rotary.p == 200.0
    with pytest.raises(ValueError, match=r"rotary\.d.*-1.*>= 0"):
        c.set_parameters({"rotary.d": -1.0})
    with pytest.raises(ValueError, match=r"linear\.p.*nan"):
        c.set_parameters({"linear.p": float("nan")})
    with pytest.raises(ValueError, match="i_clamp_min.*i_clamp_max"):
        c.set_parameters({"linear": {"i_clamp_min": 5.0, "i_clamp_max": 1.0}})
    with pytest.raises(ValueError, match=r"rotary\.antiwindup_strategy.*legacy"):
        c.set_parameters({"rotary.antiwindup_strategy": "legacy"})
    with pytest.raises(ValueError, match="unknown"):
        c.set_parameters({"antiwindup": "none"})  # the node-level name of before: now per group
    with pytest.raises(ValueError, match=r"linear\.error_deadband.*-1"):
        c.set_parameters({"linear.error_deadband": -1.0})
    with pytest.raises(ValueError, match="control_period"):
        c.set_parameters({"control_period": 1e-3})
    with pytest.raises(ValueError, match="unknown"):
        c.set_parameters({"rotary.kp": 1.0})
    assert c.config.rotary.d == 12.3  # rejected changes left nothing behind
    assert c.step(sp, Z6, Z6, Z6)[0] == pytest.approx(20.0)


def test_feedforward_is_inverse_dynamics_of_the_setpoint():
    r = load_robot("prrr_2rrr")
    pl = Planner(r, paper_path(), "gradient")
    sp = pl.setpoint(0.12)
    c = Controller(r, ControllerConfig(feedforward=True))
    u = c.step_setpoint(sp, sp.position, sp.velocity)  # on the plan: PID output 0
    tau = D.inverse_dynamics(r, sp.q, sp.qd, sp.qdd)
    np.testing.assert_allclose(u[:4], tau[:4], rtol=1e-12, atol=1e-12)
    assert u[4] == 0.0 and u[5] == 0.0  # the reactions of locked sliders are not efforts
    d = c.diagnostics
    np.testing.assert_array_equal(d.p_term + d.i_term + d.d_term, 0.0)
    assert d.feedforward_ok and np.any(np.abs(d.ff_term) > 0.1)


def test_feedforward_through_the_3rrr_singularity_stays_bounded():
    """The 3RRR's plan crosses det(A) = 0 at t_c = 0.2609 s (paper-notes). The inverse dynamics
    there is an adjugate over det(A): the feed-forward grows like 1/det(A) and changes sign
    with it, while ff * det(A) stays smooth. On a perfectly tracked state (P, I, D are zero)
    the diagnostics must show that feed-forward (ok, equal to the numpy eq. 20), the output
    must be it clipped to the limits, with the clipped entries flagged; exactly at t_c there
    is no feed-forward (feedforward_ok False, 0); away from t_c it is small and passes as is."""
    r = load_robot("3rrr")
    pl = Planner(r, paper_path(), "none")
    c = Controller(r, ControllerConfig(feedforward=True))
    lim = r.effort_limits

    def det_a(t):  # det(A)/(l3^3 h) of the plan: the kinematics, not the controller
        q = pl.setpoint(t).q
        A, _ = K.jacobian_matrices(r, q[POSE_IDX], q[THETA_IDX], q[BETA_IDX], q[ZETA_IDX])
        return K.det_A_normalized(A, r)

    def step(t):
        sp = pl.setpoint(t)
        u = c.step_setpoint(sp, sp.position, sp.velocity)
        return sp, u, c.diagnostics

    ts = np.arange(0.255, 0.267, 2e-4)
    dets = np.array([det_a(t) for t in ts])
    assert np.count_nonzero(np.diff(np.sign(dets))) == 1  # one crossing on the grid, near 0.2609 s
    ffdet = []
    for t, dA in zip(ts, dets):
        sp, u, d = step(t)
        assert d.feedforward_ok, t
        np.testing.assert_allclose(d.ff_term, c.feedforward_reference(sp.q, sp.qd, sp.qdd), rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(d.p_term + d.i_term + d.d_term, 0.0)
        np.testing.assert_array_equal(u, np.clip(d.ff_term, -lim, lim))
        np.testing.assert_array_equal(d.saturated, np.abs(d.ff_term) > lim)
        ffdet.append(d.ff_term[:3] * dA)
    ffdet = np.array(ffdet)
    ff_abs = np.abs(ffdet[:, 0] / dets)
    # 1/det(A): the feed-forward reaches several times the limits beside t_c (398 N m at 0.261 s) ...
    assert ff_abs.max() > 3.0 * lim[0] and ff_abs[0] < 0.1 * lim[0] and ff_abs[-1] < 0.1 * lim[0]
    # ... while ff * det(A) goes smoothly through t_c (0.0025 N m per step; the feed-forward jumps by 1000 N m)
    assert np.abs(ffdet).min() > 0.3 and np.abs(np.diff(ffdet, axis=0)).max() < 0.01
    # at t_c itself (bisection to the last bit) G_kc is singular: no feed-forward, reported
    a, b = 0.2608, 0.2610
    for _ in range(80):
        m = 0.5 * (a + b)
        a, b = (m, b) if det_a(m) < 0.0 else (a, m)
    for t in (a, b):
        _, u, d = step(t)
        assert not d.feedforward_ok, t
        np.testing.assert_array_equal(d.ff_term, 0.0)
        np.testing.assert_array_equal(u, 0.0)
    # away from the crossing: feed-forward on, small, passed to the output unchanged
    for t in (0.05, 0.15, 0.2):
        sp, u, d = step(t)
        assert d.feedforward_ok and 0.0 < np.abs(d.ff_term).max() < 0.1 * lim[0], t
        np.testing.assert_array_equal(u, d.ff_term)
        assert not d.saturated.any()


def test_diagnostics_sum_to_output_and_records():
    c = Controller("3prrr")
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = c.step(rng.normal(0, 0.01, 6), rng.normal(0, 0.1, 6), rng.normal(0, 0.01, 6), rng.normal(0, 0.1, 6))
        d = c.diagnostics
        np.testing.assert_allclose(d.p_term + d.i_term + d.d_term + d.ff_term, u, atol=1e-12)
    recs = d.records()
    assert [x["name"] for x in recs] == ["theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3"]
    assert set(recs[0]) == {"name", "setpoint", "measured", "error", "p", "i", "d", "ff", "output", "saturated"}


def test_yaml_defaults_are_table3():
    cfg, robot = load_controller_config(ROOT / "config" / "controller.yaml")
    assert robot == "3prrr"
    assert (cfg.rotary.p, cfg.rotary.i, cfg.rotary.d) == (113.4, 46.7, 12.3)
    assert (cfg.linear.p, cfg.linear.i, cfg.linear.d) == (3360.0, 8774.0, 218.0)
    assert cfg.control_period == 2e-4 and cfg.feedforward is False
    assert cfg.to_params() == ControllerConfig().to_params()
    # round trip of the flat parameters
    assert ControllerConfig.from_params(cfg.to_params()).to_params() == cfg.to_params()
    assert STABLE_1KHZ_GAINS["rotary"].d < 12.3


def test_bad_measurements_rejected():
    c = Controller("3prrr")
    with pytest.raises(ValueError, match="measured_position"):
        c.step(Z6, Z6, np.array([0, 0, np.nan, 0, 0, 0]), Z6)
    with pytest.raises(ValueError, match="setpoint_velocity"):
        c.step(Z6, np.zeros(5), Z6, Z6)


def closed_loop_robot(dt, rotary, T=0.3):
    """The controller on the project's simulator: 3PRRR, paper path, fixed zeta, 0.2 N m on the platform."""
    from pkm_control import ActuatorGains
    from pkm_sim.simulator import Simulator

    r = load_robot("3prrr")
    pl = Planner(r, paper_path(), "fixed", strategy_params={"zeta": [0.1, -0.05, 0.02]})
    c = Controller(r, ControllerConfig(rotary=ActuatorGains(**rotary.to_dict()), control_period=dt))
    sim = Simulator(r, dt=dt)
    sp = pl.setpoint(0.0)
    s = sim.reset(sp.pose, sp.zeta, pl.branches)
    peak_u, peak_e = 0.0, 0.0
    for k in range(int(round(T / dt))):
        sp = pl.setpoint(k * dt)
        u = c.step_setpoint(sp, s.actuator_position, s.actuator_velocity)
        peak_u = max(peak_u, float(np.abs(u[:3]).max()))
        s = sim.step(u, (0.0, 0.0, 0.2))
        peak_e = max(peak_e, float(np.abs(wrap_angle(pl.setpoint(s.t).position[:3] - s.actuator_position[:3])).max()))
    return peak_u, peak_e


def test_robot_closed_loop_sampling_stability():
    from pkm_control.controller import TABLE3_ROTARY

    u5, e5 = closed_loop_robot(2e-4, TABLE3_ROTARY, T=0.15)
    assert u5 < 5.0 and e5 < 0.02  # Table 3 at 5 kHz: a few N m, errors of a few mrad
    u1, e1 = closed_loop_robot(1e-3, TABLE3_ROTARY)
    assert u1 >= 99.9  # Table 3 sampled at 1 kHz: grows until the 100 N m clamp
    ur, er = closed_loop_robot(1e-3, STABLE_1KHZ_GAINS["rotary"])
    assert ur < 5.0 and er < 0.02  # the reduced gains are stable at 1 kHz


@pytest.mark.parametrize("robot, strategy", [("3rrr", "none"), ("3prrr", "gradient"), ("prrr_2rrr", "gradient")])
def test_compiled_feedforward_equals_the_numpy_inverse_dynamics(robot, strategy):
    """The feed-forward on the compiled M, b, G against pkm_sim.dynamics.inverse_dynamics (numpy) on
    the paper path (equal to rounding)."""
    c = Controller(robot, ControllerConfig(feedforward=True))
    pl = Planner(robot, paper_path(), strategy)
    for sp in pl.setpoints(np.linspace(0.0, 0.6, 61)):
        ref = np.where(c.active, D.inverse_dynamics(c.robot, sp.q, sp.qd, sp.qdd), 0.0)
        np.testing.assert_allclose(c.feedforward(sp.q, sp.qd, sp.qdd), ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))


# ----------------------------------------------------------------------------- setpoints limited to the robot
def test_setpoints_are_limited_to_the_robot():
    robot = load_robot("3prrr")
    half = robot.stroke / 2  # the stroke of the robot description (Table 1)
    c = Controller(robot)
    xm = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    xs, vs, why = c.limit_setpoint([0.1, 0.2, 0.3, 0.5, -0.5, 0.01], [0, 0, 0, 1.0, 1.0, 1.0], xm)
    np.testing.assert_array_equal(xs, [0.1, 0.2, 0.3, half, -half, 0.01])
    np.testing.assert_array_equal(vs, [0, 0, 0, 0.0, 0.0, 1.0])
    assert "zeta_1" in why and "zeta_2" in why and "stroke" in why
    xs, vs, why = c.limit_setpoint([1e9, 0.2, 0.3, 0.0, 0.0, 0.0], np.zeros(6), xm)
    assert abs(xs[0]) <= math.pi and math.isclose(math.sin(xs[0]), math.sin(1e9), abs_tol=1e-6)
    assert "theta_1" in why and abs(1e9) > THETA_SETPOINT_LIMIT
    good = [0.1, 0.2, 0.3, 0.01, 0.0, 0.0]
    assert c.limit_setpoint(good, np.zeros(6), xm)[2] == ""
    xs, vs, why = c.limit_setpoint([math.nan] * 6, np.zeros(6), xm)
    np.testing.assert_array_equal(xs, good)  # the last valid setpoint, at rest
    np.testing.assert_array_equal(vs, np.zeros(6))
    assert "holding" in why


# ----------------------------------------------------------------------------- the answer policy
def _setpoint(s, xs, vs=Z6, names=None):
    from pkm_sim.robot import ACTUATOR_NAMES

    q = np.zeros(0)  # no planned full state
    return (s, 0, ACTUATOR_NAMES if names is None else names, np.asarray(xs, dtype=float), np.asarray(vs, dtype=float),
            Z6, q, q, q)


def test_the_answer_is_the_pid_step_of_the_limited_setpoint_and_limiting_is_said_at_its_start_and_end():
    from pkm_control.answer_policy import AnswerPolicy

    robot = load_robot("3prrr")
    policy = AnswerPolicy(Controller(robot))
    ref = Controller(robot)
    xm = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    good = [0.1, 0.2, 0.3, 0.01, 0.0, 0.0]
    for k, xs in enumerate(([0.1, 0.2, 0.3, 0.5, 0.0, 0.0], [math.nan] * 6, good, good)):
        ans = policy.answer(k, xm, Z6, _setpoint(k, xs))
        expected_xs, _, why = ref.limit_setpoint(xs, Z6, xm)
        np.testing.assert_array_equal(ans.efforts, ref.step(expected_xs, Z6, xm, Z6))
        assert ans.limited == why and ans.error == "" and ans.publish_state
    assert policy.steps == 4 and policy.setpoints_limited == 2
    said = [(level, s) for level, _, s in policy.events]
    assert said == [(1, 0), (0, 2)], policy.events  # limited from k = 0, within the limits again at k = 2
    assert "stroke" in policy.events[0][1] and "2 limited so far" in policy.events[1][1]


def test_an_unusable_setpoint_is_held_at_once_and_unknown_names_are_said_once():
    from pkm_control.answer_policy import AnswerPolicy

    policy = AnswerPolicy(Controller(load_robot("3prrr")))
    xm = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    policy.answer(0, xm, Z6, _setpoint(0, [0.1, 0.2, 0.3, 0.01, 0.0, 0.0]))
    for s in (1, 2):
        ans = policy.answer(s, xm, Z6, _setpoint(s, [0.0] * 2, [0.0] * 2, names=("theta_1", "beta_1")))
        assert ans.efforts is not None and np.all(np.isfinite(ans.efforts)) and "holding" in ans.limited
        assert ("lack actuator" in ans.unknown_names) == (s == 1)  # said the first time only


def test_one_setpoint_source_at_a_time_and_the_other_is_said_once_until_the_source_changes():
    from pkm_control.answer_policy import AnswerPolicy

    policy = AnswerPolicy(Controller(load_robot("3prrr")), "planner")
    xm = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    assert policy.takes("planner", "-", 0) and policy.sampled_setpoint(0, xm, Z6) is None
    assert not policy.takes("trajectory", "ignored", 0) and not policy.takes("trajectory", "ignored", 1)
    assert [e[1] for e in policy.events] == ["ignored"]
    policy.set_source("trajectory")
    assert not policy.takes("planner", "planner ignored", 2) and policy.takes("trajectory", "-", 2)
    sp = policy.sampled_setpoint(3, xm, Z6)  # no trajectory yet: the measured position held
    np.testing.assert_array_equal(sp[3], xm)
    assert sp[0] == 3 and sp[6].shape == (0,)
    policy.set_source("planner")
    assert not policy.takes("trajectory", "ignored again", 4)
    assert [e[1] for e in policy.events] == ["ignored", "planner ignored", "ignored again"]


def test_feedforward_without_a_planned_state_is_said_once_and_decimation_and_nan_guard():
    from pkm_control.answer_policy import AnswerPolicy

    robot = load_robot("3prrr")
    policy = AnswerPolicy(Controller(robot, ControllerConfig(feedforward=True)), state_decimation=3)
    xm = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    answers = [policy.answer(k, xm, Z6, _setpoint(k, xm)) for k in range(6)]
    assert [a.publish_state for a in answers] == [False, False, True, False, False, True]
    assert sum("feed-forward is off" in e[1] for e in policy.events) == 1
    policy.controller.step = lambda *a, **k: np.full(6, math.nan)  # a step gone wrong: zeros, said
    ans = policy.answer(6, xm, Z6, _setpoint(6, xm))
    assert np.array_equal(ans.efforts, Z6) and "non-finite" in ans.error


def test_measured_states_are_taken_by_name_and_bad_ones_ignored_with_the_reason():
    from pkm_control.answer_policy import AnswerPolicy
    from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES

    policy = AnswerPolicy(Controller(load_robot("3prrr")))
    q9 = np.arange(9.0)
    state, warning, error = policy.measured(0, JOINT_NAMES, q9, -q9)
    expected = [q9[JOINT_NAMES.index(n)] for n in ACTUATOR_NAMES]
    assert np.array_equal(state[0], expected) and np.array_equal(state[1], -np.array(expected)) and not warning
    assert policy.measured(0, JOINT_NAMES, q9[:3], q9)[1] == "joint_states without positions/velocities ignored"
    assert "non-finite" in policy.measured(0, JOINT_NAMES, np.full(9, math.nan), q9)[1]
    assert "lack actuator" in policy.measured(0, ("a", "b"), q9[:2], q9[:2])[2]
    assert policy.measured(0, ("a", "b"), q9[:2], q9[:2])[2] == ""  # said once
