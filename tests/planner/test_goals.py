"""The ROS-free goal core (pkm_planner.moves, pkm_planner.goals) and the controller's trajectory input
(pkm_control.trajectory_input), without rclpy.

Truths: the initial and end conditions a move must meet (checked by value and by finite
differences), the limits it must keep (on a grid denser than the planner's), forward kinematics
against inverse kinematics, det A from pkm_sim.kinematics, a plan evaluated without the goal, and
joint_trajectory_controller's boundary conditions for each kind of segment.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pkm_control.trajectory_input import ActuatorTrajectory, TrajectoryFollower, TrajectoryRejected, interpolate
from pkm_planner import goal_types as GT
from pkm_planner import goals as G
from pkm_planner.moves import MoveLimits, goal_path, move_duration, plan_problem, stop_path
from pkm_planner.redundancy import make_strategy
from pkm_planner.setpoints import GridSetpoints, Planner
from pkm_planner.trajectory import PosePath, paper_path
from pkm_sim import kinematics as K
from pkm_sim.robot import ACTUATOR_NAMES, PAPER_END, PAPER_START, load_robot

DT_NS = 200_000
LIM = MoveLimits()


def _peaks(path: PosePath, t0: float, t1: float, n: int = 4001) -> np.ndarray:
    _, Xd, Xdd = path.sample(np.linspace(t0, t1, n))
    return np.array([np.hypot(Xd[:, 0], Xd[:, 1]).max(), np.hypot(Xdd[:, 0], Xdd[:, 1]).max(),
                     np.abs(Xd[:, 2]).max(), np.abs(Xdd[:, 2]).max()])


def _limits(lim: MoveLimits) -> np.ndarray:
    return np.array([lim.linear_speed, lim.linear_acceleration, lim.angular_speed, lim.angular_acceleration])


# ----------------------------------------------------------------------------- moves
def test_a_path_that_starts_moving_matches_its_start_and_rests_at_its_end():
    V0, A0 = np.array([0.3, -0.1, 0.8]), np.array([2.0, 1.0, -4.0])
    X0, X1 = np.array([0.1, 0.0, 0.4]), np.array([0.0, 0.05, 0.6])
    p = PosePath([X0, X1], [0.4], [0.0, 0.0], start_time=1.0, start_velocity=V0, start_acceleration=A0)
    for got, want in zip(p.evaluate(1.0), (X0, V0, A0)):
        assert np.allclose(got, want, rtol=0, atol=1e-12)
    for got, want in zip(p.evaluate(1.4), (X1, np.zeros(3), np.zeros(3))):
        assert np.allclose(got, want, rtol=0, atol=1e-12)
    ts = np.linspace(1.0, 1.4, 4001)
    X, Xd, Xdd = p.sample(ts)
    h = ts[1] - ts[0]
    assert np.abs((X[2:] - X[:-2]) / (2 * h) - Xd[1:-1]).max() < 1e-5  # central differences
    assert np.abs((Xd[2:] - Xd[:-2]) / (2 * h) - Xdd[1:-1]).max() < 1e-3
    for j in (0, 1234, 4000):
        assert np.allclose(p.evaluate(ts[j])[0], X[j], rtol=0, atol=1e-15)
    with pytest.raises(Exception, match="holds\\[0\\]"):
        PosePath([X0, X1], [0.4], [0.1, 0.0], start_velocity=V0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_move_durations_keep_the_peaks_within_the_limits_and_are_the_shortest(seed):
    rng = np.random.default_rng(seed)
    X0, X1 = np.array([0.1, 0.0, 0.4]), np.array([0.1, 0.0, 0.4]) + rng.uniform(-0.1, 0.1, 3)
    V0, A0 = rng.uniform(-0.2, 0.2, 3) * [1, 1, 2], rng.uniform(-1.0, 1.0, 3) * [1, 1, 4]
    T = move_duration(X0, V0, A0, X1, LIM)
    p = goal_path(0.0, X0, V0, A0, X1[None, :], [], [], LIM)
    assert p.durations[0] == pytest.approx(T)
    start = np.array([math.hypot(*V0[:2]), math.hypot(*A0[:2]), abs(V0[2]), abs(A0[2])])
    bound = np.maximum(_limits(LIM), start)
    assert np.all(_peaks(p, 0.0, T) <= bound * (1 + 1e-3))
    shorter = PosePath([X0, X1], [0.97 * T], [0.0, 0.0], start_velocity=V0, start_acceleration=A0)
    assert np.any(_peaks(shorter, 0.0, 0.97 * T) > bound * (1 + 1e-3))
    # from rest: the quintic's closed form, 15/8 d / v or sqrt(10/sqrt(3) d / a)
    d = float(np.hypot(*(X1 - X0)[:2]))
    rest = max(15 / 8 * d / LIM.linear_speed, math.sqrt(10 / math.sqrt(3) * d / LIM.linear_acceleration),
               15 / 8 * abs(X1[2] - X0[2]) / LIM.angular_speed,
               math.sqrt(10 / math.sqrt(3) * abs(X1[2] - X0[2]) / LIM.angular_acceleration))
    assert move_duration(X0, np.zeros(3), np.zeros(3), X1, LIM) == pytest.approx(max(rest, 0.01), rel=1e-12)


def test_a_stop_comes_to_rest_within_stop_time_along_the_way_it_moved():
    V0, A0 = np.array([0.3, 0.1, 0.5]), np.array([1.0, -1.0, 2.0])
    s = stop_path(2.0, np.zeros(3), V0, A0, LIM)
    T = float(s.durations[0])
    assert 0.0 < T <= LIM.stop_time
    X, Xd, Xdd = s.evaluate(2.0 + T)
    assert np.abs(Xd).max() < 1e-12 and np.abs(Xdd).max() < 1e-12
    assert np.allclose(s.evaluate(2.0)[1], V0) and np.allclose(s.evaluate(2.0)[2], A0)
    assert np.all(_peaks(s, 2.0, 2.0 + T)[[1, 3]] <= _limits(LIM)[[1, 3]] * (1 + 1e-3))
    assert float(np.dot(X[:2], V0[:2])) > 0.0  # it stops ahead, where it was going


def test_goals_take_the_shorter_turn():
    p = goal_path(0.0, np.array([0.1, 0.0, 3.0]), np.zeros(3), np.zeros(3), np.array([[0.1, 0.0, -3.0]]), [], [], LIM)
    assert p.poses[-1][2] == pytest.approx(-3.0 + 2 * math.pi)


# ----------------------------------------------------------------------------- checks and rejections
def test_the_3rrr_paper_move_crosses_type2_at_the_time_the_check_names():
    robot = load_robot("3rrr")
    why = plan_problem(robot, (1, 1, 1), paper_path(), make_strategy("none", robot, paper_path()), 0.0)
    t = float(why.split("at t = ")[1].split(" s")[0])
    assert "crosses a type-II singularity" in why and "\n" not in why
    X = paper_path().evaluate(t)[0]
    det = K.evaluate_grid(robot, X[None, :], np.zeros(3), (1, 1, 1)).det_A_normalized[0]
    assert abs(det) < 2e-3 and 0.25 < t < 0.27  # docs/model.md: the 3RRR meets det A = 0 near 0.26 s
    assert plan_problem(robot, (1, 1, 1), paper_path(), make_strategy("none", robot, paper_path()), 0.0,
                        allow_singular=True) is None


def _core(robot="3prrr", strategy="gradient", **kw) -> G.GoalPlanner:
    return G.GoalPlanner(lambda: Planner(robot, PosePath([PAPER_START], [], [0.0]), strategy), DT_NS,
                         GT.GoalSettings(**kw), {}, strategy)


@pytest.mark.parametrize("req, words", [
    (GT.GoalRequest([0.6, 0.0, 0.5]), ["unreachable: chain 2", "(x = ", "at any slider position"]),
    (GT.GoalRequest([0.1, 0.0, 0.5], strategy="fixed", zeta=[0.0, 0.3, 0.0]), ["zeta[1]", "0.3", "valid"]),
    (GT.GoalRequest([0.1, 0.0, 0.5], strategy="sideways"), ["strategy 'sideways'", "valid: one of"]),
    (GT.GoalRequest([0.1, 0.0, 0.5], durations=[-1.0]), ["durations[0]", "valid"]),
    (GT.GoalRequest([0.1, 0.0, 0.5], durations=[1e-6]), ["durations[0]", "one control period"]),
    (GT.GoalRequest([[0.1, 0.0, 0.5]] * 300), ["poses", "1 to 256"]),
    (GT.GoalRequest([[0.1, 0.0, math.nan]]), ["poses", "finite"]),
    (GT.GoalRequest([0.1, 0.0, 0.5], zeta=[0.0, 0.0, 0.0]), ["zeta", "strategy 'fixed'"]),
])
def test_a_goal_it_cannot_follow_is_rejected_on_one_line(req, words):
    core = _core()
    with pytest.raises(GT.GoalRejected) as e:
        core.submit(req, 0, None)
    msg = str(e.value)
    assert all(w in msg for w in words) and "\n" not in msg, msg
    assert core.goal is None  # nothing changed


def test_optimized_is_refused_for_a_robot_without_sliders():
    with pytest.raises(GT.GoalRejected, match="no active slider"):
        _core("3rrr", "none").submit(GT.GoalRequest(PAPER_START, strategy="optimized"), 0, None)


# ----------------------------------------------------------------------------- following goals
def _publish(core: G.GoalPlanner, sps: dict, k_from: int, k_to: int, measure=None) -> int:
    k = k_from
    while k <= k_to and core.may_publish(k):
        sps[k] = core.setpoint(k)
        if measure is not None:
            core.measure(k * DT_NS, measure(sps[k]))
        core.tick(k * DT_NS)
        k += 1
    return k


def _q9(sp) -> np.ndarray:
    return np.asarray(sp.q[:9])  # the planned joints as a perfect measurement


def test_a_goal_during_a_move_goes_on_from_the_planned_state_with_continuous_setpoints():
    core, ref = _core(), _core()
    sps, ref_sps = {}, {}
    for c in (core, ref):
        c.submit(GT.GoalRequest([0.0, 0.0, 0.5], label="first"), 0, 0)
    k_s = 800  # mid-move (the first move lasts about 0.37 s = 1850 periods)
    _publish(core, sps, 0, k_s - 1)
    _publish(ref, ref_sps, 0, k_s + 5)
    g1 = core.goal
    g2 = core.submit(GT.GoalRequest([0.1, 0.03, 0.4], label="second"), k_s, k_s * DT_NS)
    assert g1.outcome.code == GT.PREEMPTED and g2.k_start == k_s
    _publish(core, sps, k_s, k_s + 3000, _q9)
    old, new = ref_sps[k_s], sps[k_s]  # the new plan starts from the old plan's state at t_s
    for f in ("pose", "pose_d", "pose_dd", "zeta"):
        assert np.allclose(getattr(new, f), getattr(old, f), rtol=0, atol=1e-9), f
    # the flow's rate: one Verlet step under phi of the new path (a step in zeta'', none in zeta')
    assert np.abs(new.zeta_d - old.zeta_d).max() <= DT_NS * 1e-9 * 80.0  # gradient.max_acceleration
    assert np.abs(new.pose_d).max() > 0.05  # it was moving
    for k in range(k_s):
        assert np.array_equal(sps[k].position, ref_sps[k].position)  # what was published before stays
    V = np.array([sps[k].velocity for k in range(k_s - 20, k_s + 20)])
    steps = np.abs(np.diff(V, axis=0)).max(axis=1)
    assert steps[19] <= 4 * np.delete(steps, 19).max()
    assert g2.outcome.code == GT.SUCCEEDED and g2.outcome.position_error < 1e-6


def test_cancel_brings_the_plan_to_rest_and_holds_it_and_other_endings():
    core = _core()
    sps = {}
    g = core.submit(GT.GoalRequest([0.05, 0.02, 0.5], label="c"), 0, 0)
    k = _publish(core, sps, 0, 700, _q9)
    core.cancel(g, k)
    assert g.outcome is None and g.phase == GT.STOPPING
    k = _publish(core, sps, k, k + 3000, _q9)
    assert g.outcome.code == GT.CANCELED and "after a stop of" in g.outcome.message
    assert np.abs(sps[k - 1].pose_d).max() == 0.0 and np.abs(sps[k - 1000].pose_d).max() == 0.0
    # preempted, reset, not settled (nobody measures), a far stamp starts at once
    g = core.submit(GT.GoalRequest([0.05, 0.0, 0.5], label="r"), k, k * DT_NS)
    core.reset()
    assert g.outcome.code == GT.RESET and core.goal is None
    g = core.submit(GT.GoalRequest([0.12, 0.0, 0.45], label="n"), 0, 0)
    _publish(core, {}, 0, int((g.t_end + 1.1) * 1e9 / DT_NS))
    assert g.outcome.code == GT.NOT_SETTLED and "no joint_states" in g.outcome.message
    late = core.submit(GT.GoalRequest([0.1, 0.0, 0.45], stamp_ns=10**18), 5, 5 * DT_NS)
    assert late.k_start == 5 and any("max_delay" in e[2] for e in core.events if e[0] == "diag")


def test_a_stamped_goal_starts_at_its_stamp_from_the_state_then():
    core, ref = _core(), _core()
    g = core.submit(GT.GoalRequest([0.1, 0.0, 0.45], stamp_ns=40_000_000), 10, 10 * DT_NS)
    assert g.k_start == 200 and not g.started
    sps, ref_sps = {}, {}
    _publish(core, sps, 0, 400)
    _publish(ref, ref_sps, 0, 199)
    assert g.started and all(np.array_equal(sps[k].position, ref_sps[k].position) for k in range(200))


def test_success_needs_the_measured_pose_within_the_tolerances():
    robot = load_robot("3prrr")
    goal = np.array([0.1, 0.02, 0.5])
    th = K.inverse_kinematics(robot, goal, np.zeros(3), (1, 1, 1))
    beta = np.array(th[1])
    q9 = np.ravel(np.column_stack([np.zeros(3), th[0], beta]))
    off = q9.copy()
    off[1] += 0.02  # a rotary actuator 20 mrad off: the platform is elsewhere
    for meas, code in ((q9, GT.SUCCEEDED), (off, GT.NOT_SETTLED)):
        core = _core(settle_time=0.2)
        g = core.submit(GT.GoalRequest(goal, label="s"), 0, 0)
        _publish(core, {}, 0, int((g.t_end + 0.3) * 1e9 / DT_NS), lambda sp, m=meas: m)
        assert g.outcome.code == code, g.outcome


def test_measured_state_is_forward_kinematics_of_the_joints():
    robot = load_robot("3prrr")
    rng = np.random.default_rng(4)
    for _ in range(5):
        X = np.array([0.1, 0.0, 0.45]) + rng.uniform(-0.05, 0.05, 3)
        z = rng.uniform(-0.05, 0.05, 3)
        th, be = K.inverse_kinematics(robot, X, z, (1, 1, 1))[:2]
        m = GT.measured_state(robot, 7, np.ravel(np.column_stack([z, th, be])))
        assert np.allclose(m.pose, X, rtol=0, atol=1e-12) and np.allclose(m.zeta, z)
        det = K.evaluate_grid(robot, X[None, :], z, (1, 1, 1)).det_A_normalized[0]
        assert m.margin == pytest.approx(abs(det), rel=1e-10)


def test_pose_messages_give_the_yaw_and_refuse_what_is_not_planar():
    a = 0.7
    assert GT.planar_pose("world", "world", (0.1, 0.2, 5.0), (0, 0, math.sin(a / 2), math.cos(a / 2)))[2] == \
        pytest.approx(a)
    with pytest.raises(GT.GoalRejected, match="frame_id 'map'"):
        GT.planar_pose("map", "world", (0, 0, 0), (0, 0, 0, 1))
    with pytest.raises(GT.GoalRejected, match="not a rotation about z"):
        GT.planar_pose("", "world", (0, 0, 0), (0.3, 0, 0, 0.95))
    with pytest.raises(GT.GoalRejected, match="not a rotation about z"):
        GT.planar_pose("", "world", (0, 0, 0), (0, 0, 0, 0))


def test_the_outcomes_and_phases_are_the_messages_constants():
    from pkm_msgs.action import MoveTo
    from pkm_msgs.msg import GoalProgress

    R = MoveTo.Result
    assert (R.SUCCEEDED, R.PREEMPTED, R.CANCELED, R.RESET, R.NOT_SETTLED, R.UNREACHABLE, R.SHUTDOWN) == \
        (GT.SUCCEEDED, GT.PREEMPTED, GT.CANCELED, GT.RESET, GT.NOT_SETTLED, GT.UNREACHABLE, GT.SHUTDOWN)
    assert (GoalProgress.PHASE_MOVING, GoalProgress.PHASE_SETTLING, GoalProgress.PHASE_STOPPING) == \
        (GT.MOVING, GT.SETTLING, GT.STOPPING)


def test_the_grid_is_replanned_from_a_point_on_and_the_flow_goes_on_from_its_state():
    planner = Planner("3prrr", paper_path(), "gradient")
    grid = GridSetpoints(planner, DT_NS)
    before = [grid.get(k).position.copy() for k in range(40)]
    planner.strategy.continue_on(paper_path(), 29 * DT_NS * 1e-9)  # the same path: nothing changes
    grid.replan_from(30)
    again = [grid.get(k).position for k in range(40)]
    assert all(np.array_equal(a, b) for a, b in zip(before, again))


def test_an_optimized_goal_waits_for_its_profile_in_lockstep_and_rests_until_it_in_realtime():
    for wait in (True, False):
        core = _core(strategy="fixed")
        core.wait_for_plans = wait
        g = core.submit(GT.GoalRequest([0.1, 0.02, 0.45], strategy="optimized", label="o"), 10, 10 * DT_NS)
        job = core.take_work()
        assert job is not None
        k = _publish(core, {}, 10, 400)
        if wait:
            assert k == 10  # nothing of the goal before its profile
        else:
            assert k == 401 and not g.stage.started  # resting meanwhile
        job()
        core.work_done()
        sps = {}
        k1 = _publish(core, sps, k, k + 200)
        assert g.stage.started and g.t_start == pytest.approx(k * DT_NS * 1e-9) and k1 == k + 201


def test_through_the_stream_a_goal_preempts_from_the_next_unpublished_point_and_an_optimized_move_waits():
    """SetpointStream over the goal core: a goal takes effect at the first point not yet published
    (what was published stays), the next goal preempts it, and in lockstep publishing stops at the
    optimised move's start until its profile is ready, then goes on from there."""
    from pkm_planner.stream import SetpointStream

    stream, ref = SetpointStream(_core(strategy="fixed"), 20), SetpointStream(_core(strategy="fixed"), 20)
    sent = {ns // DT_NS: sp for k in range(0, 30) for ns, sp in stream.due(k * DT_NS)}
    ref_sent = {ns // DT_NS: sp for k in range(0, 30) for ns, sp in ref.due(k * DT_NS)}
    k_next = stream.k_next(29 * DT_NS)
    assert k_next == max(sent) + 1
    first = stream.core.submit(GT.GoalRequest([0.1, 0.02, 0.45], label="a"), k_next, 29 * DT_NS)
    new = stream.due(29 * DT_NS, now=True)
    assert new[0][0] == k_next * DT_NS and first.k_start == k_next
    assert all(np.array_equal(sent[k].position, ref_sent[k].position) for k in sent)
    second = stream.core.submit(GT.GoalRequest([0.05, 0.0, 0.4], strategy="optimized", label="b"),
                                stream.k_next(29 * DT_NS), 29 * DT_NS)
    assert first.outcome.code == GT.PREEMPTED
    job = stream.core.take_work()
    k_rest = second.stage.k_rest
    for k in range(30, k_rest):  # in lockstep the clock does not pass the last setpoint published
        stream.due(k * DT_NS)
    assert stream.next_k == k_rest and stream.due((k_rest - 1) * DT_NS, now=True) == []  # waits there
    job()
    stream.core.work_done()
    out = stream.due((k_rest - 1) * DT_NS, now=True)
    assert out and out[0][0] == k_rest * DT_NS and second.stage.started


# ----------------------------------------------------------------------------- the controller's trajectories
def test_trajectory_segments_meet_joint_trajectory_controllers_conditions():
    from pkm_control.trajectory_input import _Point

    rng = np.random.default_rng(3)
    p0, p1, v0, v1, a0, a1 = (rng.uniform(-1, 1, 6) for _ in range(6))
    for a, b, order in ((_Point(0, p0, None, None), _Point(0, p1, None, None), 1),
                        (_Point(0, p0, v0, None), _Point(0, p1, v1, None), 3),
                        (_Point(0, p0, v0, a0), _Point(0, p1, v1, a1), 5)):
        ta, tb = 1.0, 1.5
        s0, s1 = interpolate(ta, a, tb, b, ta), interpolate(ta, a, tb, b, tb - 1e-12)
        assert np.allclose(s0[0], p0) and np.allclose(s1[0], p1, atol=1e-9)
        if order >= 3:
            assert np.allclose(s0[1], v0) and np.allclose(s1[1], v1, atol=1e-8)
        else:
            assert np.allclose(s0[1], (p1 - p0) / 0.5)
        if order == 5:
            assert np.allclose(s0[2], a0) and np.allclose(s1[2], a1, atol=1e-6)
        ts = np.linspace(ta, tb, 501)
        S = [interpolate(ta, a, tb, b, t) for t in ts]
        P, V = np.array([x[0] for x in S]), np.array([x[1] for x in S])
        assert np.abs((P[2:] - P[:-2]) / (2 * (ts[1] - ts[0])) - V[1:-1]).max() < 1e-3  # O(h^2) of a quintic


def test_the_follower_starts_from_the_measured_state_and_holds_the_last_point_at_rest():
    robot = load_robot("3prrr")
    names = list(reversed(ACTUATOR_NAMES))
    last = [0.01, 0.02, 0.03, 0.1, 0.2, 0.3]  # in `names` order: zeta_3 zeta_2 zeta_1 theta_3 ...
    tr = ActuatorTrajectory(robot, names, [(last, [0] * 6, [], 500_000_000)], 0)
    f = TrajectoryFollower()
    xm = np.array([0.5, 0.4, 0.3, 0.0, 0.0, 0.0])
    assert np.array_equal(f.sample(1_000_000, xm, np.zeros(6))[0], xm)  # before any: hold the first state
    f.accept(tr, 1_000_000)
    vm = np.full(6, 0.1)
    p, v, _ = f.sample(1_200_000, xm, vm)  # "now": the next sample; from the measured position and velocity
    assert np.allclose(p, xm) and np.allclose(v, vm)
    want = np.array(last)[[names.index(n) for n in ACTUATOR_NAMES]]
    p, v, a = f.sample(1_200_000 + 500_000_000, xm, vm)
    assert np.allclose(p, want) and not v.any() and not a.any()
    p, v, a = f.sample(9_000_000_000, xm, vm)
    assert np.allclose(p, want) and not v.any()


@pytest.mark.parametrize("names, points, words", [
    (ACTUATOR_NAMES[:5], [([0] * 5, [], [], 0)], ["joint_names", "missing ['zeta_3']"]),
    (ACTUATOR_NAMES, [], ["no points"]),
    (ACTUATOR_NAMES, [([0] * 6, [], [], 5), ([0] * 6, [], [], 5)], ["point 1", "time_from_start"]),
    (ACTUATOR_NAMES, [([0] * 5 + [math.inf], [], [], 5)], ["point 0", "positions", "finite"]),
    (ACTUATOR_NAMES, [([0] * 6, [], [0] * 6, 5)], ["accelerations without velocities"]),
    (ACTUATOR_NAMES, [([0, 0, 0, 0.5, 0, 0], [], [], 5)], ["zeta_1 = 0.5 m", "stroke"]),
])
def test_a_trajectory_it_cannot_follow_is_refused_with_the_reason(names, points, words):
    with pytest.raises(TrajectoryRejected) as e:
        ActuatorTrajectory(load_robot("3prrr"), names, points, 0)
    assert all(w in str(e.value) for w in words), str(e.value)
    f = TrajectoryFollower()
    with pytest.raises(TrajectoryRejected, match="before the state now"):
        f.accept(ActuatorTrajectory(load_robot("3prrr"), ACTUATOR_NAMES, [([0] * 6, [], [], 10)], 1_000), 10**9)


def test_paper_path_end_is_reachable_from_goal_start():
    """A guard for the ROS tests' poses: the goal poses used are reachable with sliders at 0."""
    robot = load_robot("3prrr")
    for X in ([0.10, 0.03, 0.55], [-0.05, 0.0, 0.35], [0.05, 0.05, 0.6], PAPER_END):
        assert K.evaluate_grid(robot, np.array([X]), np.zeros(3), (1, 1, 1)).reachable[0]


def test_sliders_moving_into_their_stroke_end_rest_there_and_every_setpoint_is_valid():
    """A fixed goal whose sliders start next to a stroke end, moving towards it (as the gradient flow
    leaves them at its stroke stop): the quintic of their start rate overshoots the end by about a
    micrometre; the slider plan rests at the end instead, so no setpoint is beyond the stroke."""
    from pkm_planner.moves import SliderMove

    robot = load_robot("3prrr")
    lo = robot.zeta_limits[:, 0]
    z0 = lo + np.array([2e-6, 0.01, 0.02])
    zd0 = np.array([-0.02, 0.0, 0.0])  # m/s, towards chain 1's lower end
    path = PosePath([PAPER_START, PAPER_START], [0.3], [0.0, 0.0])
    sliders = PosePath([z0, np.maximum(z0 - 0.01, lo)], [0.3], [0.0, 0.0], start_velocity=zd0)
    raw = sliders.sample(np.linspace(0.0, 0.3, 301))[0]
    assert raw[:, 0].min() < lo[0] - 1e-7  # the bare quintic leaves the stroke
    strat = SliderMove(robot, path, None, sliders)
    ts = np.linspace(0.0, 0.3, 301)
    Z, Zd, _ = strat.sample_many(ts)
    assert np.all(Z >= lo) and np.all(Zd[Z[:, 0] == lo[0], 0] == 0.0)
    for t in (0.0, 0.05, 0.2):
        np.testing.assert_array_equal(strat.sample(t)[0], Z[int(round(t / 0.001))])
    planner = Planner("3prrr", path, strategy="none")
    planner.strategy = strat
    assert all(sp.valid for sp in planner.setpoints(ts))



def test_an_optimized_goal_whose_profile_fails_before_work_done_ends_unreachable_and_publishing_goes_on():
    """The profile's job runs outside the lock and may fail (here: a parameter the optimiser refuses)
    before the adapter calls work_done; publishing in between (the goal's own submit, the next clock)
    ends the goal with the reason and holds the rest, once."""
    core = G.GoalPlanner(lambda: Planner("3prrr", PosePath([PAPER_START], [], [0.0]), "fixed"), DT_NS,
                         G.GoalSettings(), {"optimized": {"cache_dir": 5}}, "fixed")
    g = core.submit(G.GoalRequest([0.05, 0.0, 0.5], strategy="optimized", label="o"), 10, 10 * DT_NS)
    job = core.take_work()
    job()
    assert g.stage.done and "cache_dir" in g.stage.error and g.outcome is None
    sps = {}
    k = _publish(core, sps, 10, 60)  # before work_done
    assert k == 61 and g.outcome.code == G.UNREACHABLE and "no optimised profile" in g.outcome.message
    assert all(sp.valid for sp in sps.values()) and np.abs(sps[60].pose_d).max() == 0.0
    core.work_done()  # (nothing left to end)
    assert core.goal is None and sum(e[0] == "done" and e[1] is g for e in core.events) == 1


def test_an_optimized_goal_from_sliders_at_a_stroke_end_first_moves_them_within_the_clearance():
    """A fixed goal leaves chain 1's slider at its lower stroke end, inside the optimiser's clearance,
    where its profile cannot start: the optimised goal's stop moves it in (continuously, within the
    stroke) and the profile starts from there; the goal succeeds."""
    core = _core(strategy="fixed")
    robot = load_robot("3prrr")
    lim = robot.zeta_limits
    g0 = core.submit(G.GoalRequest([0.1, 0.02, 0.45], strategy="fixed", zeta=[lim[0, 0], 0.0, 0.0], label="f"), 0, 0)
    sps = {}
    k = _publish(core, sps, 0, 20000, _q9)
    assert g0.outcome.code == G.SUCCEEDED and sps[k - 1].zeta[0] == lim[0, 0]
    g = core.submit(G.GoalRequest([0.05, 0.0, 0.5], strategy="optimized", label="o"), k, k * DT_NS)
    job = core.take_work()
    job()
    core.work_done()
    assert g.stage.error is None and g.outcome is None
    k1 = _publish(core, sps, k, k + 20000, _q9)
    assert g.outcome is not None and g.outcome.code == G.SUCCEEDED, g.outcome
    Z = np.array([sps[j].zeta for j in range(k - 1, k1)])
    assert np.all((Z >= lim[:, 0]) & (Z <= lim[:, 1]))
    c = 1e-4  # m, the optimiser's default stroke clearance
    start = sps[int(round(g.t_start * 1e9 / DT_NS))].zeta
    assert start[0] >= lim[0, 0] + c - 1e-12 and start[0] <= lim[0, 0] + c + 1e-9
    assert np.abs(np.diff(Z, axis=0)).max() < 1e-5  # m per period: no jump
