"""The planner's setpoint stream on the control grid (ROS-free): what to publish for a clock,
the hold of the last valid setpoint, and the plan that waits for the next reset.

The planner node feeds it the simulator's clock and start state and publishes what
:meth:`SetpointStream.due` returns.  The rules:

* look-ahead: the grid points k dt up to ``lookahead`` periods ahead of the clock, topped up
  when half the look-ahead is used (whole chunks of :class:`~pkm_planner.setpoints.GridSetpoints`,
  so the controller wakes once for several setpoints);
* hold: a planned pose that cannot be reached gives the last valid setpoint (held), said once
  when it starts and once when the pose is reachable again;
* pending plan: a changed plan (:meth:`change_plan`) starts at the next reset (the clock going
  back); the reset waits for the simulator's start state of the new run, at most
  :data:`START_STATE_WAIT_NS` of wall time.

Messages for the adapter go to the goal core's ``events`` (("diag", level, message, stamp ns,
label) and ("log", message)), in the order they happen.
"""
from __future__ import annotations

from typing import Sequence

from pkm_sim.errors import SingularConfigurationError, UnreachablePoseError

from .goals import GoalPlanner
from .setpoints import Planner, Setpoint

__all__ = ["SetpointStream", "START_STATE_WAIT_NS"]

#: ns of wall time a reset waits for the simulator's start state of the new run
START_STATE_WAIT_NS = 500_000_000


class _Reset:
    """A reset waiting for its start state: the clock it came at, its plan, its wall-time deadline."""

    def __init__(self, clock_ns: int, plan: Planner | None, deadline_ns: int) -> None:
        self.clock_ns, self.plan, self.deadline_ns = clock_ns, plan, deadline_ns


class SetpointStream:
    """The setpoints of ``core`` to publish for each clock (module docstring); ``lookahead`` in periods."""

    def __init__(self, core: GoalPlanner, lookahead: int) -> None:
        self.core = core
        self.lookahead = int(lookahead)
        self.next_k: int | None = None  #: the first grid point not published yet (None: from the clock)
        self.holding = False  #: the last setpoint given was a held one
        self.pending: Planner | None = None  #: the plan that starts at the next reset
        self.waiting: _Reset | None = None  #: a reset waiting for its start state
        self.start_q9: list[float] | None = None  #: the joints the run (re)started with
        self._no_plan_said = False
        self._starts_received = 0
        self._starts_used = 0
        self._initial_start = False  # the next start state is the initial run's (not a reset's)

    @property
    def dt_ns(self) -> int:
        return self.core.dt_ns

    def first_grid_point(self, clock_ns: int) -> int:
        """The first grid index at or after ``clock_ns``."""
        return -(-clock_ns // self.dt_ns)

    def k_next(self, clock_ns: int | None) -> int:
        """The first grid point not published yet (given the last clock)."""
        if self.next_k is not None:
            return self.next_k
        return 0 if clock_ns is None else self.first_grid_point(clock_ns)

    # ------------------------------------------------------------------ publishing
    def due(self, clock_ns: int, now: bool = False) -> list[tuple[int, Setpoint]]:
        """(stamp ns, setpoint) of the grid points to publish at ``clock_ns``: none while half the
        look-ahead is left (``now``: at least the chunk of the next point, for a new plan)."""
        if self.waiting is not None:
            return []
        k_now = self.first_grid_point(clock_ns)
        if self.next_k is None or self.next_k < k_now:
            self.next_k = k_now
        if self.next_k > k_now + self.lookahead // 2 and not now:
            return []
        last = self.core.grid.chunk_end(max(k_now + self.lookahead, self.next_k if now else 0))
        points = []
        while self.next_k <= last and self.core.may_publish(self.next_k):
            sp = self._setpoint(self.next_k)
            if sp is None:
                break
            points.append((self.next_k * self.dt_ns, sp))
            self.next_k += 1
        return points

    def _setpoint(self, k: int) -> Setpoint | None:
        """The setpoint of grid index ``k``, or None if there is none, not even one to hold."""
        ns = k * self.dt_ns
        try:
            sp = self.core.setpoint(k)
        except (UnreachablePoseError, SingularConfigurationError, ValueError, ArithmeticError) as exc:
            if not self._no_plan_said:
                self._no_plan_said = True
                self.core.say(2, f"no valid setpoint at t = {ns * 1e-9:.6f} s and none to hold: {exc}", ns)
            return None
        if not sp.valid and not self.holding:
            self.holding = True
            self.core.say(1, f"planned pose unreachable: holding the last valid setpoint ({sp.error})", ns)
        elif sp.valid and self.holding:
            self.holding = False
            self.core.say(0, f"planned pose reachable again at t = {ns * 1e-9:.6f} s", ns)
        return sp

    # ------------------------------------------------------------------ the run's clock and start
    def change_plan(self, plan: Planner) -> None:
        """``plan`` starts at the next reset."""
        self.pending = plan

    def first_clock(self, new: bool) -> None:
        """The first clock of the run came (``new``: not a repeat): a start state before it, or the
        next one if none came yet, is the initial run's, not a reset's."""
        if new and not self._starts_used:
            self._starts_used = self._starts_received
            self._initial_start = not self._starts_received

    def restart(self, clock_ns: int, wall_ns: int) -> None:
        """The clock went back to ``clock_ns`` (a reset): the pending plan, if any, restarts from its
        start once the start state of the new run is in (at once if it is, or if none ever came)."""
        self.next_k = None
        self.holding = False
        self.waiting = _Reset(clock_ns, self.pending, wall_ns + START_STATE_WAIT_NS)
        self.pending = None
        if self._starts_received > self._starts_used or not self._starts_received:
            self._reset_now()

    def start_state(self, q9: Sequence[float]) -> int | None:
        """The simulator's joints at t = 0 of a run; the clock to publish from if a waiting reset goes on."""
        self.start_q9 = [float(v) for v in q9]
        self._starts_received += 1
        if self._initial_start:
            self._initial_start = False
            self._starts_used = self._starts_received
        elif self.waiting is not None:
            return self._reset_now()
        return None

    @property
    def deadline_ns(self) -> int | None:
        """Wall ns at which a waiting reset goes on without its start state (None: none waits)."""
        return None if self.waiting is None else self.waiting.deadline_ns

    def overdue(self, wall_ns: int) -> int | None:
        """A waiting reset past its deadline goes on with the latest start state (or none): the clock
        to publish from, or None."""
        if self.waiting is not None and wall_ns >= self.waiting.deadline_ns:
            return self._reset_now()
        return None

    def _reset_now(self) -> int:
        reset, self.waiting = self.waiting, None
        assert reset is not None
        self._starts_used = self._starts_received
        self.core.reset(self.start_q9, reset.plan)
        plan = self.core.planner
        if reset.plan is not None:
            self.core.events.append(("log", f"new plan in effect: strategy {plan.strategy_name}, path "
                                            f"{plan.path.poses.tolist()}"))
        self.core.say(0, f"time jumped back to {reset.clock_ns * 1e-9:.6f} s (simulation reset): plan restarted",
                      reset.clock_ns)
        return reset.clock_ns
