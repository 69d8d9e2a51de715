"""The node set's interfaces in one table each: topics (name, type, QoS), services,
actions, and the QoS profiles the table names.

Names are relative, so a namespace moves the whole set; the absolute ``/clock`` and
``/diagnostics`` are remapped under a namespace by the launch (:mod:`pkm_ros.names`).  ``tf``
and ``tf_static`` are relative like the rest: ``/tf`` in the root namespace, ``/NS/tf`` in a
namespace (one tf tree per robot; a viewer remaps to it).
"""
from __future__ import annotations

from typing import NamedTuple

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "Topic", "Interface", "TOPIC_TABLE", "TOPICS", "SERVICES", "ACTIONS", "INPUT_TOPICS", "COMMAND_TOPICS",
    "PLANNER_TOPICS", "LATCHED_TOPICS", "topic_types", "control_qos", "status_qos", "tf_qos", "latched_qos",
    "clock_qos",
]


class Topic(NamedTuple):
    """One topic of the node set."""

    name: str
    type: str  #: ROS type name
    #: its profile: control, status, tf, latched (the ``*_qos`` functions) or default (rclpy's, depth 10)
    qos: str


class Interface(NamedTuple):
    """One service or action: its name and ROS type name."""

    name: str
    type: str


#: Topic key -> (name, type, QoS); the comment says who publishes it.
TOPIC_TABLE: dict[str, Topic] = {
    "clock": Topic("/clock", "rosgraph_msgs/msg/Clock", "control"),  # simulator
    "joint_states": Topic("joint_states", "sensor_msgs/msg/JointState", "control"),  # simulator (9 chain joints)
    "pose": Topic("pkm/end_effector_pose", "geometry_msgs/msg/PoseStamped", "control"),  # simulator
    "kinematic_state": Topic("pkm/kinematic_state", "pkm_msgs/msg/KinematicState", "control"),  # simulator
    "disturbance": Topic("pkm/disturbance", "geometry_msgs/msg/WrenchStamped", "latched"),  # simulator, when it changes
    "markers": Topic("pkm/markers", "visualization_msgs/msg/MarkerArray", "control"),  # simulator (display rate)
    "setpoints": Topic("pkm/setpoints", "pkm_msgs/msg/ActuatorSetpoints", "control"),  # planner
    "planned_pose": Topic("pkm/planned_pose", "geometry_msgs/msg/PoseStamped", "control"),  # planner
    "efforts": Topic("pkm/actuator_efforts", "sensor_msgs/msg/JointState", "control"),  # controller: 6 efforts
    "controller_state": Topic("pkm/controller_state", "pkm_msgs/msg/ControllerState", "control"),  # controller
    "diagnostics": Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "status"),  # all three (status changes)
    "tf": Topic("tf", "tf2_msgs/msg/TFMessage", "tf"),  # simulator (tf_decimation)
    "tf_static": Topic("tf_static", "tf2_msgs/msg/TFMessage", "latched"),  # simulator (once)
    "start_state": Topic("pkm/start_state", "sensor_msgs/msg/JointState", "latched"),  # simulator (start and resets)
    "goal_pose": Topic("goal_pose", "geometry_msgs/msg/PoseStamped", "default"),  # users: the planner's goals
    "goal_progress": Topic("pkm/goal_progress", "pkm_msgs/msg/GoalProgress", "status"),  # planner, during a goal
    "joint_trajectory": Topic("pkm/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", "default"),  # users
}

#: Topic key -> name (the names of :data:`TOPIC_TABLE`).
TOPICS: dict[str, str] = {key: t.name for key, t in TOPIC_TABLE.items()}

#: Keys of the topics the node set reads from its users: nobody publishes them unless a user does.
INPUT_TOPICS = ("goal_pose", "joint_trajectory")
#: Keys of the topics with messages only while someone commands the robot (a bag of a scripted run lacks them).
COMMAND_TOPICS = INPUT_TOPICS + ("goal_progress",)
#: Keys of the topics the planner publishes (absent with ``pkm launch --no-planner``).
PLANNER_TOPICS = ("setpoints", "planned_pose", "goal_progress")
#: Keys of the topics published transient local, keep-last 1 (:func:`latched_qos`): a reader that
#: joins late still gets the last message (the rails' frames, the wrench acting now, the start state).
LATCHED_TOPICS = tuple(key for key, t in TOPIC_TABLE.items() if t.qos == "latched")

#: The simulator's services.
SERVICE_TABLE: dict[str, Interface] = {
    "inject_disturbance": Interface("pkm/inject_disturbance", "pkm_msgs/srv/InjectDisturbance"),
    "clear_disturbance": Interface("pkm/clear_disturbance", "pkm_msgs/srv/ClearDisturbance"),
    "reset_simulation": Interface("pkm/reset_simulation", "pkm_msgs/srv/ResetSimulation"),
    "step_simulation": Interface("pkm/step_simulation", "pkm_msgs/srv/StepSimulation"),
    "set_simulation_state": Interface("pkm/set_simulation_state", "pkm_msgs/srv/SetSimulationState"),
    "get_simulation_state": Interface("pkm/get_simulation_state", "pkm_msgs/srv/GetSimulationState"),
}
#: The planner's actions.
ACTION_TABLE: dict[str, Interface] = {
    "move_to": Interface("pkm/move_to", "pkm_msgs/action/MoveTo"),
}
#: Service key -> name.
SERVICES: dict[str, str] = {key: s.name for key, s in SERVICE_TABLE.items()}
#: Action key -> name.
ACTIONS: dict[str, str] = {key: a.name for key, a in ACTION_TABLE.items()}


def topic_types() -> dict[str, str]:
    """Topic key -> ROS type name (for bags and ``pkm topic``)."""
    return {key: t.type for key, t in TOPIC_TABLE.items()}


def control_qos(depth: int = 100) -> QoSProfile:
    """QoS of the control loop topics: reliable, keep-last ``depth``, volatile.

    Reliable so lockstep never loses a message; keep-last so a slow reader (a bag
    recorder) can lag by up to ``depth`` messages without blocking the loop.
    """
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)


def tf_qos(depth: int = 100) -> QoSProfile:
    """QoS of ``/tf``: reliable, keep-last ``depth``, volatile (tf2_ros' TransformBroadcaster: 100)."""
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """QoS of :data:`LATCHED_TOPICS`: reliable, keep-last 1, transient local (tf2_ros'
    StaticTransformBroadcaster's for ``/tf_static``): a reader that starts later still gets the last message."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def status_qos() -> QoSProfile:
    """QoS of /diagnostics: reliable, keep-last 20, volatile (the ROS default for diagnostics)."""
    return QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def clock_qos() -> QoSProfile:
    """QoS of a ``/clock`` subscription: best effort, keep-last 1 (rclpy's TimeSource uses the same)."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
