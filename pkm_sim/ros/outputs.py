"""The simulator's outputs (:class:`pkm_sim.simulation_loop.LoopOutputs` over ROS): what one simulated
state puts on the topics, and the session's status on the log and ``/diagnostics``.

Every control period ``/clock`` and ``joint_states`` (serialized by hand, :mod:`pkm_ros.cdr`:
the hot path); every ``state_decimation`` periods the pose and the kinematic state; every
``tf_decimation`` periods ``/tf``; ``pkm/disturbance`` when the wrench changes (transient local,
keep-last 1: a late reader gets the wrench acting now); the markers at ``marker_rate`` (Hz of sim
time).  Pose, kinematic state and markers are built only while someone listens.  ``/tf_static``
(the rails) goes out once (:meth:`SimulatorOutputs.publish_static`), ``pkm/start_state`` at
start-up and after every reset (:meth:`SimulatorOutputs.restart`).
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from pkm_msgs.msg import KinematicState

from pkm_ros import cdr
from pkm_ros.diagnostics import diagnostic_array, log_at
from pkm_ros.interfaces import TOPICS, control_qos, latched_qos, status_qos, tf_qos
from pkm_ros.stamps import set_stamp
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim import frames
from pkm_sim import kinematics as kin
from pkm_sim.robot import BETA_IDX, JOINT_NAMES, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription
from pkm_sim.sim_state import SimState

from .markers import mechanism_markers

__all__ = ["SimulatorOutputs"]

#: Parameters the outputs read at every state (run-time changes apply from the next period).
_LIVE = ("state_decimation", "tf_decimation", "marker_rate", "type2_threshold", "type1_threshold", "margin_measure")

_CLASS_CODE = {"regular": KinematicState.CLASS_REGULAR, "near_type_1": KinematicState.CLASS_NEAR_TYPE_1,
               "near_type_2": KinematicState.CLASS_NEAR_TYPE_2}


class SimulatorOutputs:
    """The simulator ``node``'s publishers, and the publishing of one state.

    ``params``: the simulator parameters at start (:meth:`set_parameters` takes run-time changes);
    ``branches``: the IK working modes the singular values are computed with.
    """

    def __init__(self, node: WaitSetNode, robot: RobotDescription, params: Mapping[str, Any]) -> None:
        depth = params["qos_depth"]
        qos = control_qos(depth)
        self.clock = node.create_publisher(Clock, TOPICS["clock"], qos)
        self.joints = node.create_publisher(JointState, TOPICS["joint_states"], qos)
        self.pose = node.optional_publisher(PoseStamped, TOPICS["pose"], qos)
        self.kinematic_state = node.optional_publisher(KinematicState, TOPICS["kinematic_state"], qos)
        self.wrench = node.create_publisher(WrenchStamped, TOPICS["disturbance"], latched_qos())
        self.markers = node.optional_publisher(MarkerArray, TOPICS["markers"], control_qos(10))
        self.tf = node.create_publisher(TFMessage, TOPICS["tf"], tf_qos(depth))
        self.tf_static = node.create_publisher(TFMessage, TOPICS["tf_static"], latched_qos())
        self.start = node.create_publisher(JointState, TOPICS["start_state"], latched_qos())
        self.diagnostics = node.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.robot = robot
        self.settings = {k: params[k] for k in _LIVE}
        self._node = node
        self._mode = params["mode"]
        self._frame = params["frame_id"]
        self._tf = cdr.TfMessageEncoder(self._frame, frames.DYNAMIC_FRAMES)
        self._stamp_msg = TimeMsg()  # for the markers
        self._locked_idx = np.flatnonzero(robot.locked)
        self._chains = kin.ScalarChains(robot, [int(b) for b in params["branches"]])  # singular values per state
        self._published_wrench: np.ndarray | None = None
        self._next_marker_ns = 0

    def set_parameters(self, changes: Mapping[str, Any]) -> None:
        """Checked run-time changes: those of the outputs apply from the next state."""
        self.settings.update((k, v) for k, v in changes.items() if k in self.settings)

    def publish_static(self) -> None:
        """``/tf_static``: the rails never move, so they are sent once (transient local: kept for late joiners)."""
        rails = frames.static_frames(self.robot)
        self.tf_static.publish(cdr.TfMessageEncoder(self._frame, rails.names).encode(0, rails.xy, rails.yaw))

    def restart(self, s: SimState) -> None:
        """A run (re)starts at t = 0 from ``s``: ``pkm/start_state`` (transient local: the planner, started
        later or not, holds that pose if its path does not start there); the wrench and the markers go
        out again with the next state."""
        self._published_wrench = None
        self._next_marker_ns = 0
        self.start.publish(cdr.encode_joint_state(0, JOINT_NAMES, s.q[:9], np.zeros(9), np.zeros(9)))

    def first_state(self) -> None:
        """Before the first state: every optional publisher's subscriber count read now."""
        self._node.refresh_listeners()

    def status(self, level: int, message: str, stamp_ns: int, k: int) -> None:
        """A status change on the log and ``/diagnostics`` (``level`` 0 info, 1 warning, 2 error)."""
        log_at(self._node.get_logger(), level, message)
        values = {"sim_time": f"{stamp_ns * 1e-9:.9f}", "step": k, "mode": self._mode}
        self.diagnostics.publish(diagnostic_array(self._node, level, message, values, stamp_ns))

    def publish(self, k: int, ns: int, s: SimState, w: np.ndarray) -> None:
        """The state ``s`` of step ``k``, stamped ``ns``, under the wrench ``w``: clock and joint states,
        the rest as configured."""
        self.joints.publish(cdr.encode_joint_state(ns, JOINT_NAMES, s.q[:9], s.qd[:9],
                                                   s.joint_effort(self._locked_idx)))  # critical path first
        self.clock.publish(cdr.encode_clock(ns))
        if k % self.settings["state_decimation"] == 0:
            self._publish_pose_and_kinematics(ns, s)  # (each only while someone listens)
        dec = self.settings["tf_decimation"]
        if dec and k % dec == 0:
            f = frames.dynamic_frames(self.robot, s.q)
            self.tf.publish(self._tf.encode(ns, f.xy.tolist(), f.yaw.tolist()))
        if self._published_wrench is None or not np.array_equal(w, self._published_wrench):
            ws = WrenchStamped()
            set_stamp(ws.header.stamp, ns)
            ws.header.frame_id = self._frame
            ws.wrench.force.x, ws.wrench.force.y, ws.wrench.torque.z = float(w[0]), float(w[1]), float(w[2])
            self.wrench.publish(ws)
            self._published_wrench = w
        rate = self.settings["marker_rate"]
        if rate > 0.0 and ns >= self._next_marker_ns and self._node.listened(self.markers):
            self._next_marker_ns = ns + int(round(1e9 / rate))
            set_stamp(self._stamp_msg, ns)
            self.markers.publish(mechanism_markers(self.robot, s.q, s.type2_margin, w, self._stamp_msg, self._frame))

    def _publish_pose_and_kinematics(self, ns: int, s: SimState) -> None:
        q = s.q
        if self._node.listened(self.pose):
            x, y, a = q[POSE_IDX]
            self.pose.publish(cdr.encode_pose_stamped(ns, self._frame, float(x), float(y), float(a)))
        if not self._node.listened(self.kinematic_state):
            return
        sv, t1 = self._chains.singular_values_and_type1(float(q[POSE_IDX[2]]), q[THETA_IDX].tolist(),
                                                        q[BETA_IDX].tolist())
        m2 = float(s.type2_margin)
        th2, th1 = self.settings["type2_threshold"], self.settings["type1_threshold"]
        code = _CLASS_CODE[kin.classify(m2, t1, type2_threshold=th2, type1_threshold=th1)]
        self.kinematic_state.publish(cdr.encode_kinematic_state(
            ns, self._frame, float(s.det_A_normalized), m2, self.settings["margin_measure"], t1, sv, code, float(th2),
            float(th1), float(s.constraint_residual), float(s.velocity_residual), q[ZETA_IDX]))
