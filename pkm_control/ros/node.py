"""The controller node: a thin rclpy adapter over :class:`pkm_control.answer_policy.AnswerPolicy`.

    ros2 run redundant_pkm controller --ros-args --params-file config/controller.yaml
    pkm-controller --ros-args -p feedforward:=true            # in the venv

For each ``joint_states`` state stamped t it takes the setpoint stamped t (``pkm/setpoints``, or
sampled from ``pkm/joint_trajectory``), runs one PID step and publishes ``pkm/actuator_efforts``
(effort N m / N) and ``pkm/controller_state``, stamped t (:class:`pkm_sim.lockstep.StampPairer`);
on the fast path once the queued messages are taken.  Parameters: :mod:`.parameters`.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Sequence

import numpy as np

from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from pkm_msgs.msg import ActuatorSetpoints, ControllerState

from pkm_ros import cdr
from pkm_ros.diagnostics import diagnostic_array, log_at
from pkm_ros.interfaces import TOPICS, control_qos, status_qos
from pkm_ros.node_main import run_node_main
from pkm_ros.parameters import declare_parameters
from pkm_ros.stamps import stamp_ns
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.lockstep import Arrival, StampPairer
from pkm_sim.robot import ACTUATOR_NAMES, load_robot
from pkm_sim.sim_time import period_ns

from ..answer_policy import SETPOINT_WARNING_PERIOD, AnswerPolicy
from ..controller import Controller, ControllerConfig
from ..trajectory_input import ActuatorTrajectory, TrajectoryRejected
from .parameters import CONTROLLER_PARAMETERS, NODE_PARAMETERS

__all__ = ["ControllerNode", "main"]


class ControllerNode(WaitSetNode):
    """The controller node (see the module docstring)."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "controller", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        params = declare_parameters(self, CONTROLLER_PARAMETERS)
        self.realtime_priority = int(params["realtime_priority"])  # read by the wait-set loop (pkm_ros.wait_set_loop)
        period_ns("control_period", params["control_period"])
        self.robot = load_robot(params["robot"])
        cfg = ControllerConfig.from_params({k: v for k, v in params.items() if k not in NODE_PARAMETERS})
        self.controller = Controller(self.robot, cfg)
        self.policy = AnswerPolicy(self.controller, params["setpoint_source"], params["state_decimation"])
        self.pub_efforts = self.create_publisher(JointState, TOPICS["efforts"], control_qos(params["qos_depth"]))
        self.pub_state = self.optional_publisher(ControllerState, TOPICS["controller_state"], control_qos(params["qos_depth"]))
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.hot_subscription(JointState, TOPICS["joint_states"], self._on_state, control_qos(50), raw=True,
                              stamps_clock=True)  # sim time: the state's stamp is the simulator's clock
        self.hot_subscription(ActuatorSetpoints, TOPICS["setpoints"], self._on_setpoint, control_qos(200), raw=True)
        self.create_subscription(JointTrajectory, TOPICS["joint_trajectory"], self._on_trajectory, 10)
        self.watch_parameters(CONTROLLER_PARAMETERS)
        #: states (measured x, v) and setpoints (decoded ActuatorSetpoints) by stamp; the serialized efforts
        self._pairs: StampPairer[tuple[np.ndarray, np.ndarray], tuple, bytes] = StampPairer()
        self.get_logger().info(
            f"{self.robot.name}: PID every {cfg.control_period:g} s, anti-windup {cfg.rotary.antiwindup_strategy} / "
            f"{cfg.linear.antiwindup_strategy}, feed-forward {'on' if cfg.feedforward else 'off'}; rotary p/i/d "
            f"{cfg.rotary.p}/{cfg.rotary.i}/{cfg.rotary.d}, linear {cfg.linear.p}/{cfg.linear.i}/{cfg.linear.d}")

    def _on_state(self, data: bytes) -> None:
        decoded = self.decoded_joint_state(data)
        if decoded is None:
            return
        s, names, pos, vel, _ = decoded
        with self._lock:
            arrival = self._pairs.arrive(s)
            if arrival is Arrival.REPEAT:  # re-published state: same answer, no second PID step
                for m in self._pairs.resend(s):
                    self.pub_efforts.publish(m)
                return
            if arrival is Arrival.BACK:
                self.policy.restart(s)
                self._say()
            state, warning, error = self.policy.measured(s, names, pos, vel)
            if error:
                self.get_logger().error(error)
            if state is None:
                if warning:
                    self.get_logger().warning(warning, throttle_duration_sec=2.0)
                return
            xm, vm = state
            sampled = self.policy.sampled_setpoint(s, xm, vm)
            if sampled is not None:
                self._pairs.put_setpoint(s, sampled)
            if self._pairs.put_state(s, (xm, vm)) and not self.fast_path:  # supersedes an unanswered one
                self._answer(s)

    def _on_setpoint(self, data: bytes) -> None:
        try:
            msg = cdr.decode_actuator_setpoints(data)
        except cdr.CdrError as exc:
            self.get_logger().warning(f"ignored a setpoints message: {exc}", throttle_duration_sec=2.0)
            return
        s = msg[0]
        with self._lock:
            if not self.policy.takes("planner", f"setpoints from a planner on {TOPICS['setpoints']} are ignored: "
                                                "setpoint_source is 'trajectory' (one source at a time)", s):
                self._say()
            elif self._pairs.put_setpoint(s, msg) and not self.fast_path:
                self._answer(s)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        """pkm/joint_trajectory: checked at once, followed from the next state (setpoint_source trajectory)."""
        with self._lock:
            now = self._pairs.last
            if not self.policy.takes("trajectory", f"a JointTrajectory on {TOPICS['joint_trajectory']} is ignored: "
                                     "setpoint_source is 'planner' (one source at a time; pkm launch --no-planner, "
                                     "or set setpoint_source to trajectory)", now):
                self._say()
                return
            try:
                traj = ActuatorTrajectory(self.robot, msg.joint_names, [
                    (pt.positions, pt.velocities, pt.accelerations, stamp_ns(pt.time_from_start)) for pt in msg.points],
                    stamp_ns(msg.header.stamp))
                self.policy.follower.accept(traj, now)
            except TrajectoryRejected as exc:
                self._publish_diag(1, f"JointTrajectory rejected: {exc}", now)
                return
            self.get_logger().info(f"JointTrajectory of {len(traj.points)} point(s), {traj.duration:g} s: followed "
                                   f"from {'the next state' if not traj.stamp_ns else f't = {traj.stamp_ns * 1e-9:g} s'}")

    def on_hot_batch(self) -> None:
        """Fast path: answer the newest state once the queued messages are taken (a backlog is superseded,
        never answered late: an answer to an old state reaches a realtime simulator as a loop delay)."""
        with self._lock:
            s = self._pairs.ready()
            if s is not None:
                self._answer(s)

    def _answer(self, s: int) -> None:
        (xm, vm), setpoint = self._pairs.take(s)
        t0 = time.thread_time()
        answer = self.policy.answer(s, xm, vm, setpoint)
        self.core_time += time.thread_time() - t0
        if answer.limited:
            self.get_logger().warning(f"setpoint for t = {s * 1e-9:.6f} s: {answer.limited}",
                                      throttle_duration_sec=SETPOINT_WARNING_PERIOD)
        if answer.unknown_names:
            self.get_logger().error(answer.unknown_names)
        self._say()
        if answer.error:
            self.get_logger().error(answer.error, throttle_duration_sec=2.0)
        if answer.efforts is None:
            return
        m = cdr.encode_joint_state(s, ACTUATOR_NAMES, (), (), answer.efforts)
        self.pub_efforts.publish(m)
        if answer.publish_state and self.listened(self.pub_state):
            dg = self.controller.diagnostics
            self.pub_state.publish(cdr.encode_controller_state(
                s, setpoint[0], setpoint[1], ACTUATOR_NAMES,
                (dg.setpoint, dg.measured, dg.error, dg.p_term, dg.i_term, dg.d_term, dg.ff_term, answer.efforts),
                [bool(v) for v in dg.saturated], bool(dg.feedforward_ok)))
        self._pairs.answered(s, m)

    def _say(self) -> None:
        """The policy's diagnostics: on the log and /diagnostics."""
        events, self.policy.events = self.policy.events, []
        for level, message, s in events:
            self._publish_diag(level, message, s)

    def _publish_diag(self, level: int, message: str, s: int | None = None) -> None:
        log_at(self.get_logger(), level, message)
        self.pub_diag.publish(diagnostic_array(self, level, message, self.policy.status(), s))

    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (WaitSetNode.watch_parameters): the core validates its own, applied at the next step."""
        core = {k: v for k, v in changes.items() if k not in NODE_PARAMETERS}
        with self._lock:
            if core:
                try:
                    self.controller.set_parameters(core)  # validated now, applied at the next step
                except ValueError as exc:
                    return str(exc)
            self.policy.set_source(changes.get("setpoint_source", self.policy.source))
            self.policy.state_decimation = int(changes.get("state_decimation", self.policy.state_decimation))
        self.get_logger().info(f"parameters changed (from the next step): {changes}")
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-controller``, ``ros2 run redundant_pkm controller``)."""
    return run_node_main(lambda fast_path: ControllerNode(fast_path=fast_path), args, name="controller")


if __name__ == "__main__":
    raise SystemExit(main())
