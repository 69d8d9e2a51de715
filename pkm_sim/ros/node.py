"""The simulator node: a thin rclpy adapter over :class:`pkm_sim.simulation_loop.SimulationLoop`
(topics, services and modes: docs/ros.md).

    ros2 run redundant_pkm simulator --ros-args --params-file config/simulator.yaml
    pkm-simulator --ros-args -p mode:=realtime          # in the venv

The efforts, the timers and the wait-set loop's deadline go to the loop, which steps the
simulator and publishes through :class:`~pkm_sim.ros.outputs.SimulatorOutputs`;
:class:`~pkm_sim.ros.services.SimulationServices` hands the requests to the same loop.  The
parameters are :mod:`pkm_sim.ros.parameters`.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from sensor_msgs.msg import JointState

from pkm_ros import cdr
from pkm_ros.interfaces import TOPICS, control_qos
from pkm_ros.node_main import run_node_main
from pkm_ros.parameters import declare_parameters
from pkm_ros.stamps import steady_clock
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.simulation_loop import SimulationLoop

from .efforts import EffortInput
from .outputs import SimulatorOutputs
from .parameters import MAX_EFFORT_AGE_PERIODS, SIMULATOR_PARAMETERS, simulator_from_parameters
from .services import SimulationServices

__all__ = ["SimulatorNode", "SIMULATOR_PARAMETERS", "MAX_EFFORT_AGE_PERIODS", "main"]

#: s (wall) between two warnings about clamped efforts (rclpy's throttle_duration_sec)
CLAMP_WARNING_PERIOD = 1.0


class SimulatorNode(WaitSetNode):
    """The simulator node (see the module docstring). ``fast_path``: see :func:`pkm_ros.wait_set_loop.spin_node`."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "simulator", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        params = declare_parameters(self, SIMULATOR_PARAMETERS)
        self.realtime_priority = int(params["realtime_priority"])  # read by the wait-set loop
        self._wait_for_planner = params["wait_for_planner"]
        self.sim = simulator_from_parameters(params)
        self.robot = self.sim.robot
        self.outputs = SimulatorOutputs(self, self.robot, params)
        self.loop = SimulationLoop(self.sim, params, self.outputs)
        self.sim_services = SimulationServices(self, self.loop)  # (Node.services is rclpy's)
        self.sub_efforts = self.hot_subscription(JointState, TOPICS["efforts"], self._on_efforts, control_qos(10),
                                                raw=True)
        self.watch_parameters(SIMULATOR_PARAMETERS)
        self._effort_in = EffortInput(self.robot.effort_limits)  # by name, checked, clamped
        self.outputs.publish_static()

        self._watchdog = self.create_timer(self.loop.check_period(), self._on_watchdog,
                                           clock=steady_clock())  # wall time: it starts the clock
        realtime_timer = self.loop.mode == "realtime" and not self.fast_path
        self._realtime_timer = (self.create_timer(self.loop.wall_period(), self._on_realtime_timer, clock=steady_clock())
                                if realtime_timer else None)
        pose, zeta, _ = self.loop.initial
        self.get_logger().info(
            f"{self.robot.name}, {self.loop.mode}, control period {self.loop.dt_ns * 1e-9:g} s, integrator "
            f"{params['integrator']}, start pose {pose} zeta {zeta}" + (", paused" if not self.loop.run.playing else ""))

    @property
    def steps_taken(self) -> int:
        """Steps since start (for tools and tests)."""
        return self.loop.run.steps_taken

    @property
    def core_time(self) -> float:
        """s of CPU time in the simulator core (the wait-set loop's summary)."""
        return self.loop.core_time

    # ------------------------------------------------------------------ efforts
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
        note = self.loop.take_efforts(stamp, e)
        if note:
            self.get_logger().info(note, throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ timers and the deadline
    def _peers_connected(self) -> bool:
        """Start-up: a controller (efforts publisher, state subscriber) and, with ``wait_for_planner``, a
        planner (clock subscriber, setpoints publisher) are connected."""
        out = self.outputs
        controller = self.sub_efforts.get_publisher_count() >= 1 and out.joints.get_subscription_count() >= 1
        if not self._wait_for_planner:  # the controller follows trajectories of its own (pkm launch --no-planner)
            return controller
        return (controller and out.clock.get_subscription_count() >= 1
                and self.count_publishers(TOPICS["setpoints"]) >= 1)  # a relative name: expanded in the namespace

    def _on_watchdog(self) -> None:
        if self.loop.watchdog(self._peers_connected):
            self._set_check_period()
            self.wake_hot_loop()  # on the executor thread: the wait-set loop may be in a 50 ms wait

    def _set_check_period(self) -> None:
        self._watchdog.timer_period_ns = round(self.loop.check_period() * 1e9)

    def _on_realtime_timer(self) -> None:
        self._log_note(self.loop.realtime_step())

    def hot_deadline_ns(self) -> int | None:
        return self.loop.deadline_ns()

    def on_hot_deadline(self) -> None:
        self._log_note(self.loop.on_deadline())

    def _log_note(self, note: str | None) -> None:
        if note:
            self.get_logger().info(note, throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (:meth:`~pkm_ros.parameters.CheckedParameters.watch_parameters`): read from the
        next period on."""
        with self.loop.lock:
            self.loop.set_parameters(changes)
            self.outputs.set_parameters(changes)
            self._wait_for_planner = changes.get("wait_for_planner", self._wait_for_planner)
            if "effort_timeout" in changes:
                self._set_check_period()
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-simulator``, ``ros2 run redundant_pkm simulator``)."""
    return run_node_main(lambda fast_path: SimulatorNode(fast_path=fast_path), args, name="simulator")


if __name__ == "__main__":
    raise SystemExit(main())
