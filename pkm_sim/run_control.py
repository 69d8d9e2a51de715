"""Run control of a simulation (ROS-free): play, pause, step N, stop at ``end_time``.

The bookkeeping behind the simulator's StepSimulation, SetSimulationState and
GetSimulationState services (:class:`RunControl`: whether a step may be taken, how many paused
steps are left, whether the run finished, which waiting StepSimulation requests can be
answered), the wall-time watch on the efforts (:class:`EffortWatch`: when the node warns,
holds or applies zero efforts), the start-up gate (:class:`StartGate`) and the checked reset
(:func:`reset_checked`): the parts of :class:`pkm_sim.simulation_loop.SimulationLoop`.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

from .sim_time import seconds_to_ns
from .errors import ConvergenceError
from .service_limits import check_reset, check_steps
from .sim_state import SimState
from .simulator import Simulator

__all__ = ["RunControl", "EffortWatch", "StartGate", "reset_checked"]


def _t(stamp_ns: int) -> str:
    return f"t = {stamp_ns * 1e-9:.6f} s"


class RunControl:
    """Play/pause/step/finished state of one run; ``steps_taken`` counts every step since start.

    ``status`` is the latest status text (the node's diagnostics message, GetSimulationState).
    StepSimulation requests with ``wait_until_done`` wait as ``(target steps_taken, steps asked,
    token)``; :meth:`settle` hands back the tokens (the node's responses) that can be answered.

    >>> run = RunControl(playing=False)   # start_paused
    >>> run.can_step(), run.request_steps(2)
    (False, (True, '2 step(s) scheduled', 2))
    >>> run.stepped(200_000, end_time=0.0), run.stepped(400_000, end_time=0.0), run.can_step()
    (False, False, False)
    """

    def __init__(self, playing: bool = True) -> None:
        self.playing = playing
        self.steps_left = 0  # StepSimulation while paused
        self.finished = False
        self.failure = ""  # why the run stopped on an error ("" while it has not)
        self.status = "starting"
        self.steps_taken = 0
        self._waiters: list[tuple[int, int, Any]] = []

    # ------------------------------------------------------------------ queries
    def can_step(self) -> bool:
        """May a step be taken now (playing, or paused with steps left, and not finished)?"""
        return not self.finished and (self.playing or self.steps_left > 0)

    def state(self) -> str:
        """``"finished"``, ``"playing"`` or ``"paused"`` (GetSimulationState.state)."""
        return "finished" if self.finished else ("playing" if self.playing else "paused")

    # ------------------------------------------------------------------ commands
    def play(self) -> str:
        self.playing = True
        return "playing"

    def pause(self, stamp_ns: int) -> str:
        """Pause: the steps left of a StepSimulation are dropped (their waiters get interrupted)."""
        self.playing = False
        self.steps_left = 0
        return f"paused at {_t(stamp_ns)}"

    def request_steps(self, steps: Any) -> tuple[bool, str, int]:
        """StepSimulation(steps): (success, message, steps_taken at which the steps are all taken)."""
        why = check_steps(steps)
        if why:
            return False, f"rejected: {why}", self.steps_taken
        if self.playing:
            return False, "rejected: the simulation is playing; pause it first", self.steps_taken
        if self.finished:
            return False, f"rejected: the simulation has finished ({self.status})", self.steps_taken
        self.steps_left += steps
        return True, f"{self.steps_left} step(s) scheduled", self.steps_taken + self.steps_left

    def wait_for(self, target: int, steps: int, token: Any) -> None:
        """Hold ``token`` (a StepSimulation response) until ``steps_taken`` reaches ``target`` or cannot."""
        self._waiters.append((target, steps, token))

    @staticmethod
    def taken_message(steps: int, stamp_ns: int) -> str:
        return f"{steps} step(s) taken: {_t(stamp_ns)}"

    def reset(self) -> None:
        """Back to t = 0: not finished, no failure (playing and steps left are kept)."""
        self.finished = False
        self.failure = ""

    # ------------------------------------------------------------------ the loop
    def stepped(self, stamp_ns: int, end_time: float) -> bool:
        """Count a step that reached ``stamp_ns`` (ns); True if the run finished (``end_time`` s, 0 = never)."""
        self.steps_taken += 1
        if self.steps_left > 0 and not self.playing:
            self.steps_left -= 1
        if end_time > 0.0 and stamp_ns >= seconds_to_ns(end_time):
            self.finished = True
        return self.finished

    @staticmethod
    def end_message(stamp_ns: int, steps: int, wall_s: float) -> str:
        """The status when ``end_time`` was reached at ``stamp_ns`` after ``steps`` steps in ``wall_s`` s (wall)."""
        rate = f"; {steps / wall_s:.0f} control periods per wall s" if wall_s > 0 else ""
        return f"end_time reached: stopped at {_t(stamp_ns)} after {steps} steps{rate}"

    def fail(self, stamp_ns: int, why: object) -> str:
        """The step from ``stamp_ns`` failed: the run is finished; returns the failure text."""
        self.finished = True
        self.failure = f"simulation stopped at {_t(stamp_ns)}: {why}"
        return self.failure

    def must_settle(self) -> bool:
        """Can a waiting StepSimulation be answered (its steps taken, or the run finished)?"""
        return bool(self._waiters) and (self.finished or self.steps_taken >= self._waiters[0][0])

    def settle(self, stamp_ns: int) -> list[tuple[Any, bool, str]]:
        """The waiters whose steps were taken or cannot be taken any more: (token, success, message) each."""
        done, keep = [], []
        for target, n, token in self._waiters:
            if self.steps_taken >= target:
                done.append((token, True, self.taken_message(n, stamp_ns)))
            elif self.finished or self.playing or self.steps_left == 0:
                why = ("the simulation finished: " + self.status if self.finished
                       else "the simulation plays again" if self.playing else "paused or stopped")
                taken = max(n - (target - self.steps_taken), 0)
                done.append((token, False, f"interrupted after {taken} of {n} step(s): {why}"))
            else:
                keep.append((target, n, token))
        self._waiters = keep
        return done


class EffortWatch:
    """Wall-time watch on the efforts (times in s of ``time.monotonic``), ``timeout`` = ``effort_timeout``.

    Lockstep: when the answer to the published state is ``timeout`` late, the node warns once and
    then waits (re-publishes) or holds (steps with the last efforts) at every check.  Realtime:
    when no efforts came for ``timeout``, zero efforts apply until efforts come again.

    >>> w = EffortWatch(now=0.0)
    >>> w.lockstep_late(0.4, timeout=0.5), w.lockstep_late(0.6, 0.5), w.lockstep_late(0.7, 0.5)
    ((False, False), (True, True), (True, False))
    >>> w.arrived(0.8), w.arrived(0.9)   # the first efforts after a timeout resume the loop
    (True, False)
    """

    def __init__(self, now: float) -> None:
        self.last_effort = now  # s, when efforts last came (or the loop (re)started)
        self.published = now  # s, when the state was last published
        self.zeroed = False  # realtime: applying zero efforts after a timeout
        self.warned = False  # lockstep: the timeout of the current wait was reported

    #: s between checks before the first state is out: the start gate's resolution
    START_CHECK_PERIOD = 0.02
    #: s, the longest period between checks once running
    MAX_CHECK_PERIOD = 0.1

    @classmethod
    def check_period(cls, started: bool, timeout: float) -> float:
        """s between two calls of :meth:`check` (the simulator's watchdog timer): 0.02 until the
        first state is out, then ``timeout`` / 5 within [0.02, 0.1].  A check costs an executor
        spin; once running it only has to see a timeout of ``timeout`` s in time, and a hold
        steps once per check.

        >>> EffortWatch.check_period(False, 0.5), EffortWatch.check_period(True, 0.5)
        (0.02, 0.1)
        >>> EffortWatch.check_period(True, 0.3), EffortWatch.check_period(True, 0.05)
        (0.06, 0.02)
        """
        if not started:
            return cls.START_CHECK_PERIOD
        return min(cls.MAX_CHECK_PERIOD, max(cls.START_CHECK_PERIOD, timeout / 5.0))

    def arrived(self, now: float) -> bool:
        """Efforts came at ``now``: True if they end a timeout (the loop resumes)."""
        resumed = self.zeroed or self.warned
        self.zeroed = self.warned = False
        self.last_effort = now
        return resumed

    def realtime_silent(self, now: float, timeout: float) -> bool:
        """Realtime: True once (until efforts come) when none came for more than ``timeout``."""
        if self.zeroed or now - self.last_effort <= timeout:
            return False
        self.zeroed = True
        return True

    def lockstep_late(self, now: float, timeout: float) -> tuple[bool, bool]:
        """Lockstep, the answer to the published state missing: (more than ``timeout`` late, first time so)."""
        if now - self.published <= timeout:
            return False, False
        first, self.warned = not self.warned, True
        return True, first

    def check(self, now: float, timeout: float, realtime: bool, hold: bool, stamp_ns: int) -> tuple[str | None, str | None]:
        """The watchdog, while a step may be taken (lockstep: and the answer to the state published at
        ``stamp_ns`` is missing): (what to do, the warning to give), each None for nothing.

        Realtime: no action (zero efforts apply, :attr:`zeroed`), the warning once when no efforts
        came for ``timeout``.  Lockstep, the answer more than ``timeout`` late: ``"hold"`` (step
        with the last efforts, ``hold``) or ``"resend"`` (re-publish the state and wait), the warning
        the first time.

        >>> w = EffortWatch(now=0.0)
        >>> w.check(0.6, 0.5, realtime=False, hold=False, stamp_ns=0)
        ('resend', 'lockstep: no efforts for t = 0.000000 s within 0.5 s (wall); re-publishing the state and waiting')
        >>> w.check(0.7, 0.5, realtime=False, hold=True, stamp_ns=0)
        ('hold', None)
        """
        if realtime:
            if not self.realtime_silent(now, timeout):
                return None, None
            return None, f"no efforts for {timeout:g} s (wall): applying zero efforts from {_t(stamp_ns)}"
        late, first = self.lockstep_late(now, timeout)
        if not late:
            return None, None
        then = "holding the last efforts" if hold else "re-publishing the state and waiting"
        return ("hold" if hold else "resend"), (
            f"lockstep: no efforts for {_t(stamp_ns)} within {timeout:g} s (wall); {then}" if first else None)


class StartGate:
    """Start-up: the first state goes out once the loop's peers have been connected for ``settle`` s (wall).

    The wait lets the remaining endpoint pairs match, so that no message is lost at start-up.

    >>> g = StartGate(settle=0.25)
    >>> g.open(0.0, connected=True), g.open(0.2, True), g.open(0.3, False), g.open(0.4, True), g.open(0.65, True)
    (False, False, False, False, True)
    """

    def __init__(self, settle: float = 0.25) -> None:
        self.settle = settle  # s
        self._since: float | None = None  # s, since when the peers are connected

    def open(self, now: float, connected: bool) -> bool:
        """May the first state be published at ``now`` (s), the peers being ``connected`` or not?"""
        if not connected:
            self._since = None
            return False
        if self._since is None:
            self._since = now
        return now - self._since >= self.settle

    def ready(self, now: float, run: RunControl, wait: bool, connected: Callable[[], bool]) -> bool:
        """Start-up, at every check of the node's watchdog: may the first state go out at ``now`` (s)?
        Not while ``run`` is paused; with ``wait`` (``wait_for_subscribers``) only once the loop's peers
        stayed ``connected()`` for ``settle`` s.  ``run.status`` says what it waits for."""
        if not run.can_step():
            run.status = "paused before the first state"
            return False
        if not wait:
            return True
        ok = connected()
        if not ok:
            run.status = "waiting for a controller and a planner to connect"
        return self.open(now, ok)


def reset_checked(sim: Simulator, pose: Sequence[float], zeta: Sequence[float],
                  branches: Sequence[int]) -> tuple[SimState | None, str]:
    """Reset ``sim`` to a state at rest at t = 0: (the new state, message), or (None, why) with ``sim`` unchanged.

    The request's ranges are checked first (:func:`pkm_sim.service_limits.check_reset`); a pose
    the assembly cannot reach (no real IK root, a diverged projection) is refused too.
    """
    why = check_reset(pose, zeta, branches)
    if why:
        return None, f"rejected: {why}"
    saved = sim.state
    try:
        state = sim.reset(pose, zeta, branches)
    except (ValueError, ArithmeticError, ConvergenceError) as exc:
        sim.set_state(saved)
        return None, f"rejected: {exc}"
    return state, f"reset to pose {list(pose)}, zeta {list(zeta)}, branches {list(branches)} at t = 0"
