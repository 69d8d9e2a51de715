"""The simulator's session (:class:`pkm_sim.simulation_loop.SimulationLoop`) without rclpy: lockstep
against the simulator stepped directly, stale answers, paused step requests, the checked reset,
end of run, the effort watch and the realtime deadline."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pkm_sim.ros.parameters import SIMULATOR_PARAMETERS, simulator_from_parameters
from pkm_sim.simulation_loop import SimulationLoop

ROOT = Path(__file__).resolve().parents[2]
DT = 200_000  # ns, the default control period
EFFORT = np.array([0.2, -0.1, 0.05, 1.0, -0.5, 0.3])  # N m, N


class Recorded:
    """The loop's outputs, kept: every published (k, stamp, state), restarts, statuses."""

    def __init__(self) -> None:
        self.published: list[tuple[int, int, object]] = []
        self.restarts = 0
        self.statuses: list[tuple[int, str]] = []

    def restart(self, state) -> None:
        self.restarts += 1

    def first_state(self) -> None:
        pass

    def publish(self, k, stamp_ns, state, wrench) -> None:
        self.published.append((k, stamp_ns, state))

    def status(self, level, message, stamp_ns, k) -> None:
        self.statuses.append((level, message))


class Clock:
    """Wall time in s, moved by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def make_loop(**changes):
    params = {s.name: s.default for s in SIMULATOR_PARAMETERS} | {"wait_for_subscribers": False} | changes
    out, clock = Recorded(), Clock()
    return SimulationLoop(simulator_from_parameters(params), params, out, clock), out, clock


def started(**changes):
    loop, out, clock = make_loop(**changes)
    assert loop.watchdog(lambda: True) and loop.started
    return loop, out, clock


def test_the_module_imports_without_rclpy():
    code = ("import sys, pkm_sim.simulation_loop, pkm_sim.ros.parameters; "
            "sys.exit(int(any(m.split('.')[0] == 'rclpy' for m in sys.modules)))")
    res = subprocess.run([sys.executable, "-c", code], check=False, cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr or "pkm_sim.simulation_loop pulled in rclpy"


def test_lockstep_steps_once_per_answer_exactly_as_the_simulator():
    loop, out, _ = started()
    assert [(k, ns) for k, ns, _ in out.published] == [(0, 0)]  # the first state
    for k in range(5):
        assert loop.take_efforts(k * DT, EFFORT * (k + 1)) is None
    assert [(k, ns) for k, ns, _ in out.published] == [(k, k * DT) for k in range(6)]
    ref = simulator_from_parameters({s.name: s.default for s in SIMULATOR_PARAMETERS})
    ref.reset(*loop.initial)
    for k in range(5):
        want = ref.step(EFFORT * (k + 1))
    assert np.array_equal(loop.state.q, want.q) and np.array_equal(loop.state.qd, want.qd)


def test_an_answer_to_an_older_state_is_not_used_again():
    loop, out, _ = started()
    loop.take_efforts(0, EFFORT)
    loop.take_efforts(0, 2 * EFFORT)  # answers the state of t = 0 again: already used
    assert loop.k == 1 and len(out.published) == 2 and np.array_equal(loop._last_effort, EFFORT)


def test_paused_step_requests_take_exactly_their_steps_then_answer():
    loop, out, _ = make_loop(start_paused=True)
    assert not loop.watchdog(lambda: True) and not loop.started  # paused before the first state
    loop.set_run_state("playing")
    assert loop.watchdog(lambda: True)
    loop.set_run_state("paused")
    loop.take_efforts(0, EFFORT)
    assert loop.k == 0 and loop.waiting_for_efforts() is False  # paused: the answer waits
    settled = []
    loop.settle_soon = lambda: settled.extend(loop.settle())
    ok, message, held = loop.request_steps(3, "token", wait=True)
    assert ok and held and loop.k == 1  # the answer that came while paused is taken at once
    for k in range(1, 5):
        loop.take_efforts(k * DT, EFFORT)
    assert loop.k == 3 and settled == [("token", True, "3 step(s) taken: t = 0.000600 s")]
    assert loop.request_steps(0, None, wait=False)[0] is False
    assert loop.status().state == "paused" and loop.status().step == 3


def test_a_refused_reset_changes_nothing_and_a_reset_restarts_at_zero():
    loop, out, _ = started()
    loop.take_efforts(0, EFFORT)
    before = loop.state
    ok, message = loop.reset_to([5.0, 5.0, 0.0], [0.0, 0.0, 0.0], [1, 1, 1])
    assert not ok and message.startswith("rejected") and loop.state is before and loop.k == 1
    ok, message = loop.reset_to(*loop.initial)
    assert ok and loop.k == 0 and loop.stamp == 0 and out.restarts == 2
    assert out.published[-1][:2] == (0, 0)  # the state at t = 0 goes out again


def test_end_time_finishes_the_run_with_its_message():
    loop, out, _ = started(end_time=3 * DT * 1e-9)
    for k in range(5):
        loop.take_efforts(k * DT, EFFORT)
    assert loop.k == 3 and loop.run.finished
    assert out.statuses[-1][1].startswith("end_time reached: stopped at t = 0.000600 s after 3 steps")


@pytest.mark.parametrize("action", ["wait", "hold"])
def test_a_late_answer_is_reported_then_waited_for_or_held(action):
    loop, out, clock = started(lockstep_timeout_action=action, effort_timeout=0.5)
    loop.take_efforts(0, EFFORT)
    clock.now += 0.6
    loop.watchdog(lambda: True)
    assert out.statuses[-1][0] == 1 and "no efforts for t = 0.000200 s within 0.5 s" in out.statuses[-1][1]
    assert loop.k == (2 if action == "hold" else 1) and len(out.published) == 3  # held a step, or re-published
    loop.take_efforts(loop.stamp, EFFORT)
    assert out.statuses[-1][1].endswith("loop resumed")


def test_realtime_steps_on_its_deadline_with_zero_efforts_until_fresh_ones_come():
    loop, out, _ = started(mode="realtime")
    assert loop.deadline_ns() is not None
    loop.on_deadline()
    assert loop.k == 1 and loop.periods.zero_periods == 1  # no efforts yet: zero
    loop.take_efforts(loop.stamp, EFFORT)
    loop.on_deadline()
    assert loop.k == 2 and loop.periods.zero_periods == 1
