"""The simulator node: a thin rclpy adapter over :class:`pkm_sim.Simulator` (topics, services and
modes: docs/ros.md).

    ros2 run redundant_pkm simulator --ros-args --params-file config/simulator.yaml
    pkm-simulator --ros-args -p mode:=realtime          # in the venv

Steps on the efforts answering the published state (lockstep) or every control period of wall
time (realtime) under the wrench scheduled at t_k.  :class:`pkm_ros.sim_broadcaster.StateBroadcaster`
publishes each state, :class:`pkm_ros.sim_services.SimulationServices` serves the requests; the
decisions live in the cores (:mod:`pkm_sim.run_control`, :mod:`pkm_sim.disturbance`,
:mod:`pkm_sim.lockstep`), the parameters in :mod:`pkm_sim.ros.parameters`.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Sequence

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from pkm_ros import cdr
from pkm_ros.diagnostics import diagnostic_array, log_at
from pkm_ros.interfaces import TOPICS, control_qos, status_qos
from pkm_ros.node_main import run_node_main
from pkm_ros.parameters import declare_parameters
from pkm_ros.stamps import steady_clock
from pkm_ros.wait_set_node import WaitSetNode
from pkm_ros.sim_broadcaster import StateBroadcaster
from pkm_ros.sim_services import SimulationServices
from pkm_sim import lockstep
from pkm_sim.period_clock import PeriodClock

from .disturbance import DisturbanceSchedule, startup_disturbance
from .efforts import EffortInput
from .errors import ConvergenceError
from .run_control import EffortWatch, RunControl, StartGate, reset_checked
from .sim_state import SimState
from .sim_time import period_ns
from .ros.parameters import MAX_EFFORT_AGE_PERIODS, SIMULATOR_PARAMETERS, simulator_from_parameters

__all__ = ["SimulatorNode", "SIMULATOR_PARAMETERS", "MAX_EFFORT_AGE_PERIODS", "main"]

#: s (wall) between two warnings about clamped efforts (rclpy's throttle_duration_sec)
CLAMP_WARNING_PERIOD = 1.0
_ZERO_EFFORT = np.zeros(6)  # N m, N: applied instead of stale efforts (never written)


class SimulatorNode(WaitSetNode):
    """The simulator node (see the module docstring). ``fast_path``: see :func:`pkm_ros.wait_set_loop.spin_node`."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "simulator", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        p = declare_parameters(self, SIMULATOR_PARAMETERS)
        self.realtime_priority = int(p["realtime_priority"])  # read by the wait-set loop (pkm_ros.wait_set_loop)
        self.p = p
        self.sim = simulator_from_parameters(p)
        self.robot = self.sim.robot
        self.dt_ns = period_ns("control_period", p["control_period"])
        self.mode = p["mode"]
        self._initial = (list(p["initial_pose"]), list(p["initial_zeta"]), [int(b) for b in p["branches"]])
        self._disturbances = DisturbanceSchedule()
        self.out = StateBroadcaster(self, self.robot, p, self._initial[2], self._disturbances.wrench_at)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.sub_efforts = self.hot_subscription(JointState, TOPICS["efforts"], self._on_efforts, control_qos(10),
                                                raw=True)
        self.control = SimulationServices(self, self._lock, self._disturbances, self._initial, self._reset_to, self._kick,
                                          self._waiting_for_efforts)  # (Node.services is rclpy's)
        self.watch_parameters(SIMULATOR_PARAMETERS)

        self._effort_in = EffortInput(self.robot.effort_limits)  # by name, checked, clamped
        self.run = RunControl(playing=not p["start_paused"])  # play/pause/step/finished, steps_taken
        self._started = False  # initial state published
        self._gate = StartGate()  # wait_for_subscribers
        self._watch = EffortWatch(time.monotonic())  # effort_timeout: warn, hold, zero
        self._answers = lockstep.RealtimeAnswers()  # realtime: the state the applied efforts answer
        self._effort_now: np.ndarray | None = None  # lockstep: the efforts answering the current state
        self._rt = PeriodClock()  # realtime: the wall-clock periods (on the fast path, their lateness)
        self._first_step_wall: float | None = None
        self._reset_core(self.sim.reset(*self._initial))
        self.out.publish_static()

        self._watchdog = self.create_timer(EffortWatch.check_period(False, p["effort_timeout"]), self._on_watchdog,
                                           clock=steady_clock())  # wall time: it starts the clock
        self._rt_timer = (self.create_timer(self._wall_period(), self._realtime_step, clock=steady_clock())
                          if self.mode == "realtime" and not self.fast_path else None)
        self.get_logger().info(
            f"{self.robot.name}, {self.mode}, control period {self.dt_ns * 1e-9:g} s, integrator "
            f"{p['integrator']}, start pose {self._initial[0]} zeta {self._initial[1]}"
            + (", paused" if not self.run.playing else ""))

    @property
    def steps_taken(self) -> int:
        """Steps since start (for tools and tests)."""
        return self.run.steps_taken

    # ------------------------------------------------------------------ core state
    def _reset_core(self, state: SimState) -> None:
        self.state = state
        self.k = 0
        self.stamp = 0
        self._effort_now = None
        self._last_effort = np.zeros(6)
        self._answers.applied = None
        self.out.reset()
        self.out.publish_start(state)
        self.run.reset()
        self._disturbances.reset(startup_disturbance(self.p))

    def _wall_period(self) -> float:
        return self.dt_ns * 1e-9 / self.p["realtime_factor"]

    def _publish_state(self) -> None:
        self.out.publish(self.k, self.stamp, self.state)
        self._watch.published = time.monotonic()

    def _diag(self, level: int, message: str) -> None:
        self.run.status = message
        log_at(self.get_logger(), level, message)
        values = {"sim_time": f"{self.stamp * 1e-9:.9f}", "step": self.k, "mode": self.mode}
        self.pub_diag.publish(diagnostic_array(self, level, message, values, self.stamp))

    # ------------------------------------------------------------------ stepping
    def _can_step(self) -> bool:
        return self._started and self.run.can_step()

    def _advance(self, effort: np.ndarray) -> bool:
        """One control period under ``effort`` (held) and the wrench scheduled at the current stamp."""
        w = self._disturbances.wrench_at(self.stamp)
        t0 = time.thread_time()
        try:
            self.state = self.sim.step(effort, w)
            self.core_time += time.thread_time() - t0
        except (ConvergenceError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            self._diag(2, self.run.fail(self.stamp, exc))
            if self.run.must_settle():
                self.control.settle_soon()
            return False
        if self.k == 0:
            self._first_step_wall = time.monotonic()
        self.k += 1
        self.stamp = self.k * self.dt_ns
        self._effort_now = None
        finished = self.run.stepped(self.stamp, self.p["end_time"])
        self._publish_state()
        if self.run.must_settle():
            self.control.settle_soon()  # the replies go out from the executor (this may be the fast loop)
        if finished:
            wall = time.monotonic() - self._first_step_wall if self._first_step_wall else 0.0
            self._diag(0, self.run.end_message(self.stamp, self.k, wall)
                       + (self._rt.summary() if self.mode == "realtime" else ""))
        return True

    def _parse_efforts(self, names: list[str], e: np.ndarray) -> np.ndarray | None:
        try:
            out, asked = self._effort_in.parse(names, e)
        except ValueError as exc:
            self._reject_effort(str(exc))
            return None
        if asked is not None:  # throttled, not once per process: a clamp minutes later is seen too
            self.get_logger().warning(f"efforts {asked.tolist()} exceed the robot's limits "
                                      f"{self._effort_in.limits.tolist()} (N m, N): clamped",
                                      throttle_duration_sec=CLAMP_WARNING_PERIOD)
        return out

    def _reject_effort(self, why: str) -> None:
        self.get_logger().warning(f"ignored an effort message on {TOPICS['efforts']}: {why}",
                                  throttle_duration_sec=2.0)

    def _on_efforts(self, data: bytes) -> None:
        try:
            stamp, names, _, _, eff = cdr.decode_joint_state(data)
        except cdr.CdrError as exc:
            self._reject_effort(str(exc))
            return
        e = self._parse_efforts(names, eff)
        if e is None:
            return
        with self._lock:
            now = time.monotonic()
            if self.mode == "realtime":
                ok, why = self._answers.accept(stamp, self.stamp, self.p["effort_max_age"], self.dt_ns)
                if why:
                    self.get_logger().info(why, throttle_duration_sec=1.0)
                if not ok:
                    return
            if self._watch.arrived(now):
                self._diag(0, f"efforts received again at t = {self.stamp * 1e-9:.6f} s: loop resumed")
            if self.mode == "realtime":
                self._last_effort = e
                return
            if not lockstep.answers(stamp, self.stamp):
                return  # an answer to an older state (e.g. a re-published one): already used
            self._last_effort = e
            self._effort_now = e
            if self._can_step():
                self._advance(e)

    # ------------------------------------------------------------------ timers
    def _loop_ready(self) -> bool:
        """Start-up: a controller (efforts publisher, state subscriber) and, with ``wait_for_planner``, a
        planner (clock subscriber, setpoints publisher) are connected."""
        controller = self.sub_efforts.get_publisher_count() >= 1 and self.out.joints.get_subscription_count() >= 1
        if not self.p["wait_for_planner"]:  # the controller follows trajectories of its own (pkm launch --no-planner)
            return controller
        return (controller and self.out.clock.get_subscription_count() >= 1
                and self.count_publishers(TOPICS["setpoints"]) >= 1)  # a relative name: expanded in the namespace

    def _start(self) -> None:
        self.refresh_listeners()
        self._started = True
        self._set_check_period()
        self._publish_state()
        self._watch.last_effort = time.monotonic()
        if self.mode == "realtime":
            self._rt.start(int(self._wall_period() * 1e9))
            self.wake_hot_loop()  # _start runs on the executor thread: the fast loop may be in a 50 ms wait
        self._diag(0, f"running: first state published at t = {self.stamp * 1e-9:.6f} s")

    def _set_check_period(self) -> None:
        self._watchdog.timer_period_ns = round(EffortWatch.check_period(self._started, self.p["effort_timeout"]) * 1e9)

    def _on_watchdog(self) -> None:
        with self._lock:
            now = time.monotonic()
            if not self._started:
                if self._gate.ready(now, self.run, self.p["wait_for_subscribers"], self._loop_ready):
                    self._start()
                return
            realtime = self.mode == "realtime"
            if not self._can_step() or not realtime and self._effort_now is not None:
                return
            act, warning = self._watch.check(now, self.p["effort_timeout"], realtime,
                                             self.p["lockstep_timeout_action"] == "hold", self.stamp)
            if warning:
                self._diag(1, warning)
            if act == "hold":
                self._advance(self._last_effort)
            elif act == "resend":
                self._publish_state()  # a restarted controller or planner picks up from here

    def _realtime_step(self) -> None:
        with self._lock:
            if not self._can_step():
                return
            e = self._last_effort
            if self._watch.zeroed or not self._effort_current():
                e = _ZERO_EFFORT
                self._rt.zero_periods += 1
            self._advance(e)

    def _effort_current(self) -> bool:
        """Realtime: do the held efforts answer a state at most ``effort_max_age`` periods old?"""
        ok, why = self._answers.current(self.stamp, self.p["effort_max_age"] * self.dt_ns)
        if why:
            self.get_logger().info(why, throttle_duration_sec=1.0)
        return ok

    def hot_deadline_ns(self) -> int | None:
        return self._rt.next_ns if self.mode == "realtime" else None

    def on_hot_deadline(self) -> None:
        self._rt.tick(int(self._wall_period() * 1e9))
        self._realtime_step()

    # ------------------------------------------------------------------ what the services call
    def _reset_to(self, pose: list, zeta: list, br: list) -> tuple[bool, str]:
        """Reset to a state at rest at t = 0 (ResetSimulation, SetSimulationState STOPPED); (success, message)."""
        state, message = reset_checked(self.sim, pose, zeta, br)
        if state is None:
            return False, message
        self._reset_core(state)
        self._diag(0, message)
        if self._started:
            self._publish_state()
        return True, message

    def _kick(self) -> None:
        """After resume/step: take the step whose efforts already arrived while paused."""
        if self.mode == "lockstep" and self._started and self._effort_now is not None and self._can_step():
            self._advance(self._effort_now)
        if self.mode == "realtime" and self._started:
            self._rt.start(int(self._wall_period() * 1e9))
            self._watch.last_effort = time.monotonic()

    def _waiting_for_efforts(self) -> bool:
        return (self.mode == "lockstep" and self._started and self._effort_now is None and not self.run.finished
                and self._can_step())

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (WaitSetNode.watch_parameters): read from the next period on."""
        with self._lock:
            self.p.update(changes)
            if "effort_timeout" in changes:
                self._set_check_period()
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-simulator``, ``ros2 run redundant_pkm simulator``)."""
    return run_node_main(lambda fast_path: SimulatorNode(fast_path=fast_path), args, name="simulator")


if __name__ == "__main__":
    raise SystemExit(main())
