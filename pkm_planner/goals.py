"""Goals: the planner core that follows its configured plan until a goal comes, and then moves
planned at run time from where the platform is planned to be (ROS-free; the planner node is its
adapter, docs/ros.md "Commanding the robot").

The rules, for a goal from either source (the ``goal_pose`` topic or the ``pkm/move_to`` action):

* :meth:`GoalPlanner.submit` checks a goal at once; a goal it cannot follow raises
  :class:`GoalRejected` with the reason on one line (a pose no chain configuration reaches, with
  the chain and the first unreachable point; slider positions beyond the stroke; for sliders that
  do not move, a type-II crossing with its time and margin; a strategy the robot cannot use).
* A goal takes effect at the grid index k_s = the first control-grid point not yet published, or
  the first at or after its stamp (sim time) if that is later; a stamp more than ``max_delay`` s
  ahead of the clock (a viewer's wall-clock stamp) counts as none.  The new plan starts from the
  state the current plan has at t_s = k_s dt (pose, rate, acceleration, slider state), so the
  published positions and velocities are continuous; everything published before k_s stays.
* The newest accepted goal preempts the one before (outcome ``PREEMPTED``, at acceptance).
* A cancel stops the plan from t_s (:func:`pkm_planner.moves.stop_path`, at most
  ``stop_time``) and holds it; the outcome ``CANCELED`` comes when the stop has ended.
* A goal succeeds once its plan has ended and the measured pose is within the tolerances; if that
  does not happen within ``settle_time`` s of sim time it ends ``NOT_SETTLED``.  A plan whose
  pose becomes unreachable ends it ``UNREACHABLE`` (the last valid setpoint is held).
* A reset (sim time going back) ends it ``RESET``; the configured plan restarts (holding the pose
  the simulation restarted in if that is not where the configured path starts).

The slider strategy of a goal: ``gradient`` goes on from the sliders' present state (the flow
continues, :meth:`pkm_planner.redundancy.RedundancyStrategy.continue_on`, or starts there);
``fixed`` and ``none`` move the sliders with the first move to the goal's ``zeta`` (or to 0)
or hold them where they come to rest (:class:`pkm_planner.moves.SliderMove`); ``optimized``
first brings pose and sliders to rest (if they move; sliders within the optimiser's stroke
clearance of a stroke end are moved in to it), then follows the profile optimised for the
move from there (:mod:`pkm_planner.optimized`), which :meth:`GoalPlanner.take_work` hands out to
be computed outside the caller's lock.  With ``wait_for_plans`` (lockstep) publishing waits at the
start of that move until the profile is ready, so the run does not depend on how long it took;
without (realtime) the platform rests until it is ready and the move starts then.
"""
from __future__ import annotations


import math
from typing import Any, Callable, Sequence

import numpy as np

from pkm_sim.errors import ConfigError, SingularConfigurationError, UnreachablePoseError

from .goal_types import (CANCELED, MAX_POSES, NOT_SETTLED, OUTCOME_NAMES, PREEMPTED, REST, RESET, SETTLING, SHUTDOWN,
                         STOPPING, SUCCEEDED, UNREACHABLE, Goal, GoalRejected, GoalRequest, GoalSettings, Measured,
                         OptimizedStage, Outcome, Progress, measured_state, wrap)
from .moves import SliderMove, TimeShifted, goal_path, plan_problem, rest_offset, stop_duration, stop_path
from .gradient_flow import GradientFlow
from .redundancy import RedundancyStrategy, check_zeta, make_strategy, strategy_names
from .setpoints import GridSetpoints, Planner, Setpoint
from .trajectory import PosePath

__all__ = ["GoalPlanner"]


class GoalPlanner:
    """The configured :class:`~pkm_planner.setpoints.Planner` on the control grid, and goals (module docstring).

    ``configured()`` builds the plan of the parameters (at start and after a reset); ``dt_ns`` the
    control period (ns); ``strategy_params`` the parameters of each strategy by name (``gradient``:
    {...}) for goals that choose one; ``default_strategy`` the planner's ``strategy`` parameter.
    Every call is made under the caller's lock; :meth:`take_work` hands out the one slow job.
    Events for the adapter collect in :attr:`events`: ("progress", goal, Progress), ("done", goal,
    Outcome), ("diag", level, message, stamp ns or None, goal label or None).
    """

    def __init__(self, configured: Callable[[], Planner], dt_ns: int, settings: GoalSettings | None = None,
                 strategy_params: dict[str, dict[str, Any]] | None = None, default_strategy: str | None = None) -> None:
        self.configured = configured
        self.planner = configured()
        self.robot = self.planner.robot
        self.dt_ns = int(dt_ns)
        self.dt = self.dt_ns * 1e-9
        self.grid = GridSetpoints(self.planner, self.dt_ns)
        self.settings = (settings or GoalSettings()).validate()
        self.strategy_params = dict(strategy_params or {})
        self.default_strategy = default_strategy or self.planner.strategy_name
        self.wait_for_plans = True  #: lockstep: publishing waits for a plan computed at run time
        self.goal: Goal | None = None  #: the newest goal, until it ends
        self.measured: Measured | None = None
        self.events: list[tuple[Any, ...]] = []
        self._number = 0
        self._work: list[Callable[[], None]] = []

    # ------------------------------------------------------------------ the grid
    @property
    def active(self) -> bool:
        """A goal is being followed (or waits for its start): measurements are wanted."""
        return self.goal is not None

    def may_publish(self, k: int) -> bool:
        """Apply what is due at grid index ``k`` (a goal's start, its optimised move); False if ``k``
        has to wait (an optimised profile not ready yet, with ``wait_for_plans``)."""
        g = self.goal
        if g is None:
            return True
        if not g.started and k >= g.k_start:
            self._start(g, k)
        st = g.stage
        if st is not None and not st.started and k >= st.k_rest:
            if not st.done:
                return not self.wait_for_plans
            if st.error:  # (done before the caller's work_done: the goal ends here, holding the rest)
                self.work_done()
                return True
            self._start_stage(g, k)
        return True

    def setpoint(self, k: int) -> Setpoint:
        """The setpoint of grid index ``k`` (:class:`~pkm_planner.setpoints.GridSetpoints`); a held one
        (the planned pose unreachable) ends the goal ``UNREACHABLE``."""
        sp = self.grid.get(k)
        g = self.goal
        if not sp.valid and g is not None and g.started:
            self._finish(g, UNREACHABLE, f"the planned pose became unreachable: {sp.error}; the last valid "
                                         "setpoint is held", k * self.dt_ns)
        return sp

    # ------------------------------------------------------------------ goals
    def submit(self, req: GoalRequest, k_next: int, clock_ns: int | None) -> Goal:
        """Check a goal and follow it from k_s (module docstring); GoalRejected says why not.

        ``k_next``: the first grid index not published yet; ``clock_ns``: the latest clock (None before one).
        """
        try:
            return self._submit(req, k_next, clock_ns)
        except (ConfigError, UnreachablePoseError, SingularConfigurationError, ValueError, ArithmeticError) as exc:
            raise GoalRejected(str(exc)) from None

    def _submit(self, req: GoalRequest, k_next: int, clock_ns: int | None) -> Goal:
        robot = self.robot
        P = np.array(req.poses, dtype=float)
        if P.ndim == 1 and P.size == 3:
            P = P[None, :]
        if P.ndim != 2 or P.shape[1] != 3 or not 1 <= P.shape[0] <= MAX_POSES or not np.all(np.isfinite(P)):
            shown = np.asarray(req.poses).tolist() if np.asarray(req.poses).size <= 30 else f"{P.shape} array"
            raise GoalRejected(f"poses {shown}: valid: 1 to {MAX_POSES} finite [x m, y m, alpha rad]")
        n = P.shape[0]
        for name, vals, lo, lo_ok in (("durations", req.durations, self.dt, "0 (from the limits) or >= one control "
                                       f"period, {self.dt:g} s"), ("holds", req.holds, 0.0, ">= 0 s")):
            v = np.array(list(vals), dtype=float)
            if v.size > n:
                raise GoalRejected(f"{name} has {v.size} entries for {n} pose(s); valid: at most one per pose")
            bad = ~np.isfinite(v) | (v < 0.0) | (v > 1e6) | ((v > 0.0) & (v < lo))
            if bad.any():
                j = int(np.argmax(bad))
                raise GoalRejected(f"{name}[{j}] = {v[j]!r}; valid: {lo_ok}, at most 1e6 s")
        name = req.strategy or self.default_strategy
        if name not in strategy_names():
            raise GoalRejected(f"strategy {name!r}: valid: one of {strategy_names()} (empty: the planner's "
                               f"{self.default_strategy!r})")
        zeta = None
        if len(req.zeta):
            if name != "fixed":
                raise GoalRejected(f"zeta {list(req.zeta)} is for strategy 'fixed' (the goal's strategy is {name!r})")
            zeta = check_zeta(robot, "zeta", list(req.zeta))
            given = np.array(list(req.zeta), dtype=float)
            locked = [i for i in range(3) if not robot.prismatic_active[i] and given[i] != 0.0]
            if locked:
                raise GoalRejected(f"zeta_{locked[0] + 1} = {given[locked[0]]!r} m: chain {locked[0] + 1} of robot "
                                   f"{robot.name!r} has no slider (RRR): valid: 0")
        k_s = int(k_next)
        stamp = int(req.stamp_ns)
        if stamp > 0:
            late = clock_ns is not None and stamp > clock_ns + self.settings.max_delay * 1e9
            if late:
                self.say(1, f"goal {req.label!r}: its stamp {stamp * 1e-9:.3f} s is more than goal.max_delay = "
                             f"{self.settings.max_delay:g} s ahead of the sim time {(clock_ns or 0) * 1e-9:.3f} s (a "
                             "wall-clock stamp?): it starts at once", clock_ns, req.label)
            else:
                k_s = max(k_s, -(-stamp // self.dt_ns))
        t_s = k_s * self.dt
        X, Xd, Xdd = self.planner.path.evaluate(t_s)
        z, zd, zdd = self.planner.strategy.sample(t_s)
        self._number += 1
        path = goal_path(t_s, X, Xd, Xdd, P, list(req.durations), list(req.holds), self.settings.limits)
        goal = Goal(self._number, req, path.poses[-1].copy(), k_s, self.dt)
        first = float(path.durations[0])
        if name == "optimized":
            self._plan_optimized(goal, req, P, (X, Xd, Xdd), (z, zd, zdd), k_s)
        else:
            strat = self._strategy_for(name, path, t_s, (z, zd, zdd), zeta, first)
            why = plan_problem(robot, self.planner.branches, path, strat, t_s, req.allow_singular)
            if why:
                raise GoalRejected(why)
            goal.plan = (path, strat)
            goal.t_end = path.end_time
        self._replace(goal, k_next)
        return goal

    def _strategy_for(self, name: str, path: PosePath, t_s: float, sliders: tuple, zeta: np.ndarray | None,
                      first: float) -> RedundancyStrategy:
        """The slider plan of a goal with strategy ``name`` from the slider state at ``t_s``."""
        z, zd, zdd = sliders
        cur = self.planner.strategy
        robot, br = self.robot, self.planner.branches
        if name == "gradient":
            if isinstance(cur, GradientFlow):
                return cur  # goes on (continue_on at the start)
            flow = make_strategy("gradient", robot, path, br, **self.strategy_params.get("gradient", {}))
            flow.reset(t_s, zeta0=z, zeta_d0=zd)
            return flow
        if name == "none":
            target = np.zeros(3)
        elif zeta is not None:
            target = zeta
        else:  # fixed: held where they come to rest
            target = z + rest_offset(zd, zdd, first) if (np.any(zd) or np.any(zdd)) else z
        lim = self.robot.zeta_limits
        target = np.clip(target, lim[:, 0], lim[:, 1])
        sliders_path = PosePath([z, target], [first], [0.0, 0.0], start_time=t_s, start_velocity=zd,
                                start_acceleration=zdd)
        return SliderMove(robot, path, br, sliders_path, name)

    def _plan_optimized(self, goal: Goal, req: GoalRequest, P: np.ndarray, pose: tuple, sliders: tuple,
                        k_s: int) -> None:
        """An optimised goal: a stop first if pose or sliders move, then the profile of the move from rest."""
        X, Xd, Xdd = pose
        z, zd, zdd = sliders
        robot, br = self.robot, self.planner.branches
        if not any(robot.prismatic_active):
            raise GoalRejected(f"strategy 'optimized' is not applicable to robot {robot.name!r}: it has no active "
                               "slider; use strategy 'none'")
        t_s = k_s * self.dt
        # the optimised move starts within the optimiser's stroke clearance: sliders resting nearer a
        # stroke end (where a fixed plan or a stop may leave them) are first moved in, with the stop
        lim = robot.zeta_limits
        c = self.strategy_params.get("optimized", {}).get("stroke_clearance")
        if c is None:
            from .optimized import OptimizerOptions

            c = OptimizerOptions().stroke_clearance
        band_lo, band_hi = lim[:, 0] + float(c), lim[:, 1] - float(c)
        moving = max(np.abs(Xd).max(), np.abs(Xdd).max(), np.abs(zd).max(), np.abs(zdd).max()) > REST or \
            bool(np.any((z < band_lo) | (z > band_hi)))
        X_rest, z_rest, k_rest = X, z, k_s
        # the platform rests from k_rest until the optimised move starts: what the plan was before
        # must not go on (the configured path, say, moving on while the profile is computed)
        goal.plan = (PosePath([X], [], [0.0], start_time=t_s),
                     SliderMove(robot, PosePath([X], [], [0.0]), br, PosePath([z], [], [0.0]), "optimized"))
        if moving:
            stop = stop_path(t_s, X, Xd, Xdd, self.settings.limits)
            T = max(float(stop.durations[0]), stop_duration(zd, zdd, self.settings.limits))
            stop = PosePath(stop.poses, [T], [0.0, 0.0], start_time=t_s, start_velocity=Xd, start_acceleration=Xdd)
            z_rest = np.clip(z + rest_offset(zd, zdd, T), band_lo, band_hi)
            sl = SliderMove(robot, stop, br, PosePath([z, z_rest], [T], [0.0, 0.0], start_time=t_s,
                                                     start_velocity=zd, start_acceleration=zdd), "optimized")
            why = plan_problem(robot, br, stop, sl, t_s, req.allow_singular)
            if why:
                raise GoalRejected(f"stopping before the optimised move: {why}")
            goal.plan = (stop, sl)
            X_rest = stop.poses[-1]
            k_rest = -(-int(round((t_s + T) * 1e9)) // self.dt_ns)
        limits = self.settings.limits
        durations, holds = list(req.durations), list(req.holds)

        def build(t0: float) -> PosePath:
            return goal_path(t0, X_rest, np.zeros(3), np.zeros(3), P, durations, holds, limits)

        probe = build(k_rest * self.dt)  # the reach check now, at any slider position (the profile comes later)
        flow_like = make_strategy("gradient", robot, probe, br)
        why = plan_problem(robot, br, probe, flow_like, probe.start_time, req.allow_singular)
        if why:
            raise GoalRejected(why)
        params = dict(self.strategy_params.get("optimized", {}))
        params["start_zeta"] = [float(v) for v in z_rest]
        allow = req.allow_singular

        def make(path: PosePath) -> RedundancyStrategy:
            s = make_strategy("optimized", robot, path, br, **params)
            why = plan_problem(robot, br, path, s, path.start_time, allow)
            if why:
                raise UnreachablePoseError(f"the optimised profile: {why}")
            return s

        goal.stage = OptimizedStage(build, make, k_rest)
        goal.t_end = probe.end_time
        stage = goal.stage
        self._work.append(lambda: stage.compute(stage.k_rest * self.dt))

    def take_work(self) -> Callable[[], None] | None:
        """The slow job of the newest goal (an optimised profile) to run outside the lock, or None;
        after it, call :meth:`work_done` under the lock."""
        return self._work.pop() if self._work else None

    def work_done(self) -> None:
        """A job of :meth:`take_work` has finished: an error ends its goal (if still the newest)."""
        g = self.goal
        if g is not None and g.stage is not None and g.stage.done and g.stage.error and g.outcome is None:
            self._finish(g, UNREACHABLE, f"no optimised profile: {g.stage.error}", g.stage.k_rest * self.dt_ns)

    def cancel(self, goal: Goal, k_next: int) -> None:
        """Bring the platform to rest from the first grid point not published yet and hold it there;
        ``goal`` ends ``CANCELED`` once it rests (at once if it had not started)."""
        if goal is not self.goal or goal.outcome is not None:
            return
        t_s = k_next * self.dt
        if not goal.started:
            self._finish(goal, CANCELED, "canceled before it started", k_next * self.dt_ns)
        X, Xd, Xdd = self.planner.path.evaluate(t_s)
        z, zd, zdd = self.planner.strategy.sample(t_s)
        stop = stop_path(t_s, X, Xd, Xdd, self.settings.limits)
        cur = self.planner.strategy
        if isinstance(cur, GradientFlow):
            strat: RedundancyStrategy = cur
        else:
            T = float(stop.durations[0])
            lim = self.robot.zeta_limits
            z1 = np.clip(z + rest_offset(zd, zdd, T), lim[:, 0], lim[:, 1])
            strat = SliderMove(self.robot, stop, self.planner.branches,
                               PosePath([z, z1], [T], [0.0, 0.0], start_time=t_s, start_velocity=zd,
                                        start_acceleration=zdd), cur.name)
        self._switch(stop, strat, k_next)
        if goal.outcome is None:
            goal.phase = STOPPING
            goal.stage = None
            goal.t_stop = t_s
            goal.t_end = stop.end_time

    def _replace(self, goal: Goal, k_next: int) -> None:
        """``goal`` is the newest: the one before ends PREEMPTED; it starts now if k_s is here."""
        old = self.goal
        if old is not None and old.outcome is None:
            self._finish(old, PREEMPTED, f"preempted by goal {goal.label!r}", k_next * self.dt_ns)
        self.goal = goal
        self.say(0, f"goal {goal.label!r} accepted: {self._describe(goal)}", goal.k_start * self.dt_ns, goal.label)
        if goal.k_start <= k_next:
            self._start(goal, k_next)

    def _describe(self, goal: Goal) -> str:
        x, y, a = goal.target
        where = f"to (x = {x:.4f} m, y = {y:.4f} m, alpha = {a:.4f} rad)"
        if goal.stage is not None:
            return f"{where}, strategy optimized (profile computed first), from t = {goal.t_start:.4f} s"
        return (f"{where}, strategy {goal.plan[1].name if goal.plan else '?'}, t = {goal.t_start:.4f} to "
                f"{goal.t_end:.4f} s")

    def _start(self, goal: Goal, k: int) -> None:
        goal.started = True
        goal.next_feedback = goal.t_start
        if goal.plan is not None:
            self._switch(*goal.plan, max(k, goal.k_start))

    def _start_stage(self, goal: Goal, k: int) -> None:
        """The optimised move, ready: from k (its planned start, or later: then shifted in time)."""
        st = goal.stage
        assert st is not None and st.path is not None and st.strategy is not None
        st.started = True
        shift = (k - st.k_rest) * self.dt
        path, strat = st.path, st.strategy
        if shift > 0.0:
            path = st.build(k * self.dt)
            strat = TimeShifted(st.strategy, path, shift)
        goal.plan = (path, strat)
        goal.t_start = k * self.dt
        goal.t_end = path.end_time
        goal.next_feedback = goal.t_start
        self._switch(path, strat, k)

    def _switch(self, path: PosePath, strat: RedundancyStrategy, k: int) -> None:
        """Follow (path, strat) from grid index k on: samples before k stay as they were."""
        t_last = (k - 1) * self.dt
        if strat is self.planner.strategy:
            strat.continue_on(path, t_last)
        self.planner.path = path
        strat.path = path
        self.planner.strategy = strat
        self.grid.replan_from(k)

    # ------------------------------------------------------------------ time and measurements
    def measure(self, stamp_ns: int, q9: Sequence[float]) -> None:
        """A measured joint state (stamp ns, 9 chain joints in q order)."""
        m = measured_state(self.robot, stamp_ns, q9)
        self.measured = m
        g = self.goal
        if g is not None and g.started and stamp_ns >= g.k_start * self.dt_ns and math.isfinite(m.margin):
            g.min_margin = min(g.min_margin, m.margin)

    def tick(self, clock_ns: int) -> None:
        """The clock reached ``clock_ns``: feedback when due, the end of a plan, success or not."""
        g = self.goal
        if g is None or not g.started:
            return
        t = clock_ns * 1e-9
        if t + 1e-12 >= g.next_feedback:
            self.events.append(("progress", g, self._progress(g, clock_ns)))
            g.next_feedback += 1.0 / self.settings.feedback_rate
            if g.next_feedback <= t:  # the clock jumped (a pause, a slow start): from now on
                g.next_feedback = t + 1.0 / self.settings.feedback_rate
        if g.stage is not None and not g.stage.started:
            return  # resting until its optimised move starts
        if t + 1e-12 < g.t_end:
            return
        if g.phase == STOPPING:
            self._finish(g, CANCELED, f"canceled: at rest at t = {g.t_end:.4f} s after a stop of "
                                      f"{g.t_end - g.t_stop:.4f} s, held there", clock_ns)
            return
        g.phase = SETTLING
        m = self.measured
        s = self.settings
        if m is not None and m.stamp_ns >= int(round(g.t_end * 1e9)) - self.dt_ns:
            dp, da = self._errors(g.target, m)
            if dp <= s.position_tolerance and abs(da) <= s.orientation_tolerance:
                self._finish(g, SUCCEEDED, f"reached: error {dp * 1e3:.3f} mm, {math.degrees(da):.3f} deg at "
                                           f"t = {t:.4f} s", clock_ns)
                return
        if t + 1e-12 >= g.t_end + s.settle_time:
            if m is None:
                why = "no joint_states measured"
            else:
                dp, da = self._errors(g.target, m)
                why = (f"error {dp * 1e3:.3f} mm, {math.degrees(da):.3f} deg > the tolerances goal.position_tolerance = "
                       f"{s.position_tolerance * 1e3:g} mm, goal.orientation_tolerance = "
                       f"{math.degrees(s.orientation_tolerance):g} deg")
            self._finish(g, NOT_SETTLED, f"did not settle within goal.settle_time = {s.settle_time:g} s: {why}",
                         clock_ns)

    @staticmethod
    def _errors(target: np.ndarray, m: Measured) -> tuple[float, float]:
        return math.hypot(target[0] - m.pose[0], target[1] - m.pose[1]), wrap(float(target[2] - m.pose[2]))

    def _progress(self, g: Goal, clock_ns: int) -> Progress:
        t = clock_ns * 1e-9
        planned = self.planner.path.evaluate(t)[0]
        span = g.t_end - g.t_start
        frac = 1.0 if span <= 0.0 else min(1.0, max(0.0, (t - g.t_start) / span))
        remaining = max(0.0, g.t_end - t)
        if g.stage is not None and not g.stage.started:  # resting until its optimised move starts
            frac, remaining = 0.0, span
        m = self.measured
        if m is None:
            dp = da = dr = math.nan
        else:
            dp = math.hypot(planned[0] - m.pose[0], planned[1] - m.pose[1])
            da = wrap(float(planned[2] - m.pose[2]))
            dr = math.hypot(g.target[0] - m.pose[0], g.target[1] - m.pose[1])
        return Progress(clock_ns, g.label, g.phase, frac, remaining, planned, m, dp, da, dr)

    def _finish(self, g: Goal, code: int, message: str, now_ns: int) -> None:
        if g.outcome is not None:
            return
        m = self.measured
        if m is None:
            pose, dp, da = None, math.nan, math.nan
        else:
            pose = m.pose.copy()
            dp, da = self._errors(g.target, m)
        g.outcome = Outcome(code, message, pose, dp, da, g.min_margin if math.isfinite(g.min_margin) else math.nan,
                            int(round(g.t_start * 1e9)), max(0.0, now_ns * 1e-9 - g.t_start))
        if self.goal is g:
            self.goal = None
        self.events.append(("done", g, g.outcome))
        level = 0 if code in (SUCCEEDED, PREEMPTED, CANCELED) else 1
        self.say(level, f"goal {g.label!r} {OUTCOME_NAMES[code]}: {message}", now_ns, g.label)

    def say(self, level: int, message: str, stamp_ns: int | None, label: str | None = None) -> None:
        """A diagnostic for the adapter: level 0 OK, 1 WARN; stamped with the sim time it is about."""
        self.events.append(("diag", level, message, stamp_ns, label))

    # ------------------------------------------------------------------ reset and shutdown
    def reset(self, start_q9: Sequence[float] | None = None, planner: Planner | None = None) -> None:
        """Sim time went back: the goal ends RESET; the configured plan (or ``planner``) restarts at 0,
        holding the start pose of the 9 joints ``start_q9`` if its path does not start there."""
        g = self.goal
        if g is not None:
            self._finish(g, RESET, "the simulation was reset or stopped (sim time went back)", 0)
        self.goal = None
        self.measured = None
        self._work.clear()
        self.planner = planner if planner is not None else self.configured()
        self.grid = GridSetpoints(self.planner, self.dt_ns)
        if start_q9 is None:
            return
        m = measured_state(self.robot, 0, start_q9)
        p = self.planner
        start = p.path.poses[0]
        if np.max(np.abs(m.pose[:2] - start[:2])) > 1e-6 or abs(wrap(float(m.pose[2] - start[2]))) > 1e-6:
            hold = PosePath([m.pose], [], [0.0])
            z = np.where(self.robot.prismatic_active, m.zeta, 0.0)
            if isinstance(p.strategy, GradientFlow):
                p.strategy.path = hold
                p.path = hold
                p.strategy.reset(0.0, zeta0=z)
            else:
                p.path = hold
                p.strategy = SliderMove(self.robot, hold, p.branches, PosePath([z], [], [0.0]), p.strategy.name)
            self.grid.clear()
            self.say(0, f"the simulation restarted at (x = {m.pose[0]:.4f} m, y = {m.pose[1]:.4f} m, alpha = "
                         f"{m.pose[2]:.4f} rad), not where the configured path starts: holding it there", 0)

    def shutdown(self) -> None:
        """The planner stops: the goal ends SHUTDOWN."""
        g = self.goal
        if g is not None:
            self._finish(g, SHUTDOWN, "the planner stopped", int(round(g.t_start * 1e9)))
