"""The stamp rules of the control loop (``pkm_sim.lockstep``), without ROS: pairing by stamp
whatever the arrival order, only the newest state answered, a stamp going back resets,
a repeated stamp re-sends, and the realtime ages.

Truths: the protocol of docs/architecture.md and docs/ros.md written out by hand (the state
stamped t_k pairs with the setpoint stamped t_k and nothing else; a re-published state gets
the answer already sent), and stamps built here on the 0.2 ms grid.  The nodes' use of the
rules runs on real rclpy in tests/ros/test_ros_nodes.py, test_ros_processes.py and
test_launcher_faults.py (determinism, reset, respawn).
"""
from __future__ import annotations

import doctest
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from pkm_sim import lockstep
from pkm_sim.lockstep import Arrival, Freshness, StampPairer, StampSequence, classify

ROOT = Path(__file__).resolve().parents[2]
DT = 200_000  # ns, the default control period


def test_the_module_imports_without_rclpy():
    code = "import sys, pkm_sim.lockstep; sys.exit(int(any(m.split('.')[0] == 'rclpy' for m in sys.modules)))"
    res = subprocess.run([sys.executable, "-c", code], check=False, cwd=ROOT, capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr or "pkm_sim.lockstep pulled in rclpy"


def test_docstring_examples():
    res = doctest.testmod(lockstep, optionflags=doctest.ELLIPSIS)
    assert res.failed == 0 and res.attempted >= 6


@pytest.mark.parametrize("last, stamp, expected", [
    (None, 0, Arrival.NEW), (None, 5 * DT, Arrival.NEW),  # nothing handled yet (start, after a reset)
    (DT, 2 * DT, Arrival.NEW), (2 * DT, 2 * DT, Arrival.REPEAT), (2 * DT, 2 * DT - 1, Arrival.BACK),
    (7 * DT, 0, Arrival.BACK),
])
def test_a_stamp_is_new_repeated_or_back_in_time(last, stamp, expected):
    assert classify(last, stamp) is expected


# ----------------------------------------------------------------------------- the controller's side
def _answer(state: str, setpoint: str) -> str:
    return f"u({state},{setpoint})"


def _run(n: int, rng: random.Random, shuffle_setpoints: bool) -> list[str]:
    """A lockstep run of ``n`` periods through one pairer: the simulator sends the state k only
    once state k-1 is answered; the planner's setpoints come ahead, in bursts of random size
    between the states (shuffled within the run if ``shuffle_setpoints``)."""
    p: StampPairer[str, str, str] = StampPairer()
    setpoints = [(k * DT, f"sp{k}") for k in range(n)]
    if shuffle_setpoints:
        rng.shuffle(setpoints)
    answers: list[str] = []

    def pair(stamp: int) -> None:
        x, sp = p.take(stamp)
        u = _answer(x, sp)
        p.answered(stamp, u)
        answers.append(u)

    for k in range(n):
        for _ in range(rng.randint(0, 3)):  # some setpoints come before the state ...
            if setpoints:
                s, sp = setpoints.pop(0)
                if p.put_setpoint(s, sp):
                    pair(s)
        assert p.arrive(k * DT) is Arrival.NEW
        if p.put_state(k * DT, f"x{k}"):
            pair(k * DT)
        while len(answers) < k + 1:  # ... the rest after it: the simulator waits for the answer
            s, sp = setpoints.pop(0)
            if p.put_setpoint(s, sp):
                pair(s)
    return answers


@pytest.mark.parametrize("shuffle_setpoints", [False, True])
def test_each_state_is_answered_with_the_setpoint_of_its_stamp_whatever_the_arrival_order(shuffle_setpoints):
    expected = [_answer(f"x{k}", f"sp{k}") for k in range(60)]
    for seed in range(20):
        assert _run(60, random.Random(seed), shuffle_setpoints) == expected, seed


def test_a_state_waits_for_its_setpoint_and_never_takes_another():
    p: StampPairer[str, str, str] = StampPairer()
    assert not p.put_setpoint(3 * DT, "sp3")
    assert not p.put_state(2 * DT, "x2")  # the setpoint of 3 is no answer to the state of 2
    assert p.ready() is None
    assert p.put_setpoint(2 * DT, "sp2")
    assert p.ready() == 2 * DT and p.take(2 * DT) == ("x2", "sp2")
    assert p.held() == (0, 1)  # the setpoint of 3 stays for its state


def test_a_newer_state_supersedes_the_unanswered_one():
    """A backlog of states (a controller that was busy) gets one answer: to the newest."""
    p: StampPairer[str, str, str] = StampPairer()
    for k in range(1, 6):
        p.put_setpoint(k * DT, f"sp{k}")
    for k in range(1, 6):
        assert p.arrive(k * DT) is Arrival.NEW  # nothing answered yet
        p.put_state(k * DT, f"x{k}")
    assert p.ready() == 5 * DT and p.held() == (1, 5)
    assert p.take(5 * DT) == ("x5", "sp5")
    p.answered(5 * DT, "u5")
    assert p.ready() is None and p.last == 5 * DT


def test_a_repeated_state_gets_the_same_answer_again():
    p: StampPairer[str, str, str] = StampPairer()
    p.put_setpoint(0, "sp0")
    p.put_state(0, "x0")
    p.take(0)
    p.answered(0, "u0")
    assert p.arrive(0) is Arrival.REPEAT and p.resend(0) == ["u0"]
    assert p.arrive(0) is Arrival.REPEAT and p.resend(0) == ["u0"]  # every time it comes again
    p.put_setpoint(DT, "sp1")
    p.put_state(DT, "x1")
    p.take(DT)
    p.answered(DT, "u1")
    assert p.arrive(DT) is Arrival.REPEAT and p.resend(0) == ["u1"]  # only the last answer is kept


def test_a_stamp_going_back_resets_the_pairer():
    """A reset: what was held from before the new stamp goes, what is newer (the new run's
    setpoints, published ahead) stays, and the new run pairs from the start."""
    p: StampPairer[str, str, str] = StampPairer()
    for k in range(10):
        p.put_setpoint(k * DT, f"sp{k}")
    for k in range(6):
        p.arrive(k * DT)
        p.put_state(k * DT, f"x{k}")
        p.take(k * DT)
        p.answered(k * DT, f"u{k}")
    p.arrive(6 * DT)
    p.put_state(6 * DT, "x6")  # pending: its answer never comes before the reset
    assert p.arrive(3 * DT) is Arrival.BACK
    assert p.last is None and p.resend(0) == [] and p.ready() is None
    assert p.held() == (0, 4)  # those of 6..9 stay (newer than the new stamp: the new run may use them)
    assert p.arrive(3 * DT) is Arrival.NEW  # not a repeat: nothing answered since the reset
    assert not p.put_state(3 * DT, "x3'")
    assert p.put_setpoint(3 * DT, "sp3'") and p.take(3 * DT) == ("x3'", "sp3'")


def test_old_setpoints_are_bounded():
    p: StampPairer[str, str, str] = StampPairer(keep=4, prune_from=2)
    for k in range(4):
        p.put_setpoint(k * DT, "sp")
    p.put_state(DT, "x")
    p.take(DT)
    p.answered(DT, "u")  # 3 held, more than prune_from: the one before the answered state goes
    assert p.held() == (0, 2)
    for k in range(10, 20):
        p.put_setpoint(k * DT, "sp")  # ahead: kept up to twice keep, then the oldest keep go (at 16)
    assert p.held()[1] == 8
    assert not p.put_setpoint(0, "old")  # before the last answer, not pending, more than keep held: refused
    assert p.held()[1] == 8


# ----------------------------------------------------------------------------- the planner's side
def test_a_repeated_clock_resends_from_that_stamp_on_in_stamp_order():
    seq: StampSequence[str] = StampSequence()
    assert seq.arrive(0) is Arrival.NEW
    seq.mark(0)
    for k in (3, 1, 0, 2, 5, 4):
        seq.sent(k * DT, f"sp{k}")
    assert seq.arrive(DT) is Arrival.NEW
    seq.mark(DT)
    seq.forget_before(DT)
    assert seq.sent_count() == 5
    assert seq.arrive(DT) is Arrival.REPEAT
    assert seq.resend(DT) == ["sp1", "sp2", "sp3", "sp4", "sp5"]
    assert seq.resend(DT + 1) == ["sp2", "sp3", "sp4", "sp5"]  # between grid points: from the next one
    assert seq.arrive(0) is Arrival.BACK and seq.sent_count() == 0 and seq.last is None


def test_a_restarted_controller_resumes_from_what_the_others_resend():
    """The controller dies before answering the state of t_3; a new one starts with nothing.
    On the effort timeout the simulator re-publishes the state and the clock of t_3: the
    planner (a repeated clock) re-sends its setpoints from t_3 on, and the new controller
    (for which the state is new) pairs the state of t_3 with the setpoint of t_3."""
    planner: StampSequence[tuple[int, str]] = StampSequence()
    old: StampPairer[str, str, str] = StampPairer()
    for k in range(4):  # the clocks of t_0 .. t_3; the setpoints of t_0 .. t_9 go out at t_0
        assert planner.arrive(k * DT) is Arrival.NEW
        planner.mark(k * DT)
        if k == 0:
            for j in range(10):
                planner.sent(j * DT, (j * DT, f"sp{j}"))
                old.put_setpoint(j * DT, f"sp{j}")
        if k < 3:
            old.arrive(k * DT)
            old.put_state(k * DT, f"x{k}")
            old.take(k * DT)
            old.answered(k * DT, f"u{k}")
    new: StampPairer[str, str, str] = StampPairer()
    assert new.arrive(3 * DT) is Arrival.NEW and not new.put_state(3 * DT, "x3")  # the re-published state
    assert planner.arrive(3 * DT) is Arrival.REPEAT  # the re-published clock
    resent = planner.resend(3 * DT)
    assert [s for s, _ in resent] == [j * DT for j in range(3, 10)]
    done = [s for s, sp in resent if new.put_setpoint(s, sp)]
    assert done == [3 * DT] and new.take(3 * DT) == ("x3", "sp3")


# ----------------------------------------------------------------------------- the simulator's side
def test_lockstep_efforts_answer_only_the_state_of_their_stamp():
    assert lockstep.answers(4 * DT, 4 * DT)
    assert not lockstep.answers(3 * DT, 4 * DT)  # an answer to a re-published older state
    assert not lockstep.answers(5 * DT, 4 * DT)


def test_realtime_ages():
    """The rules of test_ros_nodes.py::test_realtime_simulator_ignores_late_and_out_of_order_efforts,
    at the stamps of the node: 20 periods simulated, effort_max_age 3."""
    age = 3 * DT
    now = 20 * DT
    assert lockstep.realtime_answer(16 * DT, now, None, age) is Freshness.LATE
    assert lockstep.realtime_answer(21 * DT, now, None, age) is Freshness.AHEAD
    assert lockstep.realtime_answer(17 * DT, now, None, age) is Freshness.FRESH  # just in time
    assert lockstep.realtime_answer(17 * DT, now, 17 * DT, age) is Freshness.FRESH  # the same state again
    assert lockstep.realtime_answer(18 * DT, now, 19 * DT, age) is Freshness.OUT_OF_ORDER
    assert lockstep.realtime_answer(15 * DT, now, 19 * DT, age) is Freshness.OUT_OF_ORDER  # before late
    assert lockstep.held_answer_current(19 * DT, 22 * DT, age)
    assert not lockstep.held_answer_current(19 * DT, 22 * DT + 1, age)
    assert not lockstep.held_answer_current(None, 0, age)  # none applied since the start or a reset


def test_realtime_answers_keep_the_applied_stamp_and_say_why_once():
    """The simulator's realtime side (pkm_sim.lockstep.RealtimeAnswers): what is applied, what is
    ignored with which line, and the stale line said once per applied answer."""
    ra = lockstep.RealtimeAnswers()
    now = 20 * DT
    ok, why = ra.accept(16 * DT, now, 3, DT)
    assert not ok and why == ("ignored efforts answering the state at t = 0.003200 s at t = 0.004000 s: "
                              "more than 3 periods late") and ra.applied is None
    ok, why = ra.accept(21 * DT, now, 3, DT)
    assert not ok and why.endswith(": a state not simulated yet")
    assert ra.accept(19 * DT, now, 3, DT) == (True, None) and ra.applied == 19 * DT
    assert ra.accept(18 * DT, now, 3, DT) == (False, None) and ra.applied == 19 * DT  # out of order: silent
    assert ra.current(22 * DT, 3 * DT) == (True, None)
    ok, why = ra.current(23 * DT, 3 * DT)
    assert not ok and why == ("efforts answering t = 0.003800 s are stale at t = 0.004600 s: "
                              "applying zero efforts until fresh ones come")
    assert ra.current(24 * DT, 3 * DT) == (False, None)  # said once
    assert ra.accept(24 * DT, 24 * DT, 3, DT) == (True, None)
    assert ra.current(28 * DT, 3 * DT)[1] is not None  # a new applied answer goes stale: said again
    ra.applied = None  # a reset
    assert ra.current(0, 3 * DT) == (False, None)  # nothing applied yet: zero efforts, nothing to say
