"""The planner node: a thin rclpy adapter over :class:`pkm_planner.stream.SetpointStream`.

    ros2 run redundant_pkm planner --ros-args --params-file config/planner.yaml
    pkm-planner --ros-args -p strategy:=fixed                 # in the venv

On ``/clock`` (sim time t_k) it publishes ``pkm/setpoints`` (ActuatorSetpoints) and
``pkm/planned_pose`` on the grid k * control_period up to ``lookahead_steps`` ahead of t_k, stamped
with the time each is for; stamps follow :class:`pkm_sim.lockstep.StampSequence`.  The rules are the
stream's, goals :mod:`.move_to`'s, parameters :mod:`.parameters` (the plan's apply at the next reset).
"""
from __future__ import annotations

import threading
import time
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from pkm_msgs.msg import ActuatorSetpoints

from pkm_ros import cdr
from pkm_ros.diagnostics import diagnostic_array, log_at
from pkm_ros.interfaces import TOPICS, control_qos, latched_qos, status_qos
from pkm_ros.node_main import run_node_main
from pkm_ros.parameters import declare_parameters
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.lockstep import Arrival, StampSequence
from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES
from pkm_sim.sim_time import period_ns

from ..configuration import checked_change, core_params, goal_settings, strategy_params
from ..goals import GoalPlanner
from ..setpoints import Planner, Setpoint, unreachable_reason
from ..stream import SetpointStream
from .move_to import GoalInterfaces
from .parameters import planner_parameters

__all__ = ["PlannerNode", "main"]


class PlannerNode(WaitSetNode):
    """The planner node (see the module docstring)."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "planner", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self.lock = threading.RLock()
        specs = planner_parameters()
        self.params = declare_parameters(self, specs)
        self.frame_id = self.params["frame_id"]
        self.dt_ns = period_ns("control_period", self.params["control_period"])
        self.core = GoalPlanner(lambda: Planner.from_params(core_params(self.params)), self.dt_ns,
                                goal_settings(self.params), strategy_params(self.params), self.params["strategy"])
        self.stream = SetpointStream(self.core, self.params["lookahead_steps"])
        depth = max(self.params["qos_depth"], self.stream.lookahead + 10)
        self.pub_setpoints = self.create_publisher(ActuatorSetpoints, TOPICS["setpoints"], control_qos(depth))
        self.pub_pose = self.optional_publisher(PoseStamped, TOPICS["planned_pose"], control_qos(depth))
        self.goals = GoalInterfaces(self)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.hot_subscription(Clock, TOPICS["clock"], self._on_clock, control_qos(50), raw=True)
        self.watch_parameters(specs)
        #: the last clock (ns) and the serialized setpoint and planned pose sent for each stamp
        self._stamps: StampSequence[tuple[bytes, bytes]] = StampSequence()
        self.create_subscription(JointState, TOPICS["start_state"], self._on_start_state, latched_qos())
        if self.params["goal.measure_from_start"]:
            self.goals.measure()
        why = unreachable_reason(self.planner)
        if why:
            self.diag(2, f"the configured path leaves the workspace: {why}; the last valid setpoint will be held")
        self.get_logger().info(
            f"{self.planner.robot.name}: strategy {self.planner.strategy_name}, path {self.planner.path.poses.tolist()} "
            f"(ends {self.planner.path.end_time:g} s), setpoints every {self.dt_ns * 1e-9:g} s, {self.stream.lookahead} ahead")

    @property
    def planner(self) -> Planner:
        """The plan being followed (the core's)."""
        return self.core.planner

    @property
    def last_clock(self) -> int | None:
        """The last clock (ns), None before the first."""
        return self._stamps.last

    def _on_clock(self, data: bytes) -> None:
        try:
            c = cdr.decode_clock_ns(data)
        except cdr.CdrError as exc:
            self.get_logger().warning(f"ignored a /clock message: {exc}", throttle_duration_sec=2.0)
            return
        with self.lock:
            arrival = self._stamps.arrive(c)
            if arrival is not Arrival.BACK:
                self.refill(self.stream.overdue(time.monotonic_ns()))  # no start state came
            if arrival is Arrival.REPEAT:  # the state re-published: re-send from c on, for a restarted controller
                for setpoint, pose in self._stamps.resend(c):
                    self.pub_setpoints.publish(setpoint)
                    if pose:
                        self.pub_pose.publish(pose)
                return
            if self._stamps.last is None:  # the first clock (of the run): who listens now, not at the last event
                self.refresh_listeners()
                self.stream.first_clock(arrival is Arrival.NEW)
            self.goals.ask_mode()
            if arrival is Arrival.BACK:
                self.stream.restart(c, time.monotonic_ns())
            self._stamps.mark(c)
            self.refill(c)

    def refill(self, c: int | None, now: bool = False) -> None:
        """Publish what the stream has due at clock ``c`` (ns; None: nothing) (``now``: a new plan), then the events."""
        if c is None:
            return
        t0 = time.thread_time()
        points = self.stream.due(c, now)
        self.core_time += time.thread_time() - t0
        for ns, setpoint in points:
            self._publish(ns, setpoint)
        if self._stamps.sent_count() > 4 * (self.stream.lookahead + 1) + 16:
            self._stamps.forget_before(c)  # the grid points before the clock
        self.handle_events()

    def _on_start_state(self, msg: JointState) -> None:
        """pkm/start_state: the joints at t = 0 of the run; a reset waiting for it goes on."""
        names = list(msg.name)
        if not all(n in names for n in JOINT_NAMES) or len(msg.position) != len(names):
            self.get_logger().warning(f"ignored a {TOPICS['start_state']} message: names {names}")
            return
        with self.lock:
            self.refill(self.stream.start_state([msg.position[names.index(n)] for n in JOINT_NAMES]))

    def hot_deadline_ns(self) -> int | None:
        return self.stream.deadline_ns

    def on_hot_deadline(self) -> None:
        with self.lock:
            self.refill(self.stream.overdue(time.monotonic_ns()))

    def _publish(self, ns: int, sp: Setpoint) -> None:
        m = cdr.encode_actuator_setpoints(
            ns, ActuatorSetpoints.STATUS_OK if sp.valid else ActuatorSetpoints.STATUS_HOLDING, ACTUATOR_NAMES,
            sp.position, sp.velocity, sp.acceleration, sp.q, sp.qd, sp.qdd)
        self.pub_setpoints.publish(m)
        pose = b""
        if self.listened(self.pub_pose):
            x, y, a = sp.pose
            pose = cdr.encode_pose_stamped(ns, self.frame_id, float(x), float(y), float(a))
            self.pub_pose.publish(pose)
        self._stamps.sent(ns, (m, pose))

    def diag(self, level: int, message: str, s: int | None = None, goal: str | None = None) -> None:
        """Log ``message`` at ``level`` and publish it on /diagnostics (stamped ``s``)."""
        log_at(self.get_logger(), level, message)
        values = {"strategy": self.planner.strategy_name, **({} if goal is None else {"goal": goal})}
        self.pub_diag.publish(diagnostic_array(self, level, message, values, s))

    def handle_events(self) -> None:
        """Under the lock: what the cores have to say (feedback, ends, diagnostics)."""
        events, self.core.events = self.core.events, []
        for kind, *item in events:
            if kind == "progress":
                self.goals.progress(item[0], item[1])
            elif kind == "done":
                self.goals.done(item[0])
            elif kind == "log":
                self.get_logger().info(item[0])
            else:
                self.diag(*item)
        self.goals.measure_if_active()

    def close(self) -> None:
        """Shutting down: the goals end (SHUTDOWN) and their results go out."""
        with self.lock:
            self.core.shutdown()
            self.handle_events()

    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (WaitSetNode.watch_parameters): a new plan, in effect at the next reset."""
        try:
            plan, settings = checked_change(self.params, changes)
        except ValueError as exc:
            return str(exc)
        with self.lock:
            self.params.update(changes)
            self.stream.change_plan(plan)
            self.core.settings, self.core.strategy_params = settings, strategy_params(self.params)
            self.core.default_strategy = self.params["strategy"]
        self.get_logger().info(f"plan parameters changed {sorted(changes)}: in effect at the next reset (for goals: "
                               "from the next one)")
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-planner``, ``ros2 run redundant_pkm planner``)."""
    return run_node_main(lambda fast_path: PlannerNode(fast_path=fast_path), args, name="planner")


if __name__ == "__main__":
    raise SystemExit(main())
