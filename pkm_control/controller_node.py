"""The controller node: a thin rclpy adapter over :class:`pkm_control.Controller`.

    ros2 run redundant_pkm controller --ros-args --params-file config/controller.yaml
    pkm-controller --ros-args -p feedforward:=true            # in the venv

Subscribes to ``joint_states`` (the simulator's measured state) and ``pkm/setpoints``
(the planner's ActuatorSetpoints).  For every state stamped t it waits until it holds
the setpoint stamped t (pairing by stamp: the order in which DDS delivers the two
cannot change the result), runs one PID step and publishes

* ``pkm/actuator_efforts``: sensor_msgs/JointState with the 6 actuator names
  (:data:`pkm_sim.ACTUATOR_NAMES`) and ``effort`` in N m / N, stamped t;
* ``pkm/controller_state``: pkm_msgs/ControllerState (setpoint, measured, error, p/i/d
  and feed-forward terms, output, saturated), stamped t.

The stamp rules are :class:`pkm_sim.lockstep.StampPairer`'s: a state seen twice (the
simulator re-publishes after an effort timeout) is answered with the same efforts again,
without another PID step; a state older than the last one answered means the simulation
was reset: the PID restarts; only the newest state is answered.  On the fast path the
answer waits until every queued message is taken, so a backlog of states (after a
start-up or a stall) is skipped rather than answered late.

A setpoint beyond the robot's limits (a slider beyond the stroke, an absurd rotary angle, a
non-finite value) is limited by :meth:`pkm_control.Controller.limit_setpoint` and answered at
once; it is reported by a throttled warning and on ``/diagnostics`` when it starts and ends.

Setpoints come from one source at a time (``setpoint_source``): ``planner`` (``pkm/setpoints``,
default) or ``trajectory``: a user's own planner's trajectory_msgs/JointTrajectory on
``pkm/joint_trajectory``, sampled on the control grid by :mod:`pkm_control.trajectory_input` (as
ros2_control's joint_trajectory_controller does; ``pkm launch --no-planner``).  A message from the
other source is ignored and said once (log and ``/diagnostics``) until the source changes.

Gains change at run time through ROS parameters (``rotary.p``, ``linear.d``, ...,
``rotary.antiwindup_strategy``, ``feedforward``, ``derivative_source``; control_toolbox's
PidROS names per group, see docs/ros.md); they are validated by the core
(an invalid value is rejected with the reason) and apply from the next step.
"""
from __future__ import annotations

import math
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
from pkm_ros.param_spec import REALTIME_PRIORITY, ParamSpec
from pkm_ros.parameters import declare_parameters
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.lockstep import Arrival, StampPairer
from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES, load_robot
from pkm_sim.sim_time import period_ns

from .controller import ANTIWINDUP_STRATEGIES, DERIVATIVE_SOURCES, Controller, ControllerConfig
from .trajectory_input import ActuatorTrajectory, TrajectoryFollower, TrajectoryRejected

__all__ = ["ControllerNode", "CONTROLLER_PARAMETERS", "main"]

_GAIN_DOC = {
    "p": ("N m/rad", "N/m", "proportional gain"),
    "i": ("N m/(rad s)", "N/(m s)", "integral gain"),
    "d": ("N m s/rad", "N s/m", "derivative gain"),
    "i_clamp_min": ("N m", "N", "lower bound of the integral term"),
    "i_clamp_max": ("N m", "N", "upper bound of the integral term"),
    "u_clamp_min": ("N m", "N", "lower bound of the PID command (the total is also clamped to the robot's limits)"),
    "u_clamp_max": ("N m", "N", "upper bound of the PID command"),
    "tracking_time_constant": ("s", "s", "back-calculation anti-windup time constant (0 = sqrt(d / i))"),
    "derivative_filter_time_constant": ("s", "s", "first-order filter on the derivative term (0 = none)"),
    "error_deadband": ("rad", "m", "errors smaller in magnitude do not integrate (the integral term is held; 0 = off)"),
}


def _default_config() -> ControllerConfig:
    """config/controller.yaml (the node's defaults), or the core's defaults where it is not installed."""
    try:
        from pkm_sim.robot import robots_dir

        from .controller import load_controller_config

        f = robots_dir().parent / "controller.yaml"
        if f.exists():
            return load_controller_config(f)[0]
    except Exception:  # noqa: BLE001
        pass
    return ControllerConfig()


def _controller_specs() -> tuple[ParamSpec, ...]:
    d = _default_config()
    specs = [
        ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
                  names_file=True),
        ParamSpec("control_period", d.control_period, "s, PID sampling period = the simulator's control period "
                  "(Table 3 gains need <= 0.5 ms); a whole number of ns", lo=1e-6, hi=0.1),
        ParamSpec("feedforward", bool(d.feedforward), "add the inverse dynamics of the planned (q, qd, qdd) "
                  "(no external wrench)", dynamic=True),
        ParamSpec("derivative_source", d.derivative_source, "velocity: D on (setpoint - measured) velocity; "
                  "difference: on (e_k - e_k-1) / dt", choices=tuple(DERIVATIVE_SOURCES), dynamic=True),
        ParamSpec("qos_depth", 100, "keep-last depth of the published topics", lo=1, hi=100000),
        ParamSpec("state_decimation", 1, "publish pkm/controller_state every N steps", lo=1, hi=1000000, dynamic=True),
        ParamSpec("setpoint_source", "planner", "planner: the setpoints of pkm/setpoints; trajectory: a "
                  "trajectory_msgs/JointTrajectory on pkm/joint_trajectory (the six actuators), interpolated on the "
                  "control grid", choices=SETPOINT_SOURCES, dynamic=True),
        REALTIME_PRIORITY,
    ]
    for kind, g in (("rotary", d.rotary), ("linear", d.linear)):
        for key, (ur, ul, what) in _GAIN_DOC.items():
            unit = ur if kind == "rotary" else ul
            who = "theta_1..3" if kind == "rotary" else "zeta_1..3"
            clamp = key.endswith(("_min", "_max"))
            specs.append(ParamSpec(f"{kind}.{key}", float(getattr(g, key)), f"{unit}, {what} ({who})",
                                   lo=None if clamp else 0.0, hi=None if clamp else 1e9, dynamic=True,
                                   finite=not clamp))
        specs.append(ParamSpec(f"{kind}.antiwindup_strategy", g.antiwindup_strategy,
                               f"anti-windup strategy ({'theta_1..3' if kind == 'rotary' else 'zeta_1..3'})",
                               choices=tuple(ANTIWINDUP_STRATEGIES), dynamic=True))
    return tuple(specs)


#: where the controller's setpoints come from (one at a time)
SETPOINT_SOURCES = ("planner", "trajectory")
#: s (wall) between two warnings about limited setpoints (rclpy's throttle_duration_sec)
SETPOINT_WARNING_PERIOD = 1.0

#: Parameters of the controller node (defaults = config/controller.yaml).
CONTROLLER_PARAMETERS: tuple[ParamSpec, ...] = _controller_specs()
_NODE_ONLY = ("qos_depth", "state_decimation", "realtime_priority", "setpoint_source")

#: Index in the 9 joint_states joints (q order) of each actuator (eq. 8 order).
_JOINT_OF_ACTUATOR = np.array([JOINT_NAMES.index(n) for n in ACTUATOR_NAMES])
_ACTUATORS = np.arange(6)  # setpoints without names: actuator order
_NO_STATE = np.zeros(0)  # a sampled trajectory carries no planned full state


class ControllerNode(WaitSetNode):
    """The controller node (see the module docstring)."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "controller", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        p = declare_parameters(self, CONTROLLER_PARAMETERS)
        self.p = p
        self.realtime_priority = int(p["realtime_priority"])  # read by the wait-set loop (pkm_ros.wait_set_loop)
        period_ns("control_period", p["control_period"])
        self.robot = load_robot(p["robot"])
        cfg = ControllerConfig.from_params({k: v for k, v in p.items() if k not in _NODE_ONLY})
        self.controller = Controller(self.robot, cfg)
        depth = p["qos_depth"]
        self.pub_efforts = self.create_publisher(JointState, TOPICS["efforts"], control_qos(depth))
        self.pub_state = self.optional_publisher(ControllerState, TOPICS["controller_state"], control_qos(depth))
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.hot_subscription(JointState, TOPICS["joint_states"], self._on_state, control_qos(50), raw=True,
                              stamps_clock=True)  # sim time: the state's stamp is the simulator's clock
        self.hot_subscription(ActuatorSetpoints, TOPICS["setpoints"], self._on_setpoint, control_qos(200), raw=True)
        self.create_subscription(JointTrajectory, TOPICS["joint_trajectory"], self._on_trajectory, 10)
        self.watch_parameters(CONTROLLER_PARAMETERS)
        self.follower = TrajectoryFollower()  # setpoint_source trajectory
        self._said: set[str] = set()  # what is being ignored, said once (until the source changes)

        #: states (measured x, v) and setpoints (decoded ActuatorSetpoints) by stamp; the serialized efforts
        self._pairs: StampPairer[tuple[np.ndarray, np.ndarray], tuple, bytes] = StampPairer()
        self._joint_map: dict[tuple[str, ...], np.ndarray | None] = {}
        self._sp_map: dict[tuple[str, ...], np.ndarray | None] = {}
        self.steps = 0
        self.setpoints_limited = 0  #: setpoints clamped, wrapped or held (Controller.limit_setpoint)
        self._limited = False  # the last setpoint was limited (diagnostics on each change)
        self.get_logger().info(
            f"{self.robot.name}: PID every {cfg.control_period:g} s, anti-windup {cfg.rotary.antiwindup_strategy} / "
            f"{cfg.linear.antiwindup_strategy}, "
            f"feed-forward {'on' if cfg.feedforward else 'off'}; rotary p/i/d {cfg.rotary.p}/{cfg.rotary.i}/"
            f"{cfg.rotary.d}, linear {cfg.linear.p}/{cfg.linear.i}/{cfg.linear.d}")

    # ------------------------------------------------------------------ messages in
    def _map(self, cache: dict, names: Sequence[str], where: str, unnamed: np.ndarray) -> np.ndarray | None:
        """Indices of the actuators in a message's ``names`` (``unnamed`` for a message without names)."""
        key = tuple(names)
        if key in cache:
            return cache[key]
        idx = None
        if all(n in names for n in ACTUATOR_NAMES):
            idx = np.array([list(names).index(n) for n in ACTUATOR_NAMES])
        elif not names:
            idx = unnamed
        if idx is None:
            self.get_logger().error(f"{where}: names {list(names)} lack actuator(s) of {list(ACTUATOR_NAMES)}; "
                                    "messages with these names are ignored")
        cache[key] = idx
        return idx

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
                self._restart(s)
            idx = self._map(self._joint_map, names, "joint_states", _JOINT_OF_ACTUATOR)
            if idx is None:
                return
            if pos.shape[0] <= idx.max() or vel.shape[0] <= idx.max():
                self.get_logger().warning("joint_states without positions/velocities ignored",
                                          throttle_duration_sec=2.0)
                return
            xm, vm = pos[idx], vel[idx]
            if not math.isfinite(float(xm.sum() + vm.sum())):
                self.get_logger().warning(f"joint_states at {s * 1e-9:.6f} s has non-finite values: ignored",
                                          throttle_duration_sec=2.0)
                return
            if self.p["setpoint_source"] == "trajectory":  # this state's setpoint, sampled here
                xs, vs, acc = self.follower.sample(s, xm, vm)
                self._pairs.put_setpoint(s, (s, ActuatorSetpoints.STATUS_OK, ACTUATOR_NAMES, xs, vs, acc,
                                             _NO_STATE, _NO_STATE, _NO_STATE))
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
            if self.p["setpoint_source"] != "planner":
                self._ignore("planner", f"setpoints from a planner on {TOPICS['setpoints']} are ignored: "
                                        "setpoint_source is 'trajectory' (one source at a time)", s)
                return
            if self._pairs.put_setpoint(s, msg) and not self.fast_path:
                self._answer(s)

    def _ignore(self, what: str, why: str, s: int | None) -> None:
        """Something ignored (a message of the source not in use): said once (log and /diagnostics)
        until the source changes."""
        if what not in self._said:
            self._said.add(what)
            self._publish_diag(1, why, s)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        """pkm/joint_trajectory: checked at once, followed from the next state (setpoint_source trajectory)."""
        with self._lock:
            now = self._pairs.last
            if self.p["setpoint_source"] != "trajectory":
                self._ignore("trajectory", f"a JointTrajectory on {TOPICS['joint_trajectory']} is ignored: "
                                           "setpoint_source is 'planner' (one source at a time; pkm launch --no-planner, "
                                           "or set setpoint_source to trajectory)", now)
                return
            st = msg.header.stamp
            try:
                traj = ActuatorTrajectory(self.robot, msg.joint_names,
                                          [(pt.positions, pt.velocities, pt.accelerations,
                                            pt.time_from_start.sec * 1_000_000_000 + pt.time_from_start.nanosec)
                                           for pt in msg.points], st.sec * 1_000_000_000 + st.nanosec)
                self.follower.accept(traj, now)
            except TrajectoryRejected as exc:
                self._publish_diag(1, f"JointTrajectory rejected: {exc}", now)
                return
            self.get_logger().info(f"JointTrajectory of {len(traj.points)} point(s), {traj.duration:g} s: followed "
                                   f"from {'the next state' if not traj.stamp_ns else f't = {traj.stamp_ns * 1e-9:g} s'}")

    def on_hot_batch(self) -> None:
        """Fast path: answer the newest state once the queued messages are taken.  States that
        queued up while the node was busy (start-up, a stall on a loaded machine) are superseded,
        never answered late: answers to old states reach a realtime simulator as a loop delay."""
        with self._lock:
            s = self._pairs.ready()
            if s is not None:
                self._answer(s)

    def _restart(self, s: int) -> None:
        """Time went back (the pairer has dropped what it held from before): restart the PID (and hold
        the first state's position until a trajectory comes)."""
        self.controller.reset()
        self.follower.restart()
        self._publish_diag(0, f"time jumped back to {s * 1e-9:.6f} s (simulation reset): PID restarted", s)

    # ------------------------------------------------------------------ one step
    def _answer(self, s: int) -> None:
        (xm, vm), (sp_ns, status, names, xs, vs, _, q, qd, qdd) = self._pairs.take(s)
        idx = self._map(self._sp_map, names, "setpoints", _ACTUATORS)
        if idx is not None and xs.shape[0] == len(idx) and vs.shape[0] == len(idx):
            xs, vs = xs[idx], vs[idx]
        else:  # unusable: the held setpoint answers at once (lockstep must not wait for effort_timeout)
            xs, vs = np.full(6, math.nan), np.full(6, math.nan)
        xs, vs, why = self.controller.limit_setpoint(xs, vs, xm)
        if why or self._limited:
            self._report_setpoint(s, why)
        q = q if q.shape[0] == 12 else None
        qd = qd if qd.shape[0] == 12 else None
        qdd = qdd if qdd.shape[0] == 12 else None
        ctl = self.controller
        if ctl.config.feedforward and q is None:  # (a trajectory: the actuators only)
            self._ignore("feedforward", "feed-forward is off while the setpoints carry no planned full state q, qd, "
                                        "qdd (a JointTrajectory has the actuators only): the PID alone", s)
        try:
            t0 = time.thread_time()
            out = ctl.step(xs, vs, xm, vm, q, qd, qdd)
            self.core_time += time.thread_time() - t0
        except ValueError as exc:
            self.get_logger().error(f"no effort for t = {s * 1e-9:.6f} s: {exc}", throttle_duration_sec=2.0)
            return
        if not math.isfinite(float(out.sum())):  # never send NaN
            self.get_logger().error(f"non-finite efforts at t = {s * 1e-9:.6f} s: sending zeros",
                                    throttle_duration_sec=2.0)
            out = np.zeros(6)
        m = cdr.encode_joint_state(s, ACTUATOR_NAMES, (), (), out)
        self.pub_efforts.publish(m)
        self.steps += 1
        dec = self.p["state_decimation"]
        if (dec == 1 or self.steps % dec == 0) and self.listened(self.pub_state):
            dg = ctl.diagnostics
            cs = cdr.encode_controller_state(
                s, sp_ns, status, ACTUATOR_NAMES,
                (dg.setpoint, dg.measured, dg.error, dg.p_term, dg.i_term, dg.d_term, dg.ff_term, out),
                [bool(v) for v in dg.saturated], bool(dg.feedforward_ok))
            self.pub_state.publish(cs)
        self._pairs.answered(s, m)

    def _report_setpoint(self, s: int, why: str) -> None:
        """A limited setpoint: a throttled warning, and /diagnostics when it starts and when it ends."""
        if why:
            self.setpoints_limited += 1
            self.get_logger().warning(f"setpoint for t = {s * 1e-9:.6f} s: {why}",
                                      throttle_duration_sec=SETPOINT_WARNING_PERIOD)
            if not self._limited:
                self._limited = True
                self._publish_diag(1, f"setpoint for t = {s * 1e-9:.6f} s limited to the robot: {why}", s)
        else:
            self._limited = False
            self._publish_diag(0, f"setpoints within the robot's limits again at t = {s * 1e-9:.6f} s "
                                  f"({self.setpoints_limited} limited so far)", s)

    def _publish_diag(self, level: int, message: str, s: int | None = None) -> None:
        log_at(self.get_logger(), level, message)
        self.pub_diag.publish(diagnostic_array(self, level, message, {"steps": self.steps,
                                                                      "setpoints_limited": self.setpoints_limited}, s))

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (WaitSetNode.watch_parameters): the core validates its own, applied at the next step."""
        core = {k: v for k, v in changes.items() if k not in _NODE_ONLY}
        with self._lock:
            if changes.get("setpoint_source", self.p["setpoint_source"]) != self.p["setpoint_source"]:
                self.follower.restart()  # from the next state: its position held until a trajectory comes
                self._said.clear()
            if core:
                try:
                    self.controller.set_parameters(core)  # validated now, applied at the next step
                except ValueError as exc:
                    return str(exc)
            self.p.update(changes)
        self.get_logger().info(f"parameters changed (from the next step): {changes}")
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-controller``, ``ros2 run redundant_pkm controller``)."""
    return run_node_main(lambda fast_path: ControllerNode(fast_path=fast_path), args, name="controller")


if __name__ == "__main__":
    raise SystemExit(main())
