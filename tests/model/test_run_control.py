"""The run control of the simulator (ROS-free): pause, step N, end_time, finished, reset checks, timeouts."""
from __future__ import annotations

import numpy as np
import pytest

from pkm_sim import Simulator, load_robot
from pkm_sim.robot import PAPER_START
from pkm_sim.disturbance import DisturbanceSchedule
from pkm_sim.run_control import EffortWatch, RunControl, StartGate, reset_checked

DT_NS = 200_000  # 0.2 ms


def _step(run: RunControl, k: int, end_time: float = 0.0) -> bool:
    """The loop's bookkeeping after the step that reached k periods."""
    return run.stepped(k * DT_NS, end_time)


def test_playing_steps_until_end_time():
    run = RunControl(playing=True)
    assert run.can_step() and run.state() == "playing"
    finished = [_step(run, k, end_time=0.001) for k in range(1, 6)]  # 1 ms = 5 periods of 0.2 ms
    assert finished == [False, False, False, False, True]
    assert run.state() == "finished" and not run.can_step() and run.steps_taken == 5
    run.pause(5 * DT_NS)
    ok, message, _ = run.request_steps(3)
    assert not ok and "finished" in message and run.steps_left == 0
    run.reset()
    assert not run.finished and run.state() == "paused"
    run.play()
    assert run.can_step() and not _step(run, 1, end_time=0.001)


def test_end_time_zero_never_finishes():
    run = RunControl()
    assert not any(_step(run, k, end_time=0.0) for k in range(1, 1001))


def test_paused_steps_exactly_n():
    run = RunControl(playing=False)
    assert not run.can_step() and run.state() == "paused"
    ok, message, target = run.request_steps(3)
    assert ok and target == 3 and "3 step(s)" in message
    ok, message, target = run.request_steps(2)  # adds up
    assert ok and target == 5 and "5 step(s)" in message
    taken = 0
    while run.can_step():
        taken += 1
        _step(run, taken)
        assert taken < 100
    assert taken == 5 and run.steps_left == 0 and run.state() == "paused"


def test_step_requests_refused():
    run = RunControl(playing=True)
    ok, message, _ = run.request_steps(4)
    assert not ok and "playing" in message and run.steps_left == 0
    run.pause(0)
    for bad in (0, -1, 10**12):
        ok, message, _ = run.request_steps(bad)
        assert not ok and "steps" in message and run.steps_left == 0


def test_pause_drops_the_steps_left_and_interrupts_the_waiter():
    run = RunControl(playing=False)
    ok, _, target = run.request_steps(10)
    run.wait_for(target, 10, "res")
    for k in range(1, 5):
        _step(run, k)
        assert not run.must_settle() and run.settle(k * DT_NS) == []
    assert "paused at t = 0.000800 s" == run.pause(4 * DT_NS)
    [(token, ok, message)] = run.settle(4 * DT_NS)
    assert token == "res" and not ok and "interrupted after 4 of 10" in message
    assert not run.can_step()


def test_waiters_answered_when_their_steps_are_taken_or_the_run_fails():
    run = RunControl(playing=False)
    run.wait_for(run.request_steps(2)[2], 2, "a")
    run.wait_for(run.request_steps(3)[2], 3, "b")  # waits for steps_taken = 5
    _step(run, 1)
    assert not run.must_settle()
    _step(run, 2)
    assert run.must_settle()
    [(token, ok, message)] = run.settle(2 * DT_NS)
    assert (token, ok) == ("a", True) and message == "2 step(s) taken: t = 0.000400 s"
    run.status = run.fail(2 * DT_NS, "no convergence")
    assert run.finished and run.failure == "simulation stopped at t = 0.000400 s: no convergence"
    assert run.must_settle()
    [(token, ok, message)] = run.settle(2 * DT_NS)
    assert token == "b" and not ok and "interrupted after 0 of 3" in message and "no convergence" in message
    run.reset()
    assert run.failure == "" and not run.finished


def test_play_again_interrupts_a_waiting_step_request():
    run = RunControl(playing=False)
    run.wait_for(run.request_steps(7)[2], 7, "r")
    _step(run, 1)
    assert run.play() == "playing"
    [(_, ok, message)] = run.settle(DT_NS)
    assert not ok and "interrupted after 1 of 7" in message and "plays again" in message


def test_effort_watch_lockstep_timeout():
    w = EffortWatch(now=10.0)
    assert w.lockstep_late(10.5, timeout=0.5) == (False, False)  # not more than the timeout
    assert w.lockstep_late(10.6, 0.5) == (True, True)  # warn once
    assert w.lockstep_late(10.7, 0.5) == (True, False)  # then act (wait or hold) without warning again
    w.published = 10.7  # the state re-published
    assert w.lockstep_late(11.0, 0.5) == (False, False)
    assert w.arrived(11.1) and not w.arrived(11.2)  # the loop resumed, once
    w.published = 11.2
    assert w.lockstep_late(11.8, 0.5) == (True, True)  # a new timeout is reported again


def test_effort_watch_realtime_zeroing():
    w = EffortWatch(now=0.0)
    assert not w.realtime_silent(0.2, timeout=0.25)
    assert w.realtime_silent(0.3, 0.25) and w.zeroed
    assert not w.realtime_silent(0.4, 0.25) and w.zeroed  # said once
    assert w.arrived(0.5) and not w.zeroed
    assert not w.realtime_silent(0.7, 0.25) and w.realtime_silent(0.8, 0.25)


def test_start_gate_opens_after_the_peers_stayed_connected():
    g = StartGate(settle=0.25)
    assert not g.open(1.0, connected=False)
    assert not g.open(1.1, True) and not g.open(1.3, True)  # connected since 1.1: 0.2 s
    assert g.open(1.35, True)  # 0.25 s
    assert not g.open(1.4, False) and not g.open(1.5, True)  # a peer left: the wait starts again
    assert not g.open(1.7, True) and g.open(1.76, True)


def test_effort_watch_check_is_the_watchdog_verdict():
    """Lockstep: after effort_timeout, resend (wait) or hold, warned the first time; realtime: warned once."""
    w = EffortWatch(now=0.0)
    assert w.check(0.5, 0.5, realtime=False, hold=False, stamp_ns=4 * DT_NS) == (None, None)
    assert w.check(0.6, 0.5, False, False, 4 * DT_NS) == (
        "resend", "lockstep: no efforts for t = 0.000800 s within 0.5 s (wall); re-publishing the state and waiting")
    assert w.check(0.7, 0.5, False, False, 4 * DT_NS) == ("resend", None)
    w = EffortWatch(now=0.0)
    assert w.check(0.6, 0.5, False, True, 0) == (
        "hold", "lockstep: no efforts for t = 0.000000 s within 0.5 s (wall); holding the last efforts")
    w = EffortWatch(now=0.0)
    assert w.check(0.6, 0.25, True, False, 10 * DT_NS) == (
        None, "no efforts for 0.25 s (wall): applying zero efforts from t = 0.002000 s")
    assert w.check(0.7, 0.25, True, False, 10 * DT_NS) == (None, None) and w.zeroed


def test_start_gate_ready_says_what_it_waits_for():
    run, g = RunControl(playing=False), StartGate(settle=0.25)
    assert not g.ready(0.0, run, True, lambda: True) and run.status == "paused before the first state"
    run.play()
    assert not g.ready(0.1, run, True, lambda: False)
    assert run.status == "waiting for a controller and a planner to connect"
    assert not g.ready(0.2, run, True, lambda: True) and g.ready(0.5, run, True, lambda: True)
    assert StartGate().ready(0.0, run, False, lambda: False)  # wait_for_subscribers false: at once


def test_end_message():
    assert RunControl.end_message(5_000 * DT_NS, 5_000, 2.0) == (
        "end_time reached: stopped at t = 1.000000 s after 5000 steps; 2500 control periods per wall s")
    assert RunControl.end_message(0, 0, 0.0) == "end_time reached: stopped at t = 0.000000 s after 0 steps"


def test_disturbance_requests_checked_then_scheduled():
    """InjectDisturbance / ClearDisturbance in plain numbers (the simulator's service handlers)."""
    sch = DisturbanceSchedule()
    ok, message, id_ = sch.request((3.0, 4.0, 0.0), (0.0, 0.0, 0.5), -1.0, 0.1, 0.0, 7 * DT_NS, 10.0, 1.0)
    assert ok and id_ == 1
    assert message == "scheduled disturbance 1: Fx = 3 N, Fy = 4 N, Mz = 0.5 N m from t = 0.0014 s for 0.1 s"
    assert sch.wrench_at(7 * DT_NS).tolist() == [3.0, 4.0, 0.5]  # start_time < 0: now
    ok, message, id_ = sch.request((30.0, 40.0, 0.0), (0.0, 0.0, 0.0), 0.0, -1.0, 0.0, 0, 10.0, 1.0)
    assert (ok, id_) == (False, 0) and message == "rejected: |(force.x, force.y)| = 50 N exceeds max_force = 10 N"
    ok, message, id_ = sch.request((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 2.0, -1.0, 0.5, 0, 10.0, 1.0)
    assert ok and id_ == 2 and message.endswith("from t = 2 s until cleared, ramp 0.5 s")
    assert sch.clear_request(5) == (False, "no disturbance with id 5 (active ids: [1, 2])", 0)
    assert sch.clear_request(-1)[:1] == (False,) and sch.clear_request(-1)[1].startswith("rejected: id = -1")
    assert sch.clear_request(1) == (True, "cleared 1 disturbance(s)", 1)
    assert sch.clear_request(0) == (True, "cleared 1 disturbance(s)", 1) and not sch


@pytest.fixture(scope="module")
def sim():
    return Simulator(load_robot("3prrr"), dt=DT_NS * 1e-9, backend="numpy")


def test_reset_checked_moves_to_the_pose_at_rest(sim):
    sim.reset(PAPER_START, [0.0] * 3, [1, 1, 1])
    sim.step(np.full(6, 0.5), np.zeros(3))
    pose = [PAPER_START[0] + 0.01, PAPER_START[1] - 0.02, PAPER_START[2] - 0.05]
    state, message = reset_checked(sim, pose, [0.0] * 3, [1, 1, 1])
    assert state is not None and "reset to pose" in message
    assert np.allclose(state.pose, pose, atol=1e-9) and np.array_equal(sim.state.q, state.q)
    assert state.t == 0.0 and np.all(state.qd == 0.0)


@pytest.mark.parametrize("pose, zeta, branches, word", [
    ([0.0, 0.0, 0.0, 0.0], [0.0] * 3, [1, 1, 1], "pose"),
    ([PAPER_START[0], PAPER_START[1], PAPER_START[2]], [0.0] * 3, [1, 2, 1], "branches"),
    ([float("nan"), 0.0, 0.0], [0.0] * 3, [1, 1, 1], "pose"),
    ([50.0, 50.0, 0.0], [0.0] * 3, [1, 1, 1], ""),  # 50 m away: no assembly reaches it
])
def test_reset_checked_refuses_and_keeps_the_state(sim, pose, zeta, branches, word):
    before = sim.reset(PAPER_START, [0.0] * 3, [1, 1, 1])
    sim.step(np.full(6, 0.5), np.zeros(3))
    moved = sim.state
    state, message = reset_checked(sim, pose, zeta, branches)
    assert state is None and message.startswith("rejected: ") and word in message
    assert np.array_equal(sim.state.q, moved.q) and sim.state.t == moved.t != before.t
