"""What the three rclpy nodes and the ``pkm`` tools share: names, QoS, stamps, parameter
declaration with descriptors, the one set-parameters callback (:meth:`HotNode.watch_parameters`),
and the spin loops.  The stamp rules of the loop are :mod:`pkm_ros.lockstep`'s.

Only the nodes and the tools import this module (it imports rclpy); the cores do not.

Names (relative, so a namespace moves the whole set; the absolute ``/clock`` and
``/diagnostics`` are remapped under a namespace by the launch, see :mod:`pkm_ros.names`):

==========================  ==============================  ==========================
topic                       type                            publisher
==========================  ==============================  ==========================
``/clock``                  rosgraph_msgs/Clock             simulator
``joint_states``            sensor_msgs/JointState          simulator (9 chain joints)
``pkm/end_effector_pose``   geometry_msgs/PoseStamped       simulator
``pkm/kinematic_state``     pkm_msgs/KinematicState         simulator
``pkm/disturbance``         geometry_msgs/WrenchStamped     simulator (when it changes; transient local)
``pkm/markers``             visualization_msgs/MarkerArray  simulator (display rate)
``pkm/setpoints``           pkm_msgs/ActuatorSetpoints      planner
``pkm/planned_pose``        geometry_msgs/PoseStamped       planner
``pkm/actuator_efforts``    sensor_msgs/JointState          controller (6 actuators, effort)
``pkm/controller_state``    pkm_msgs/ControllerState        controller
``/diagnostics``            diagnostic_msgs/DiagnosticArray all three (status changes)
``tf``                      tf2_msgs/TFMessage              simulator (``tf_decimation``)
``tf_static``               tf2_msgs/TFMessage              simulator (once, transient local)
``pkm/start_state``         sensor_msgs/JointState          simulator (start and resets, transient local)
``goal_pose``               geometry_msgs/PoseStamped       a user, RViz, Foxglove (the planner's goals)
``pkm/goal_progress``       pkm_msgs/GoalProgress           planner (while a goal is active)
``pkm/joint_trajectory``    trajectory_msgs/JointTrajectory a user's planner (the controller's input)
==========================  ==============================  ==========================

The planner serves the action ``pkm/move_to`` (pkm_msgs/MoveTo).

``tf`` and ``tf_static`` are relative like the rest: ``/tf`` and ``/tf_static`` in the root
namespace, ``/NS/tf`` in a namespace (one tf tree per robot; a viewer remaps to it).

Services of the simulator: ``pkm/inject_disturbance``, ``pkm/clear_disturbance``,
``pkm/reset_simulation``, ``pkm/step_simulation``, ``pkm/set_simulation_state``,
``pkm/get_simulation_state``.

Spinning: :func:`spin_node` runs a node either on a standard rclpy executor (what a
normal ROS 2 install does with any node, and what the in-process tests use) or on the
*fast path*: the node's hot subscriptions (the per-control-period messages) are waited
on directly with one rcl wait set in the main thread, while a standard executor in a
background thread serves everything else (services, parameters, timers).  The
standard executor rebuilds its wait set and wraps every callback in a task, about
0.3 ms per message here; the direct wait takes a few tens of microseconds.  Both paths
call the same callbacks, so they give the same results.
"""
from __future__ import annotations

import array
import math
import os
import re
import sys
import threading
import time
from typing import Any, Callable, Iterable, Sequence

import numpy as np

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rcl_interfaces.srv import ListParameters
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.guard_condition import GuardCondition
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg

from . import cdr

from pkm_sim.param_spec import REALTIME_PRIORITY, ParamSpec  # the parameter tables are data (ROS-free)

__all__ = [
    "TOPICS", "SERVICES", "ACTIONS", "INPUT_TOPICS", "COMMAND_TOPICS", "PLANNER_TOPICS", "LATCHED_TOPICS",
    "control_qos", "status_qos", "tf_qos", "latched_qos", "stamp_ns",
    "set_stamp", "ParamSpec", "REALTIME_PRIORITY", "declare_parameters", "check_parameter",
    "own_parameters", "parameter_changes", "parameters_result", "steady_clock", "DeferredReplies",
    "DirectCallbackGroup", "spin_node", "run_node_main", "topic_types",
    "parameter_type", "coerce_parameter_value", "PARAMETER_TYPE_WORDS", "nearest_name", "unknown_parameter_overrides",
]

TOPICS: dict[str, str] = {
    "clock": "/clock",
    "joint_states": "joint_states",
    "pose": "pkm/end_effector_pose",
    "kinematic_state": "pkm/kinematic_state",
    "disturbance": "pkm/disturbance",
    "markers": "pkm/markers",
    "setpoints": "pkm/setpoints",
    "planned_pose": "pkm/planned_pose",
    "efforts": "pkm/actuator_efforts",
    "controller_state": "pkm/controller_state",
    "diagnostics": "/diagnostics",
    "tf": "tf",
    "tf_static": "tf_static",
    "start_state": "pkm/start_state",
    "goal_pose": "goal_pose",
    "goal_progress": "pkm/goal_progress",
    "joint_trajectory": "pkm/joint_trajectory",
}

#: Keys of the topics the node set reads from its users: nobody publishes them unless a user does.
INPUT_TOPICS = ("goal_pose", "joint_trajectory")
#: Keys of the topics with messages only while someone commands the robot (a bag of a scripted run lacks them).
COMMAND_TOPICS = INPUT_TOPICS + ("goal_progress",)
#: Keys of the topics the planner publishes (absent with ``pkm launch --no-planner``).
PLANNER_TOPICS = ("setpoints", "planned_pose", "goal_progress")

#: Actions (served by the planner).
ACTIONS: dict[str, str] = {
    "move_to": "pkm/move_to",
}

SERVICES: dict[str, str] = {
    "inject_disturbance": "pkm/inject_disturbance",
    "clear_disturbance": "pkm/clear_disturbance",
    "reset_simulation": "pkm/reset_simulation",
    "step_simulation": "pkm/step_simulation",
    "set_simulation_state": "pkm/set_simulation_state",
    "get_simulation_state": "pkm/get_simulation_state",
}


#: Keys of :data:`TOPICS` published transient local, keep-last 1 (:func:`latched_qos`): a reader
#: that joins late still gets the last message (the rails' frames, the wrench acting now, the start state).
LATCHED_TOPICS = ("tf_static", "disturbance", "start_state")


def topic_types() -> dict[str, str]:
    """ROS type name of every topic of :data:`TOPICS` (for bags and ``pkm topic``)."""
    return {
        "clock": "rosgraph_msgs/msg/Clock",
        "joint_states": "sensor_msgs/msg/JointState",
        "pose": "geometry_msgs/msg/PoseStamped",
        "kinematic_state": "pkm_msgs/msg/KinematicState",
        "disturbance": "geometry_msgs/msg/WrenchStamped",
        "markers": "visualization_msgs/msg/MarkerArray",
        "setpoints": "pkm_msgs/msg/ActuatorSetpoints",
        "planned_pose": "geometry_msgs/msg/PoseStamped",
        "efforts": "sensor_msgs/msg/JointState",
        "controller_state": "pkm_msgs/msg/ControllerState",
        "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        "tf": "tf2_msgs/msg/TFMessage",
        "tf_static": "tf2_msgs/msg/TFMessage",
        "start_state": "sensor_msgs/msg/JointState",
        "goal_pose": "geometry_msgs/msg/PoseStamped",
        "goal_progress": "pkm_msgs/msg/GoalProgress",
        "joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    }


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


# ----------------------------------------------------------------------------- stamps
def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (the pairing key of lockstep)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp: Any, ns: int) -> None:
    """Write integer nanoseconds ``ns`` (>= 0) into a builtin_interfaces/Time."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    stamp.sec = sec
    stamp.nanosec = nsec


# ----------------------------------------------------------------------------- parameters
def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    extra = []
    if spec.choices:
        extra.append("one of " + ", ".join(spec.choices))
    if spec.length is not None:
        extra.append(f"{spec.length} entries")
    d = ParameterDescriptor(
        name=spec.name, description=spec.description, read_only=not spec.dynamic,
        additional_constraints="; ".join(extra),
    )
    if spec.ptype is not None:
        d.type = spec.ptype
    if spec.lo is not None and spec.hi is not None:
        is_int = isinstance(spec.default, int) and not isinstance(spec.default, bool) or (
            isinstance(spec.default, (list, tuple)) and spec.default and isinstance(spec.default[0], int))
        if is_int and float(spec.lo).is_integer() and float(spec.hi).is_integer():
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
        elif not isinstance(spec.default, (list, tuple)):
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    return d


#: What each rcl_interfaces/ParameterType holds, in words (for errors: "expected '3' got '2'" says nothing).
PARAMETER_TYPE_WORDS: dict[int, str] = {
    ParameterType.PARAMETER_BOOL: "a boolean (true or false)",
    ParameterType.PARAMETER_INTEGER: "an integer",
    ParameterType.PARAMETER_DOUBLE: "a floating-point number (double)",
    ParameterType.PARAMETER_STRING: "a string",
    ParameterType.PARAMETER_BYTE_ARRAY: "a byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "a list of booleans",
    ParameterType.PARAMETER_INTEGER_ARRAY: "a list of integers",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "a list of floating-point numbers",
    ParameterType.PARAMETER_STRING_ARRAY: "a list of strings",
}


def parameter_type(spec: ParamSpec) -> int:
    """The rcl_interfaces/ParameterType a spec is declared with (its ``ptype``, else its default's type)."""
    if spec.ptype is not None:
        return spec.ptype
    return int(Parameter.Type.from_parameter_value(list(spec.default) if isinstance(spec.default, tuple)
                                                   else spec.default))


def _exact_float(v: Any) -> float | None:
    if isinstance(v, float):
        return v
    if isinstance(v, str):
        # PyYAML (YAML 1.1) reads 1e-3 and -1e3 as text; rcl's parser, as YAML 1.2, as numbers
        t = v.strip()
        if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+", t):
            return float(t)
        return None
    if isinstance(v, int) and not isinstance(v, bool) and float(v) == v:
        return float(v)
    return None


def _exact_int(v: Any) -> int | None:
    if isinstance(v, int) and not isinstance(v, bool):
        return v
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return int(v)
    return None


def coerce_parameter_value(name: str, value: Any, ptype: int) -> Any:
    """``value`` as the parameter type ``ptype`` where the conversion is exact (100 -> 100.0 for a
    double, 2.0 -> 2 for an integer, [1, 2] -> [1.0, 2.0]); ValueError saying in words which
    type is wanted otherwise.  The one conversion of ``pkm param set``, ``pkm launch --set`` and
    the nodes' start-up overrides (``-p rotary.p:=100``)."""
    T = ParameterType
    if ptype == T.PARAMETER_NOT_SET or value is None:
        return value
    scalar = {T.PARAMETER_DOUBLE: _exact_float, T.PARAMETER_INTEGER: _exact_int,
              T.PARAMETER_BOOL: lambda v: v if isinstance(v, bool) else None,
              T.PARAMETER_STRING: lambda v: v if isinstance(v, str) else None}
    element = {T.PARAMETER_DOUBLE_ARRAY: scalar[T.PARAMETER_DOUBLE], T.PARAMETER_INTEGER_ARRAY: scalar[T.PARAMETER_INTEGER],
               T.PARAMETER_BOOL_ARRAY: scalar[T.PARAMETER_BOOL], T.PARAMETER_STRING_ARRAY: scalar[T.PARAMETER_STRING]}
    out: Any = None
    if ptype in scalar:
        out = scalar[ptype](value)
    elif ptype in element and isinstance(value, (list, tuple, array.array)):
        conv = [element[ptype](v) for v in value]
        out = None if any(v is None for v in conv) else conv
    elif ptype == T.PARAMETER_BYTE_ARRAY and isinstance(value, (bytes, list)):
        out = value
    if out is None:
        hint = {T.PARAMETER_STRING: " (quote it to pass text that looks like a number)",
                T.PARAMETER_DOUBLE: ", e.g. 100.0", T.PARAMETER_INTEGER: ", e.g. 100"}.get(ptype, "")
        raise ValueError(f"parameter {name!r} has value {value!r} ({_type_words_of(value)}); "
                         f"valid: {PARAMETER_TYPE_WORDS.get(ptype, f'type {ptype}')}{hint}")
    return out


def _type_words_of(value: Any) -> str:
    try:
        return PARAMETER_TYPE_WORDS[int(Parameter.Type.from_parameter_value(value))]
    except Exception:  # noqa: BLE001 - a value no parameter can hold
        return type(value).__name__


def nearest_name(name: str, names: Iterable[str]) -> str:
    """ "; did you mean 'x'?" for the closest of ``names`` to ``name`` (difflib), or ""."""
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown_parameter_overrides(node: Node) -> list[str]:
    """Overrides the node received (parameter files, ``-p``) for names it never declared.

    rclpy keeps them silently (a typo is a default used without a word).  ``qos_overrides.*``
    are rclpy's own, declared only for publishers that opt in: they are left out.
    """
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    return sorted(n for n in overrides if not node.has_parameter(n) and not n.startswith("qos_overrides."))


def check_parameter(spec: ParamSpec, value: Any) -> str | None:
    """Why ``value`` is not valid for ``spec`` (None if it is): type, finiteness, range, choices, length."""
    def bad(valid: str) -> str:
        return f"parameter {spec.name!r} has value {value!r}; valid: {valid}"

    if value is None:
        return None if spec.default is None or spec.ptype is not None else bad("a value")
    if spec.choices is not None:
        return None if value in spec.choices else bad("one of " + ", ".join(spec.choices))
    vals = list(value) if isinstance(value, (list, tuple, array.array, np.ndarray)) else [value]
    if spec.length is not None and isinstance(value, (list, tuple, array.array, np.ndarray)) and len(vals) != spec.length:
        return bad(f"{spec.length} entries")
    for v in vals:
        if isinstance(v, (bool, str)):
            continue
        if isinstance(v, (int, float)):
            if spec.finite and not math.isfinite(v):
                return bad("finite numbers")
            if spec.lo is not None and v < spec.lo or spec.hi is not None and v > spec.hi:
                return bad(f"numbers in [{spec.lo}, {spec.hi}]")
    return None


def declare_parameters(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` (overrides from parameter files apply) and check the values.

    Returns name -> value.  Raises ValueError naming the first invalid parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    out: dict[str, Any] = {}
    overrides = getattr(node, "_parameter_overrides", None)
    for s in specs:
        default = s.default
        given = overrides.get(s.name) if overrides is not None else None
        if given is not None and given.value is not None:
            # -p rotary.p:=100 is an integer: as a double it is exact (rclpy alone refuses it)
            v = coerce_parameter_value(s.name, given.value, parameter_type(s))
            why = check_parameter(s, v)  # ours names the valid range (rclpy's range check raises)
            if why:
                raise ValueError(why)
            if v is not given.value:
                overrides[s.name] = Parameter(s.name, value=v)
        try:
            if default is None or (isinstance(default, (list, tuple)) and len(default) == 0):
                if s.ptype is None:
                    raise AssertionError(f"ParamSpec {s.name}: an empty default needs ptype")
                p = node.declare_parameter(s.name, Parameter.Type(s.ptype), _descriptor(s))
            else:
                p = node.declare_parameter(s.name, list(default) if isinstance(default, tuple) else default,
                                           _descriptor(s))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ValueError(f"parameter {s.name!r}: {exc}") from None
        v = p.value
        if isinstance(v, array.array):
            v = v.tolist()
        why = check_parameter(s, v)
        if why:
            raise ValueError(why)
        out[s.name] = v
    return out


def own_parameters(specs: dict[str, ParamSpec], params: Iterable[Parameter]) -> list[tuple[ParamSpec, Parameter]]:
    """The parameters of a set request that the node declared from its specs, each with its spec.

    The others are rclpy's own (``use_sim_time``, ``start_type_description_service``,
    ``qos_overrides.*``): rclpy checks them (type, read-only) and acts on them itself, so a
    node's callback passes them over instead of refusing them.  Undeclared names never get
    this far: rclpy refuses them before any callback runs.
    """
    return [(specs[p.name], p) for p in params if p.name in specs]


def steady_clock() -> Clock:
    """A clock for the nodes' housekeeping timers: wall time whatever ``use_sim_time`` says
    (a timer on sim time would not fire before the first /clock, nor while paused)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def parameters_result(reason: str | None) -> SetParametersResult:
    """The answer to a set request: successful unless there is a ``reason`` (which rclpy reports)."""
    return SetParametersResult(successful=reason is None, reason=reason or "")


def parameter_changes(specs: dict[str, ParamSpec], params: Iterable[Parameter]) -> tuple[dict[str, Any], str | None]:
    """The node's own parameters of a set request as name -> value, checked against their specs.

    Returns (changes, None), or ({}, the reason) for the first parameter that cannot change
    at run time or whose value :func:`check_parameter` refuses.  Values are plain Python (an
    array parameter as a list, an integer for a double as a float); rclpy's own parameters
    are passed over (:func:`own_parameters`).
    """
    changes: dict[str, Any] = {}
    for spec, prm in own_parameters(specs, params):
        if not spec.dynamic:
            return {}, f"parameter {prm.name!r} cannot change at run time"
        v = prm.value
        if hasattr(v, "tolist"):  # array.array, numpy
            v = v.tolist()
        elif isinstance(v, tuple):
            v = list(v)
        elif prm.type_ == Parameter.Type.INTEGER and isinstance(spec.default, float):
            v = float(v)
        why = check_parameter(spec, v)
        if why:
            return {}, why
        changes[prm.name] = v
    return changes, None


#: A numeric parameter type -> the other one a value of it converts to where exact (integer <-> double, and arrays).
_NUMERIC_TWINS = {Parameter.Type.INTEGER: Parameter.Type.DOUBLE, Parameter.Type.DOUBLE: Parameter.Type.INTEGER,
                  Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY,
                  Parameter.Type.DOUBLE_ARRAY: Parameter.Type.INTEGER_ARRAY}


# ----------------------------------------------------------------------------- deferred replies
class DeferredReplies:
    """Answer some requests of a service later, without holding the executor.

    rclpy's executors send the response that a service callback returns
    (``Service.send_response(response, header)``).  A callback that must answer only once
    something has happened (StepSimulation with ``wait_until_done``) calls :meth:`defer`
    on its response and returns it: the executor's send is held, with the request's
    header, until :meth:`send` is called for that response.  The executor goes on serving
    every other callback meanwhile (a blocking wait in the callback would stall it, and on
    a single-threaded executor deadlock the steps it waits for).
    """

    def __init__(self, service: Any) -> None:
        self._send_now = service.send_response
        self._lock = threading.Lock()
        self._deferred: set[int] = set()  # ids of responses whose send is to be held
        self._held: dict[int, tuple[Any, Any]] = {}  # id -> (response, header)
        service.send_response = self._send_or_hold

    def defer(self, response: Any) -> None:
        """Hold the executor's send of ``response`` (the object the callback returns)."""
        with self._lock:
            self._deferred.add(id(response))

    def _send_or_hold(self, response: Any, header: Any) -> None:
        with self._lock:
            key = id(response)
            if key in self._deferred:
                self._deferred.discard(key)
                self._held[key] = (response, header)
                return
        self._send_now(response, header)

    def send(self, response: Any) -> None:
        """Send a deferred ``response`` now (or let the executor send it, if it has not yet)."""
        with self._lock:
            key = id(response)
            if key in self._deferred:  # the callback has not returned it yet: no hold
                self._deferred.discard(key)
                return
            item = self._held.pop(key, None)
        if item is not None:
            self._send_now(*item)


# ----------------------------------------------------------------------------- diagnostics
def log_at(logger: Any, level: int, message: str) -> None:
    """Log at 0 info, 1 warning, 2 error (one call site per severity, as rclpy requires)."""
    if level <= 0:
        logger.info(message)
    elif level == 1:
        logger.warning(message)
    else:
        logger.error(message)


def diagnostic_array(node: Node, level: int, message: str, values: dict[str, Any] | None = None,
                     stamp_ns_: int | None = None) -> Any:
    """A diagnostic_msgs/DiagnosticArray with one status named after the node.

    ``level``: 0 OK, 1 WARN, 2 ERROR (diagnostic_msgs/DiagnosticStatus); ``stamp_ns_`` the
    sim time (ns) the status refers to (default: the node clock).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    if stamp_ns_ is None:
        arr.header.stamp = node.get_clock().now().to_msg()
    else:
        set_stamp(arr.header.stamp, stamp_ns_)
    st = DiagnosticStatus(level=bytes([int(level)]), name=node.get_fully_qualified_name(), message=message,
                          hardware_id="redundant_pkm")
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    arr.status = [st]
    return arr


# ----------------------------------------------------------------------------- spinning
class DirectCallbackGroup(CallbackGroup):
    """A callback group no executor runs: its entities are served by the fast loop."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class HotNode(Node):
    """A node with a fast path: ``hot_subscriptions`` are served directly by :func:`spin_node`.

    Subclasses create their per-period subscriptions with :meth:`hot_subscription` and may
    implement :meth:`hot_deadline_ns` / :meth:`on_hot_deadline` (a wall-clock deadline on
    ``time.monotonic_ns``, used by the simulator's realtime mode instead of a timer).
    """

    def __init__(self, name: str, *, fast_path: bool = False, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.fast_path = bool(fast_path)
        self.hot_subscriptions: list[Any] = []
        self._direct_group = DirectCallbackGroup() if self.fast_path else None
        #: s of CPU time (this thread) spent in the ROS-free core (sim.step, planner.setpoint, controller.step)
        self.core_time = 0.0
        #: hot-path accounting of the fast loop: messages taken, wall and CPU s in their callbacks
        #: (CPU time does not count the time the OS gives other processes), wall s waiting
        self.hot_stats = {"messages": 0, "callback_s": 0.0, "callback_cpu_s": 0.0, "wait_s": 0.0, "loops": 0}
        #: s the fast loop sleeps after a batch before it waits again (no deadline set), so that the
        #: next wake takes several messages: a recorder sets it (one wake per message costs a context
        #: switch each on the cores the recorded loop needs); 0 = wait again at once
        self.hot_batch_gap_s = 0.0
        #: bumped when hot_subscriptions change at run time: the fast loop rebuilds its wait set
        self.hot_version = 0
        self._clock_sub: Any = None  # the hot /clock subscription (the node's own, or one for sim time)
        self._stamp_clock = False  # a hot subscription's header stamps set the sim clock (no /clock needed)
        #: use_sim_time on the fast path: the hot /clock subscription sets the node clock
        self._sim_time = self.fast_path and self.get_parameter("use_sim_time").value is True
        after_set = getattr(self, "add_post_set_parameters_callback", None)  # rclpy >= Iron
        if self.fast_path and after_set is not None:
            after_set(self._after_parameters)
        before_set = getattr(self, "add_pre_set_parameters_callback", None)  # rclpy >= Iron
        if before_set is not None:
            before_set(self._as_declared_types)

    def _as_declared_types(self, params: list[Parameter]) -> list[Parameter]:
        """rclpy's pre-set callback: a number given as the other numeric type than the one declared is
        converted where that is exact (``ros2 param set /controller rotary.p 120`` sends the integer
        120 for a double: 120.0; 2.0 for an integer: 2), before rclpy's type check refuses it."""
        out = []
        for prm in params:
            declared = _NUMERIC_TWINS.get(prm.type_)
            if declared is not None and self.has_parameter(prm.name):
                have = self.describe_parameter(prm.name).type or self.get_parameter(prm.name).type_
                if int(have) == int(declared):
                    try:
                        prm = Parameter(prm.name, declared, coerce_parameter_value(prm.name, prm.value, int(declared)))
                    except ValueError:  # not exact (an integer beyond 2^53): rclpy says which type it wants
                        pass
            out.append(prm)
        return out

    # ------------------------------------------------------------------ sim time on the fast path
    def take_clock_on_fast_path(self) -> None:
        """With ``use_sim_time``, take ``/clock`` in the fast loop instead of rclpy's executor
        (called by the fast loop as it starts, and when ``use_sim_time`` is switched on).

        rclpy's TimeSource subscribes to /clock with a callback its executor runs: one executor
        spin (the wait set of every service, timer and guard condition, rebuilt in Python) per
        /clock message, that is per control period, on the thread that shares the GIL with the
        fast loop; it halved the lockstep loop's rate.  Here the node's hot /clock subscription
        (its own, as the planner's, or one made for this) or the header stamps of a hot
        subscription made with ``stamps_clock`` (the controller's ``joint_states``: no /clock
        delivery at all, each costs the publisher ~0.1 ms per reader here) set the node clock
        (``ROSClock.set_ros_time_override``, what the TimeSource's callback does) and the
        TimeSource's subscription is destroyed (left in place and untaken, its message would
        keep the executor's wait set ready: a busy executor).  rclpy keeps the rest: the
        parameter and ``ros_time_is_active``, on and off at run time (where rclpy lacks post-set
        callbacks, its executor serves the subscription it makes when switched on, as before).
        """
        if not self._sim_time:
            return
        if self._clock_sub is None and not self._stamp_clock:
            self.hot_subscription(ClockMsg, TOPICS["clock"], lambda data: None, clock_qos(), raw=True)
        for sub in list(self.subscriptions):
            if isinstance(getattr(sub.callback, "__self__", None), TimeSource):
                self.destroy_subscription(sub)
        self.hot_version += 1
        self.wake_hot_loop()

    def _set_sim_clock(self, data: Any) -> None:
        ns = cdr.decode_clock_ns(data) if isinstance(data, (bytes, memoryview)) else stamp_ns(data.clock)
        self.get_clock().set_ros_time_override(Time(nanoseconds=ns, clock_type=ClockType.ROS_TIME))

    def _after_parameters(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name == "use_sim_time":
                self._sim_time = p.value is True
                self.take_clock_on_fast_path()

    def watch_parameters(self, specs: Iterable[ParamSpec]) -> None:
        """Take run-time changes of the parameters of ``specs`` (declared with :func:`declare_parameters`).

        One set-parameters callback for every node: the request's own parameters are checked
        (:func:`parameter_changes`: dynamic, type, range, choices, length) and, if all pass and
        any is there, handed to :meth:`apply_parameters`; a refusal names the parameter and why.
        """
        self._specs = {s.name: s for s in specs}
        self.add_on_set_parameters_callback(self._on_parameters)

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes, why = parameter_changes(self._specs, params)
        if why is None and changes:
            why = self.apply_parameters(changes)
        return parameters_result(why)

    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """The node's hook for checked run-time changes (name -> value): apply them, or return why
        they are refused (the reason the set request reports; nothing is changed then)."""
        return "this node takes no parameter changes at run time"

    def hot_subscription(self, msg_type: Any, topic: str, callback: Callable[..., None], qos: QoSProfile,
                         raw: bool = False, stamps_clock: bool = False, with_info: bool = False) -> Any:
        """A per-period subscription; an exception in ``callback`` is logged, never fatal (any executor).

        ``with_info``: ``callback(msg, info)`` with rclpy's message info (``publisher_gid`` ...), on
        the fast path as on an executor; else ``callback(msg)``.

        ``stamps_clock``: the messages (raw, a ``std_msgs/Header`` first) are stamped with the
        simulator's clock of the period they belong to, published with that ``/clock``: with
        ``use_sim_time`` on the fast path, their stamps set the node clock and the node needs no
        ``/clock`` subscription of its own (the controller and ``joint_states``: one delivery
        less per period, see :meth:`take_clock_on_fast_path`).
        """
        logger = self.get_logger()

        clock = (msg_type is ClockMsg and topic == TOPICS["clock"]) or (stamps_clock and raw)
        self._stamp_clock = self._stamp_clock or (stamps_clock and raw)

        def guarded(msg: Any) -> None:
            try:
                if clock and self._sim_time:
                    try:
                        self._set_sim_clock(msg)
                    except cdr.CdrError:
                        if not stamps_clock:
                            raise  # (a malformed state is the callback's to report)
                callback(msg)
            except Exception as exc:  # noqa: BLE001 - one bad message must not stop the node
                logger.error(f"callback on {topic} failed: {type(exc).__name__}: {exc}", throttle_duration_sec=1.0)

        def guarded_with_info(msg: Any, info: Any) -> None:  # (rclpy's executors pass the info to a 2-argument callback)
            try:
                callback(msg, info)
            except Exception as exc:  # noqa: BLE001 - as above
                logger.error(f"callback on {topic} failed: {type(exc).__name__}: {exc}", throttle_duration_sec=1.0)

        sub = self.create_subscription(msg_type, topic, guarded_with_info if with_info else guarded, qos, raw=raw,
                                       callback_group=self._direct_group)
        sub.pkm_with_info = with_info  # read by the fast loop
        self.hot_subscriptions.append(sub)
        if clock and not stamps_clock:
            self._clock_sub = sub
        self.hot_version += 1  # made at run time (from another thread): the fast loop waits on it from its next round
        self.wake_hot_loop()
        return sub

    def decoded_joint_state(self, data: bytes) -> tuple | None:
        """A raw ``joint_states`` message decoded (:func:`pkm_ros.cdr.decode_joint_state`), or None with
        a throttled warning for one that is not a JointState (a bad message never stops the node)."""
        try:
            return cdr.decode_joint_state(data)
        except cdr.CdrError as exc:
            self.get_logger().warning(f"ignored a joint_states message: {exc}", throttle_duration_sec=2.0)
            return None

    def optional_publisher(self, msg_type: Any, topic: str, qos: QoSProfile) -> Any:
        """A publisher whose messages are built only while someone subscribes (see :meth:`listened`).

        Diagnostic streams (pose, kinematic state, controller state, markers) cost more to build
        than to send; nobody listening, they are skipped.  A subscriber is seen when it matches
        or leaves (the publisher's matched event, run by the executor thread): no polling timer,
        whose every tick would cost an executor spin (about 1 ms of CPU here, docs/ros.md).
        """
        if not hasattr(self, "_optional"):
            self._optional: dict[Any, bool] = {}
        box: list[Any] = []

        def matched(info: Any) -> None:
            if box:
                self._optional[box[0]] = info.current_count > 0

        pub = self.create_publisher(msg_type, topic, qos, event_callbacks=PublisherEventCallbacks(matched=matched))
        box.append(pub)
        self._optional[pub] = pub.get_subscription_count() > 0
        return pub

    def refresh_listeners(self) -> None:
        """Re-read every optional publisher's subscriber count now (the matched events keep it
        current; this is for a start-up that must not wait for the executor thread)."""
        for pub in self._optional:
            self._optional[pub] = pub.get_subscription_count() > 0

    def listened(self, pub: Any) -> bool:
        """True if ``pub`` (an optional publisher) has a subscriber (as of its last matched event)."""
        return self._optional[pub]

    def hot_deadline_ns(self) -> int | None:
        """Monotonic time (ns) at which :meth:`on_hot_deadline` must run next, or None."""
        return None

    def wake_hot_loop(self) -> None:
        """Make the fast loop re-read :meth:`hot_deadline_ns` now (call it from another thread
        after setting a new, earlier deadline: else the loop notices it only when its current
        wait ends, up to 50 ms later)."""
        gc = getattr(self, "_hot_wake", None)
        if gc is not None:
            gc.trigger()

    def on_hot_deadline(self) -> None:
        """Called by the fast loop at (or just after) :meth:`hot_deadline_ns`."""

    def on_hot_batch(self) -> None:
        """Called by the fast loop once every queued message of the ready subscriptions was taken
        (a node that must answer only the newest of several queued messages answers here)."""


def spin_node(node: Node, *, fast: bool | None = None, until: Callable[[], bool] | None = None) -> None:
    """Spin ``node`` until shutdown (or ``until()`` is true): fast path if the node was built for it."""
    fast = getattr(node, "fast_path", False) if fast is None else fast
    if not fast:
        ex = rclpy.executors.SingleThreadedExecutor(context=node.context)
        ex.add_node(node)
        try:
            while node.context.ok() and not (until and until()):
                ex.spin_once(timeout_sec=0.1)
        finally:
            ex.remove_node(node)
            ex.shutdown()
        return
    _spin_fast(node, until)


#: ns before a deadline from which the fast loop stops waiting in rcl and sleeps (clock_nanosleep)
#: straight to the deadline, then takes what came and steps: a wait set's timeout overshoots by
#: 0.1-2 ms on a busy machine (it re-takes DDS locks on waking), a sleep by ~0.05 ms.  Messages
#: that come in the last stretch are taken at the deadline, before the step they feed: nothing
#: in the loop needs them sooner.  (Polling every 0.2 ms over the last 3 ms cost 15 wait-set
#: rounds per 5 ms period, CPU that grew with the period and starved a recorder.)
_SLEEP_MARGIN_NS = 1_000_000
#: s, the GIL switch interval of a process whose fast loop runs under SCHED_FIFO (default 5 ms).
_REALTIME_SWITCH_INTERVAL = 1e-4


def _spin_fast(node: HotNode, until: Callable[[], bool] | None) -> None:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerGuardCondition

    ctx = node.context
    node.take_clock_on_fast_path()  # use_sim_time: /clock taken here, not by the executor
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()

    def background() -> None:
        # one step below the fast loop: never preempted by ordinary processes while it holds
        # the GIL the fast loop waits for (services, timers: short callbacks)
        prio = getattr(node, "realtime_priority", 0)
        _set_realtime_priority(node, prio - 1 if prio > 1 else 0, "executor thread")
        while ctx.ok() and not stop.is_set():
            try:
                ex.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - a failed callback must not stop the services
                if ctx.ok() and not stop.is_set():
                    node.get_logger().error(f"callback failed: {type(exc).__name__}: {exc}")
    th = threading.Thread(target=background, name=f"{node.get_name()}-executor", daemon=True)
    th.start()
    # woken by rclpy's SIGINT handler where it is installed (an rclpy.init() of the caller's); a node
    # process has it off (run_node_main): there the stop is raised once the wait returns (<= 50 ms)
    sigint = SignalHandlerGuardCondition(context=ctx)
    wake = GuardCondition(None, None, context=ctx)  # triggered by node.wake_hot_loop()
    node._hot_wake = wake
    if _set_realtime_priority(node, getattr(node, "realtime_priority", 0), "fast loop"):
        # the executor thread runs Python between its waits (timers, services): holding the GIL it
        # kept the FIFO loop waiting until the default 5 ms switch interval (p99 lateness ~1 ms)
        sys.setswitchinterval(_REALTIME_SWITCH_INTERVAL)
    version: int | None = None  # the hot_version the wait set was built for (None: not yet)
    max_wait = 50_000_000
    stats = node.hot_stats
    perf = time.perf_counter
    cpu = time.thread_time
    try:
        while ctx.ok() and not (until and until()):
            if node.hot_version != version:  # first, or a hot subscription came at run time (sim time on)
                version = node.hot_version  # read before the list: a change after it is seen next time
                subs = list(node.hot_subscriptions)
                ws = _rclpy.WaitSet(len(subs), 2, 0, 0, 0, 0, ctx.handle)
                pointers = [(s.handle.pointer, s, getattr(s, "pkm_with_info", False)) for s in subs]
            dl = node.hot_deadline_ns()
            timeout = max_wait
            if dl is not None:
                left = dl - time.monotonic_ns()
                if left <= _SLEEP_MARGIN_NS:  # the last stretch: one precise sleep, then take what came
                    if left > 0:
                        time.sleep(left * 1e-9)
                    timeout = 0
                else:
                    timeout = min(max_wait, left - _SLEEP_MARGIN_NS)
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.add_guard_condition(sigint.handle)
            ws.add_guard_condition(wake.handle)
            t0 = perf()
            ws.wait(timeout)
            t1 = perf()
            c1 = cpu()
            stats["wait_s"] += t1 - t0
            stats["loops"] += 1
            if not ctx.ok():
                break
            ready = ws.get_ready_entities("subscription")
            if ready:
                for ptr, s, with_info in pointers:
                    if ptr in ready:
                        while True:
                            taken = s.handle.take_message(s.msg_type, s.raw)
                            if taken is None:
                                break
                            stats["messages"] += 1
                            try:
                                if with_info:
                                    s.callback(taken[0], taken[1])
                                else:
                                    s.callback(taken[0])
                            except Exception as exc:  # noqa: BLE001 - one bad message must not stop the node
                                node.get_logger().error(
                                    f"callback on {s.topic_name} failed: {type(exc).__name__}: {exc}",
                                    throttle_duration_sec=1.0)
                try:
                    node.on_hot_batch()
                except Exception as exc:  # noqa: BLE001 - as for a callback
                    node.get_logger().error(f"on_hot_batch failed: {type(exc).__name__}: {exc}",
                                            throttle_duration_sec=1.0)
            if dl is not None and time.monotonic_ns() >= dl:
                node.on_hot_deadline()
            stats["callback_s"] += perf() - t1
            stats["callback_cpu_s"] += cpu() - c1
            if ready and dl is None and node.hot_batch_gap_s > 0.0:
                time.sleep(node.hot_batch_gap_s)
    finally:
        stop.set()
        th.join(timeout=2.0)
        node._hot_wake = None
        for g in (sigint, wake):
            try:
                g.destroy()
            except Exception:  # noqa: BLE001
                pass
        ex.remove_node(node)
        ex.shutdown()


def _set_realtime_priority(node: Node, priority: int, what: str) -> bool:
    """SCHED_FIFO ``priority`` (1-99) for the calling thread; 0 leaves it alone.  Refused (no
    privilege: root, CAP_SYS_NICE or an rtprio limit, as for ros2_control's realtime loop), it
    warns once and runs on with normal scheduling.  True if the thread now runs under FIFO."""
    if priority <= 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, AttributeError) as exc:
        node.get_logger().warning(f"realtime_priority {priority}: SCHED_FIFO refused for the {what} ({exc}); "
                                  "running with normal scheduling (grant an rtprio limit to use it)")
        return False
    return True


def hot_summary(node: Any) -> str:
    """One line on where the fast loop's time went (for the log at shutdown)."""
    st = getattr(node, "hot_stats", None)
    if not st or not st["messages"]:
        return ""
    n = st["messages"]
    return (f"fast loop: {n} messages, {1e6 * st['callback_s'] / n:.1f} us of work per message "
            f"({1e6 * st['callback_cpu_s'] / n:.1f} us CPU, {1e6 * getattr(node, 'core_time', 0.0) / n:.1f} us CPU "
            f"of it in the core), {st['wait_s']:.2f} s waiting in {st['loops']} waits")


def ros_argument_values(args: Sequence[str], flags: tuple[str, ...]) -> list[str]:
    """The values following any of ``flags`` in the ``--ros-args`` sections of ``args``."""
    out, ros, it = [], False, iter(args)
    for a in it:
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif ros and a in flags:
            out.append(next(it, ""))
    return out


def command_line_parameters(args: Sequence[str]) -> list[str]:
    """The names given with ``-p NAME:=VALUE`` / ``--param NAME:=VALUE`` in ``--ros-args`` sections."""
    return [item.partition(":=")[0] for item in ros_argument_values(args, ("-p", "--param"))]


def _check_overrides(node: Node, args: Sequence[str]) -> None:
    """ValueError for a ``-p`` parameter the node does not declare; a warning for one from a file."""
    unknown = unknown_parameter_overrides(node)
    if not unknown:
        return
    declared = node.list_parameters([], ListParameters.Request.DEPTH_RECURSIVE).names
    cli = set(command_line_parameters(args))
    for name in unknown:
        if name in cli:
            raise ValueError(f"parameter {name!r} (-p): node {node.get_name()!r} has no such parameter"
                             f"{nearest_name(name, declared)}")
    for name in unknown:
        node.get_logger().warning(f"parameter {name!r} from a parameter file: node {node.get_name()!r} has no such "
                                  f"parameter, ignored{nearest_name(name, declared)}")


def _stop_on_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread: a node stops the same way
    (its clean shutdown) on Ctrl-C, ``kill``, the launcher's stop and the parent-death signal,
    at whatever point it has reached, and its context stays valid until that shutdown."""
    import signal

    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def _protect_clean_up() -> None:
    """From here on a second SIGINT is ignored (it must not break the clean-up) and SIGTERM
    ends the process (the launcher's next step for a node that does not exit), first writing
    every thread's stack to stderr: where a clean-up got stuck."""
    import faulthandler
    import signal

    for sig, action in ((signal.SIGINT, signal.SIG_IGN), (signal.SIGTERM, signal.SIG_DFL)):
        while True:
            try:
                signal.signal(sig, action)
                break
            except KeyboardInterrupt:  # signal.signal first delivers one still pending: it is this stop
                continue
    try:
        faulthandler.register(signal.SIGTERM, all_threads=True, chain=True)  # chain: then SIG_DFL ends it
    except (ValueError, OSError, RuntimeError):  # no usable stderr (closed, not a file)
        pass


def run_node_main(make_node: Callable[..., Node], args: Sequence[str] | None = None, *,
                  name: str | None = None) -> int:
    """The body of every node's ``main``: init, build, spin (fast path unless PKM_STANDARD_EXECUTOR=1), shut down.

    Errors in the parameters are reported on one line and exit with status 2 (no traceback):
    a value out of range or of the wrong type, a parameter given with ``-p`` that the node
    does not declare (the nearest name is suggested; one from a parameter file is a warning,
    since a ``/**`` section serves every node), a missing ``--params-file``, a file that is not
    valid YAML (its line and column), an unreadable file.  ``name``: the node's name before the
    remaps; a live node of the same fully qualified name on the domain stops the start before the
    node is built, on one line with status 2 (:mod:`pkm_ros.live_nodes`).
    Under ``pkm launch`` the node also stops when the launcher dies (:mod:`pkm_sim.parent_death`).
    SIGINT and SIGTERM stop it cleanly (status 0) at any point, while it is built too.
    """
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        _stop_on_signals()
    try:
        return _run_node(make_node, args, main_thread, name)
    except KeyboardInterrupt:  # stopped before there was a node: at follow_parent, in rclpy.init
        return 0


def _params_file_error(argv: Sequence[str]) -> str | None:
    """Why a ``--params-file`` of ``argv`` cannot be read (missing, not a regular file, not YAML), or
    None: checked before rcl reads them, which logs several lines of its own for each of these."""
    from pkm_sim.config_files import load_config_yaml

    for f in ros_argument_values(argv, ("--params-file",)):
        if not os.path.isfile(f):
            return f"--params-file {f!r}: {'not a regular file' if os.path.exists(f) else 'no such file'}"
        try:
            load_config_yaml(f, "--params-file")
        except ValueError as exc:
            return str(exc)
    return None


def _run_node(make_node: Callable[..., Node], args: Sequence[str] | None, main_thread: bool,
              name: str | None) -> int:
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    from pkm_sim.parent_death import follow_parent

    from .live_nodes import NAMES_CHECKED_ENV, already_running, live_nodes

    follow_parent()

    argv = list(sys.argv[1:] if args is None else args)
    why = _params_file_error(argv)
    if why:
        print(f"[ERROR] {why}", file=sys.stderr, flush=True)
        return 2
    try:
        # rclpy's own handlers off: they shut the context down from a signal thread at any moment,
        # so a Ctrl-C while the node was being built failed its next create_publisher (exit 1)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's argument errors (a missing --params-file ...)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"[ERROR] bad ROS arguments: {first}", file=sys.stderr, flush=True)
        return 2
    node = None
    code = 0
    try:
        if name is not None and os.environ.get(NAMES_CHECKED_ENV) != "1":
            running = live_nodes(None, probe=name)  # before the node exists: it would join the other set
            if running:
                print(f"[ERROR] {already_running(running, rclpy.get_default_context().get_domain_id())}",
                      file=sys.stderr, flush=True)
                return 2
        fast = os.environ.get("PKM_STANDARD_EXECUTOR", "") not in ("1", "true", "yes")
        node = make_node(fast_path=fast)
        _check_overrides(node, argv)
        spin_node(node)
    except KeyboardInterrupt:
        pass
    except rclpy.executors.ExternalShutdownException:
        pass
    except (ValueError, ParameterException) as exc:
        print(f"[ERROR] {exc}", file=sys.stderr, flush=True)
        code = 2
    except OSError as exc:  # e.g. robot:= a folder
        print(f"[ERROR] cannot read {exc.filename!r}: {exc.strerror or exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if main_thread:
            _protect_clean_up()
        if node is not None:
            line = hot_summary(node)
            if line:
                try:
                    node.get_logger().info(line)
                except Exception:  # noqa: BLE001 - logging may be shut down already
                    print(line, flush=True)
            close = getattr(node, "close", None)
            if close:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code
