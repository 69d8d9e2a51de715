"""Setpoints and the Planner: velocities and accelerations vs finite differences of the
positions, loop closure and A Xdot = B Thetadot, holding on unreachable poses, parameters."""
from pathlib import Path

import numpy as np
import pytest

from pkm_planner import Planner, PosePath, load_planner_params, paper_path
from pkm_sim import dynamics as D
from pkm_sim import kinematics as K
from pkm_sim import load_robot
from pkm_sim.errors import ConfigError, UnreachablePoseError
from pkm_sim.robot import ACTUATOR_IDX, PAPER_START

ROOT = Path(__file__).resolve().parents[2]


def unwrap_diff(a, b):
    d = a - b
    d[:3] = (d[:3] + np.pi) % (2 * np.pi) - np.pi  # theta entries are wrapped angles
    return d


@pytest.mark.parametrize("robot, strategy", [("3prrr", "gradient"), ("3rrr", "none"), ("prrr_2rrr", "gradient")])
def test_setpoint_rates_match_finite_differences(robot, strategy):
    h = 1e-6
    for t in (0.05, 0.1537, 0.2609, 0.29, 0.45):  # 0.2609 s: the 3RRR's type-II crossing
        pl = Planner(robot, paper_path(), strategy)
        m = pl.setpoint(t - h)
        c = pl.setpoint(t)
        p = pl.setpoint(t + h)
        assert c.valid
        np.testing.assert_allclose(unwrap_diff(p.position, m.position) / (2 * h), c.velocity,
                                   atol=1e-6 + 1e-6 * np.abs(c.velocity).max())
        np.testing.assert_allclose((p.velocity - m.velocity) / (2 * h), c.acceleration,
                                   atol=1e-3 + 1e-5 * np.abs(c.acceleration).max())


def test_setpoint_state_closes_the_loops_and_satisfies_eq8():
    r = load_robot("3prrr")
    pl = Planner(r, paper_path(), "gradient")
    for t in np.linspace(0.0, 0.6, 13):
        sp = pl.setpoint(t)
        np.testing.assert_allclose(D.constraints(r, sp.q), 0.0, atol=1e-12)
        np.testing.assert_array_equal(sp.q[ACTUATOR_IDX], sp.position)
        np.testing.assert_array_equal(sp.q[[9, 10, 11]], sp.pose)
        th, be = sp.q[[1, 4, 7]], sp.q[[2, 5, 8]]
        A, B = K.jacobian_matrices(r, sp.pose, th, be, sp.zeta)
        np.testing.assert_allclose(A @ sp.pose_d, B @ sp.velocity, atol=1e-12)
        # forward kinematics of the actuator setpoint returns the planned pose
        X = K.forward_kinematics(r, th, sp.zeta, sp.pose + np.array([1e-3, -1e-3, 1e-3]))
        np.testing.assert_allclose(X, sp.pose, atol=1e-10)


def test_fixed_strategy_setpoints_and_locked_chains():
    pl = Planner("prrr_2rrr", paper_path(), "fixed", strategy_params={"zeta": [0.05, 0.3, -0.3]})
    sp = pl.setpoint(0.2)
    np.testing.assert_array_equal(sp.position[3:], [0.05, 0.0, 0.0])
    np.testing.assert_array_equal(sp.velocity[3:], 0.0)


def test_unreachable_pose_holds_the_last_valid_setpoint():
    far = PosePath([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0]], [1.0])  # leaves the workspace on the way
    pl = Planner("3rrr", far, "none")
    good = pl.setpoint(0.0)
    last = good
    held = None
    for t in np.linspace(0.0, 1.0, 101):
        sp = pl.setpoint(t)
        if not sp.valid:
            held = sp
            break
        last = sp
    assert held is not None, "the path was meant to leave the workspace"
    np.testing.assert_array_equal(held.position, last.position)
    assert np.all(held.velocity == 0.0) and np.all(held.acceleration == 0.0)
    assert "unreachable" in held.error and pl.last_error == held.error
    # no valid setpoint yet: the error is raised
    with pytest.raises(UnreachablePoseError):
        Planner("3rrr", PosePath([[0.6, 0.0, 0.0]], []), "none").setpoint(0.0)


def test_planner_from_config_file():
    params = load_planner_params(ROOT / "config" / "planner.yaml")
    pl = Planner.from_params(params)
    assert pl.robot.name == "3prrr" and pl.strategy_name == "gradient"
    np.testing.assert_allclose(pl.path.poses, paper_path().poses, atol=1e-15)
    np.testing.assert_array_equal(pl.path.holds, [0.0, 0.9])
    q0, qd0 = pl.initial_state()
    np.testing.assert_allclose(q0[[9, 10, 11]], paper_path().poses[0])
    assert np.all(qd0 == 0.0)
    pf = Planner.from_params({**params, "strategy": "fixed"})
    np.testing.assert_array_equal(pf.setpoint(0.5).zeta, [0.1, -0.05, 0.02])
    with pytest.raises(ConfigError, match="strategy"):
        Planner.from_params({**params, "strategy": "magic"})
    with pytest.raises(ConfigError, match="unknown"):
        Planner.from_params({**params, "speed": 2.0})


@pytest.mark.parametrize("robot, strategy", [("3rrr", "none"), ("3prrr", "fixed"), ("3prrr", "gradient"),
                                             ("prrr_2rrr", "gradient"), ("2prrr_rrr", "gradient")])
def test_batched_setpoints_equal_the_scalar_path(robot, strategy):
    """Planner.setpoints (the compiled batch, pkm_sim.compiled.study_loop.plan_setpoints) against Planner.setpoint
    (LAPACK per time) over the paper path: positions to rounding (the same IK formulas in other
    operation orders: 1e-13 rad), rates and accelerations to rounding."""
    ts = np.linspace(0.0, 0.6, 241)
    a, b = Planner(robot, paper_path(), strategy), Planner(robot, paper_path(), strategy)
    sa = [a.setpoint(float(t)) for t in ts]
    sb = b.setpoints(ts[:100]) + b.setpoints(ts[100:])
    assert all(s.valid for s in sa) and all(s.valid for s in sb)
    for f in ("pose", "zeta"):
        np.testing.assert_array_equal(np.array([getattr(s, f) for s in sb]), np.array([getattr(s, f) for s in sa]))
    for f, tol in (("position", 1e-13), ("q", 1e-13), ("velocity", 1e-12), ("qd", 1e-12), ("acceleration", 1e-9), ("qdd", 1e-9)):
        A, B = np.array([getattr(s, f) for s in sa]), np.array([getattr(s, f) for s in sb])
        np.testing.assert_allclose(B, A, rtol=0, atol=tol * max(1.0, np.abs(A).max()))


def test_batched_setpoints_hold_on_unreachable_poses_and_grid_chunks_are_order_free():
    from pkm_planner.setpoints import GridSetpoints

    far = PosePath([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0]], [1.0])
    ts = np.linspace(0.0, 1.0, 101)
    pa = Planner("3rrr", far, "none")
    sa = [pa.setpoint(float(t)) for t in ts]
    pb = Planner("3rrr", far, "none")
    sb = pb.setpoints(ts)
    assert [s.valid for s in sb] == [s.valid for s in sa] and not sb[-1].valid
    first_bad = [s.valid for s in sb].index(False)
    np.testing.assert_array_equal(sb[first_bad].position, sb[first_bad - 1].position)
    assert np.all(sb[first_bad].velocity == 0.0) and sb[first_bad].error == sa[first_bad].error
    assert pb.last_error == pa.last_error
    with pytest.raises(UnreachablePoseError):
        Planner("3rrr", PosePath([[0.6, 0.0, 0.0]], []), "none").setpoints([0.0, 0.1])
    # the grid: the same floats whichever index is asked first within a chunk
    g1 = GridSetpoints(Planner("3prrr", paper_path(), "gradient"), 200_000)
    g2 = GridSetpoints(Planner("3prrr", paper_path(), "gradient"), 200_000)
    s1 = [g1.get(k) for k in range(40)]
    s2 = [g2.get(k) for k in (5, 3)] and [g2.get(k) for k in range(40)]
    for x, y in zip(s1, s2):
        np.testing.assert_array_equal(x.qdd, y.qdd)


# ----------------------------------------------------------------------------- the stream on the control grid
STREAM_DT_NS = 200_000


def _stream(path=None, strategy="gradient", robot="3prrr", lookahead=20):
    from pkm_planner.goals import GoalPlanner
    from pkm_planner.stream import SetpointStream

    path = path if path is not None else paper_path()
    core = GoalPlanner(lambda: Planner(robot, path, strategy), STREAM_DT_NS, None, {}, strategy)
    return SetpointStream(core, lookahead)


def _diags(stream):
    out = [e for e in stream.core.events if e[0] == "diag"]
    stream.core.events.clear()
    return out


def test_the_stream_publishes_the_look_ahead_in_chunks_and_each_point_once():
    """Up to lookahead periods ahead of the clock, topped up only when half of it is used, to the
    end of a grid chunk; every grid point once, in order, the setpoints of the grid."""
    from pkm_planner.setpoints import GridSetpoints

    lookahead = 20
    stream = _stream(lookahead=lookahead)
    ref = GridSetpoints(Planner("3prrr", paper_path(), "gradient"), STREAM_DT_NS)
    sent: list[int] = []
    top_ups = 0
    for k_clock in range(0, 400):
        before = stream.next_k
        points = stream.due(k_clock * STREAM_DT_NS)
        if points:
            top_ups += 1
            assert before is None or before <= k_clock + lookahead // 2  # half the look-ahead used up
            assert stream.next_k - 1 == stream.core.grid.chunk_end(k_clock + lookahead)
        else:
            assert before > k_clock + lookahead // 2
        for ns, sp in points:
            np.testing.assert_array_equal(sp.position, ref.get(ns // STREAM_DT_NS).position)
            sent.append(ns // STREAM_DT_NS)
        assert sent[-1] >= k_clock + lookahead // 2  # the setpoint of the clock is always out
    assert sent == list(range(len(sent)))
    assert top_ups < 400 // 8  # once per several periods, not every period
    # a new plan: at least the chunk of the next point, at once
    k_next = stream.next_k
    assert stream.due(399 * STREAM_DT_NS) == []
    now = stream.due(399 * STREAM_DT_NS, now=True)
    assert now and now[0][0] == k_next * STREAM_DT_NS


def test_the_stream_holds_the_last_valid_setpoint_and_says_when_it_starts_and_ends():
    far = PosePath([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.0, 0.0]], [1.0, 1.0])  # out and back again
    stream = _stream(far, "none", "3rrr", lookahead=100)
    statuses = []
    for k_clock in range(0, 10_000, 50):
        for _, sp in stream.due(k_clock * STREAM_DT_NS):
            statuses.append(sp.valid)
    held = [i for i, v in enumerate(statuses) if not v]
    assert held and statuses[0] and statuses[-1], "the path was meant to leave the workspace and come back"
    assert held == list(range(held[0], held[-1] + 1))  # one stretch
    said = _diags(stream)
    assert [e[1] for e in said] == [1, 0], said  # unreachable (warning), reachable again (ok)
    assert "holding the last valid setpoint" in said[0][2] and "reachable again" in said[1][2]
    assert said[0][3] == held[0] * STREAM_DT_NS and said[1][3] == (held[-1] + 1) * STREAM_DT_NS


def test_the_stream_without_any_valid_setpoint_publishes_nothing_and_says_it_once():
    stream = _stream(PosePath([[0.6, 0.0, 0.0]], []), "none", "3rrr")
    assert stream.due(0) == [] and stream.due(STREAM_DT_NS) == []
    said = _diags(stream)
    assert len(said) == 1 and said[0][1] == 2 and "none to hold" in said[0][2]


def test_a_changed_plan_starts_at_the_next_reset_once_the_start_state_is_in():
    """change_plan waits for the clock going back; the reset then waits for the simulator's start
    state of the new run (at most START_STATE_WAIT_NS of wall time) and restarts the plan from 0."""
    from pkm_planner.stream import START_STATE_WAIT_NS

    stream = _stream(strategy="fixed")
    stream.first_clock(new=True)  # the initial run, no start state yet
    assert stream.start_state(np.zeros(9)) is None  # the initial run's start state: no reset
    stream.due(0)
    other = Planner("3prrr", PosePath([PAPER_START], [], [0.0]), "fixed")
    stream.change_plan(other)
    assert stream.core.planner is not other  # not before the reset
    for k in range(1, 100):
        stream.due(k * STREAM_DT_NS)
    wall = 10**12
    stream.restart(0, wall)  # the clock went back, no new start state yet: waits
    assert stream.waiting is not None and stream.due(0) == [] and stream.core.planner is not other
    assert stream.deadline_ns == wall + START_STATE_WAIT_NS
    q9 = stream.core.planner.initial_state()[0][:9]
    assert stream.start_state(q9) == 0  # it came: the reset goes on from clock 0
    assert stream.core.planner is other and stream.waiting is None
    assert any(e[0] == "log" and "new plan in effect" in e[1] for e in stream.core.events)
    assert any("plan restarted" in e[2] for e in _diags(stream))
    assert stream.due(0)[0][0] == 0  # from the start
    # a reset without a start state goes on at its deadline, with the plan configured
    stream.restart(0, wall)
    assert stream.overdue(wall + START_STATE_WAIT_NS - 1) is None
    assert stream.overdue(wall + START_STATE_WAIT_NS) == 0 and stream.waiting is None
