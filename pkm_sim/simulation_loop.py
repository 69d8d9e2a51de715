"""One simulation session (ROS-free): the simulator stepped on the efforts that answer its published
state (``lockstep``) or every control period of wall time (``realtime``), under the disturbance
schedule, with the run control (play, pause, step requests, end of run), the effort watch, the
start gate and the checked reset.

The node hands it what comes in (efforts, timer ticks, service requests as plain values) and
it publishes through its :class:`LoopOutputs`; the stamp rules are :mod:`pkm_sim.lockstep`'s.
Every public method takes :attr:`SimulationLoop.lock` (the executor thread and the wait-set
loop both call in).
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from . import lockstep
from .disturbance import DisturbanceSchedule, startup_disturbance
from .errors import ConvergenceError
from .period_clock import PeriodClock
from .run_control import EffortWatch, RunControl, StartGate, reset_checked
from .sim_state import SimState
from .sim_time import period_ns
from .simulator import Simulator

__all__ = ["LoopOutputs", "LoopStatus", "SimulationLoop"]

_ZERO_EFFORT = np.zeros(6)  # N m, N: applied instead of stale efforts (never written)


class LoopOutputs(Protocol):
    """Where a :class:`SimulationLoop` puts what it reaches (the node's publishers and log)."""

    def restart(self, state: SimState) -> None:
        """A run (re)starts at t = 0 from ``state``, at rest."""

    def first_state(self) -> None:
        """The first state of the session goes out next."""

    def publish(self, k: int, stamp_ns: int, state: SimState, wrench: np.ndarray) -> None:
        """The state of period ``k``, stamped ``stamp_ns``, under ``wrench`` [Fx N, Fy N, Mz N m]."""

    def status(self, level: int, message: str, stamp_ns: int, k: int) -> None:
        """A status change: ``level`` 0 info, 1 warning, 2 error."""


@dataclass(frozen=True)
class LoopStatus:
    """What GetSimulationState reports."""

    state: str  #: finished, playing or paused
    stamp_ns: int
    step: int
    mode: str
    failure: str
    message: str


class SimulationLoop:
    """The session of ``sim`` with the simulator parameters ``params`` (read live: :meth:`set_parameters`).

    ``clock``: wall time in s (``time.monotonic``), for the effort watch and the start gate.
    :attr:`settle_soon` is called (from any thread) when waiting step requests can be answered
    (:meth:`settle`); the services set it.
    """

    def __init__(self, sim: Simulator, params: Mapping[str, Any], outputs: LoopOutputs,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.lock = threading.RLock()
        self.sim = sim
        self.params = dict(params)
        self.outputs = outputs
        self._clock = clock
        self.settle_soon: Callable[[], None] = lambda: None
        self.dt_ns = period_ns("control_period", params["control_period"])
        self.mode = params["mode"]
        #: the start (pose, zeta, branches) a reset without values goes back to
        self.initial = (list(params["initial_pose"]), list(params["initial_zeta"]), [int(b) for b in params["branches"]])
        self.disturbances = DisturbanceSchedule()
        self.run = RunControl(playing=not params["start_paused"])
        self.started = False  # the first state is out
        self.core_time = 0.0  # s of CPU time (the stepping thread) in Simulator.step
        self.periods = PeriodClock()  # realtime: the wall-clock periods and their lateness
        self._gate = StartGate()
        self._watch = EffortWatch(clock())
        self._answers = lockstep.RealtimeAnswers()  # realtime: the state the applied efforts answer
        self._first_step_wall: float | None = None
        self._restart(sim.reset(*self.initial))

    # ------------------------------------------------------------------ the session's state
    def _restart(self, state: SimState) -> None:
        self.state = state
        self.k = 0
        self.stamp = 0
        self._effort_now: np.ndarray | None = None  # lockstep: the efforts answering the current state
        self._last_effort = np.zeros(6)
        self._answers.applied = None
        self.outputs.restart(state)
        self.run.reset()
        self.disturbances.reset(startup_disturbance(self.params))

    def wall_period(self) -> float:
        """s of wall time per control period in realtime mode."""
        return self.dt_ns * 1e-9 / self.params["realtime_factor"]

    def check_period(self) -> float:
        """s between two calls of :meth:`watchdog`."""
        return EffortWatch.check_period(self.started, self.params["effort_timeout"])

    def set_parameters(self, changes: Mapping[str, Any]) -> None:
        """Checked run-time changes of the parameters, read from the next period on."""
        with self.lock:
            self.params.update(changes)

    def _publish(self) -> None:
        self.outputs.publish(self.k, self.stamp, self.state, self.disturbances.wrench_at(self.stamp))
        self._watch.published = self._clock()

    def _status(self, level: int, message: str) -> None:
        self.run.status = message
        self.outputs.status(level, message, self.stamp, self.k)

    # ------------------------------------------------------------------ stepping
    def _can_step(self) -> bool:
        return self.started and self.run.can_step()

    def _advance(self, effort: np.ndarray) -> None:
        """One control period under ``effort`` (held) and the wrench scheduled at the current stamp."""
        w = self.disturbances.wrench_at(self.stamp)
        t0 = time.thread_time()
        try:
            self.state = self.sim.step(effort, w)
            self.core_time += time.thread_time() - t0
        except (ConvergenceError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            self._status(2, self.run.fail(self.stamp, exc))
            if self.run.must_settle():
                self.settle_soon()
            return
        if self.k == 0:
            self._first_step_wall = self._clock()
        self.k += 1
        self.stamp = self.k * self.dt_ns
        self._effort_now = None
        finished = self.run.stepped(self.stamp, self.params["end_time"])
        self._publish()
        if self.run.must_settle():
            self.settle_soon()
        if finished:
            wall = self._clock() - self._first_step_wall if self._first_step_wall else 0.0
            self._status(0, self.run.end_message(self.stamp, self.k, wall)
                         + (self.periods.summary() if self.mode == "realtime" else ""))

    def take_efforts(self, stamp_ns: int, effort: np.ndarray) -> str | None:
        """Efforts (6,) answering the state stamped ``stamp_ns``: in lockstep the step they answer is
        taken; in realtime they apply while fresh.  Returns a note for the log, or None."""
        with self.lock:
            note = None
            if self.mode == "realtime":
                ok, note = self._answers.accept(stamp_ns, self.stamp, self.params["effort_max_age"], self.dt_ns)
                if not ok:
                    return note
            if self._watch.arrived(self._clock()):
                self._status(0, f"efforts received again at t = {self.stamp * 1e-9:.6f} s: loop resumed")
            if self.mode == "realtime":
                self._last_effort = effort  # applied from the next period on
                return note
            if not lockstep.answers(stamp_ns, self.stamp):
                return None  # an answer to an older state (e.g. a re-published one): already used
            self._last_effort = effort
            self._effort_now = effort
            if self._can_step():
                self._advance(effort)
            return None

    def watchdog(self, connected: Callable[[], bool]) -> bool:
        """The periodic check: the start (once ``connected()``, with ``wait_for_subscribers``), then the
        effort watch (warn, hold or re-publish).  True when the first state went out."""
        with self.lock:
            now = self._clock()
            if not self.started:
                if not self._gate.ready(now, self.run, self.params["wait_for_subscribers"], connected):
                    return False
                self._start()
                return True
            realtime = self.mode == "realtime"
            if not self._can_step() or not realtime and self._effort_now is not None:
                return False
            act, warning = self._watch.check(now, self.params["effort_timeout"], realtime,
                                             self.params["lockstep_timeout_action"] == "hold", self.stamp)
            if warning:
                self._status(1, warning)
            if act == "hold":
                self._advance(self._last_effort)
            elif act == "resend":
                self._publish()  # a restarted controller or planner picks up from here
            return False

    def _start(self) -> None:
        self.outputs.first_state()
        self.started = True
        self._publish()
        self._watch.last_effort = self._clock()
        if self.mode == "realtime":
            self.periods.start(int(self.wall_period() * 1e9))
        self._status(0, f"running: first state published at t = {self.stamp * 1e-9:.6f} s")

    def deadline_ns(self) -> int | None:
        """Realtime: the monotonic time (ns) of the next period's step; None in lockstep."""
        return self.periods.next_ns if self.mode == "realtime" else None

    def on_deadline(self) -> str | None:
        """Realtime: the deadline passed; the period is ticked and stepped (:meth:`realtime_step`)."""
        self.periods.tick(int(self.wall_period() * 1e9))
        return self.realtime_step()

    def realtime_step(self) -> str | None:
        """Realtime: one period with the held efforts, or zero efforts if they are stale or timed out.
        Returns a note for the log, or None."""
        with self.lock:
            if not self._can_step():
                return None
            effort, note = self._last_effort, None
            fresh = not self._watch.zeroed
            if fresh:
                fresh, note = self._held_efforts_fresh()
            if not fresh:
                effort = _ZERO_EFFORT
                self.periods.zero_periods += 1
            self._advance(effort)
            return note

    def _held_efforts_fresh(self) -> tuple[bool, str | None]:
        """Realtime: do the held efforts answer a state at most ``effort_max_age`` periods old? (and a note)"""
        return self._answers.current(self.stamp, self.params["effort_max_age"] * self.dt_ns)

    # ------------------------------------------------------------------ what the services ask
    def reset_to(self, pose: Sequence[float], zeta: Sequence[float], branches: Sequence[int]) -> tuple[bool, str]:
        """Back to a state at rest at t = 0: (success, message); a refused request changes nothing."""
        with self.lock:
            state, message = reset_checked(self.sim, pose, zeta, branches)
            if state is None:
                return False, message
            self._restart(state)
            self._status(0, message)
            if self.started:
                self._publish()
            return True, message

    def _resume(self) -> None:
        """After play or a step request: take the step whose efforts came while paused."""
        if self.mode == "lockstep" and self._effort_now is not None and self._can_step():
            self._advance(self._effort_now)
        if self.mode == "realtime" and self.started:
            self.periods.start(int(self.wall_period() * 1e9))
            self._watch.last_effort = self._clock()

    def request_steps(self, steps: Any, token: Any, wait: bool) -> tuple[bool, str, bool]:
        """StepSimulation: (success, message, held): ``held``, ``token`` is answered by :meth:`settle`
        once the steps are taken or cannot be."""
        with self.lock:
            ok, message, target = self.run.request_steps(steps)
            if not ok:
                return False, message, False
            self._resume()
            if wait and self.run.steps_taken < target:
                self.run.wait_for(target, steps, token)
                return True, message, True
            return True, self.run.taken_message(steps, self.stamp) if wait else message, False

    def set_run_state(self, state: str) -> tuple[bool, str]:
        """SetSimulationState: ``playing``, ``paused`` or ``stopped`` (paused and reset to the start)."""
        with self.lock:
            if state == "playing":
                message = self.run.play()
                self._resume()
                return True, message
            message = self.run.pause(self.stamp)
            if state == "paused":
                return True, message
            ok, message = self.reset_to(*(list(v) for v in self.initial))
            return ok, ("stopped: " + message) if ok else message

    def settle(self) -> list[tuple[Any, bool, str]]:
        """The waiting step requests that can be answered: (token, success, message) each."""
        with self.lock:
            return self.run.settle(self.stamp)

    def waiting_for_efforts(self) -> bool:
        """Lockstep: is the loop waiting for the efforts answering its state?"""
        return (self.mode == "lockstep" and self.started and self._effort_now is None and not self.run.finished
                and self._can_step())

    def status(self) -> LoopStatus:
        """The session as GetSimulationState reports it."""
        with self.lock:
            return LoopStatus(self.run.state(), self.stamp, self.k, self.mode, self.run.failure,
                              self.run.status + ("; waiting for efforts" if self.waiting_for_efforts() else ""))

    def inject_disturbance(self, force: tuple[float, float, float], torque: tuple[float, float, float],
                           start_time: float, duration: float, ramp: float) -> tuple[bool, str, int]:
        """InjectDisturbance, checked against ``max_force`` and ``max_torque``: (success, message, id)."""
        with self.lock:
            return self.disturbances.request(force, torque, start_time, duration, ramp, self.stamp,
                                             self.params["max_force"], self.params["max_torque"])

    def clear_disturbance(self, id_: int) -> tuple[bool, str, int]:
        """ClearDisturbance (0: all): (success, message, how many were cleared)."""
        with self.lock:
            return self.disturbances.clear_request(id_)
