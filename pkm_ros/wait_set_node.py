"""The node class of the three nodes and the ``pkm`` tools: per-period ("hot") subscriptions that
the wait-set loop (:mod:`pkm_ros.wait_set_loop`) takes straight from rcl, sim time set from them,
publishers built only while someone listens, and the checked parameter callbacks."""
from __future__ import annotations

from typing import Any, Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.clock import ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.time import Time
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg

from . import cdr
from .interfaces import TOPICS, clock_qos
from .parameters import CheckedParameters
from .stamps import stamp_ns

__all__ = ["WaitSetNode"]


class DirectCallbackGroup(CallbackGroup):
    """A callback group no executor runs: its entities are served by the wait-set loop."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class WaitSetNode(CheckedParameters, Node):
    """A node whose per-period ``hot_subscriptions`` can be served straight from one rcl wait set
    (:func:`pkm_ros.wait_set_loop.spin_node` with ``fast_path``).

    Subclasses create their per-period subscriptions with :meth:`hot_subscription` and may
    implement :meth:`hot_deadline_ns` / :meth:`on_hot_deadline` (a wall-clock deadline on
    ``time.monotonic_ns``, used by the simulator's realtime mode instead of a timer).
    """

    #: s of CPU time (the stepping thread) spent in the ROS-free core (sim.step, planner.setpoint, controller.step)
    core_time = 0.0

    def __init__(self, name: str, *, fast_path: bool = False, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.fast_path = bool(fast_path)
        self.hot_subscriptions: list[Any] = []
        self._direct_group = DirectCallbackGroup() if self.fast_path else None
        #: hot-path accounting of the wait-set loop: messages taken, wall and CPU s in their callbacks
        #: (CPU time does not count the time the OS gives other processes), wall s waiting
        self.hot_stats = {"messages": 0, "callback_s": 0.0, "callback_cpu_s": 0.0, "wait_s": 0.0, "loops": 0}
        #: s the wait-set loop sleeps after a batch before it waits again (no deadline set), so that the
        #: next wake takes several messages: a recorder sets it (one wake per message costs a context
        #: switch each on the cores the recorded loop needs); 0 = wait again at once
        self.hot_batch_gap_s = 0.0
        #: bumped when hot_subscriptions change at run time: the wait-set loop rebuilds its wait set
        self.hot_version = 0
        self._clock_sub: Any = None  # the hot /clock subscription (the node's own, or one for sim time)
        self._stamp_clock = False  # a hot subscription's header stamps set the sim clock (no /clock needed)
        #: use_sim_time on the fast path: the hot /clock subscription sets the node clock
        self._sim_time = self.fast_path and self.get_parameter("use_sim_time").value is True
        after_set = getattr(self, "add_post_set_parameters_callback", None)  # rclpy >= Iron
        if self.fast_path and after_set is not None:
            after_set(self._after_parameters)
        self.convert_numeric_parameter_types()

    # ------------------------------------------------------------------ sim time on the fast path
    def take_clock_on_fast_path(self) -> None:
        """With ``use_sim_time``, take ``/clock`` in the wait-set loop instead of rclpy's executor
        (called by the loop as it starts, and when ``use_sim_time`` is switched on).

        rclpy's TimeSource subscribes to /clock with a callback its executor runs: one executor
        spin per control period on the thread that shares the GIL with the wait-set loop.  Here
        the node's hot /clock subscription (its own, as the planner's, or one made for this) or
        the header stamps of a hot subscription made with ``stamps_clock`` (the controller's
        ``joint_states``: no /clock delivery at all) set the node clock
        (``ROSClock.set_ros_time_override``, what the TimeSource's callback does), and the
        TimeSource's subscription is destroyed (left in place and untaken, its message would keep
        the executor's wait set ready).  rclpy keeps the parameter and ``ros_time_is_active``, on
        and off at run time (where rclpy lacks post-set callbacks, its executor serves the
        subscription it makes when switched on).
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
        sub.pkm_with_info = with_info  # read by the wait-set loop
        self.hot_subscriptions.append(sub)
        if clock and not stamps_clock:
            self._clock_sub = sub
        self.hot_version += 1  # made at run time (another thread): the wait-set loop waits on it from its next round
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
        whose every tick would cost an executor spin (docs/ros.md).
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
        """Make the wait-set loop re-read :meth:`hot_deadline_ns` now (call it from another thread
        after setting a new, earlier deadline: else the loop notices it only when its current
        wait ends, up to 50 ms later)."""
        gc = getattr(self, "_hot_wake", None)
        if gc is not None:
            gc.trigger()

    def on_hot_deadline(self) -> None:
        """Called by the wait-set loop at (or just after) :meth:`hot_deadline_ns`."""

    def on_hot_batch(self) -> None:
        """Called by the wait-set loop once every queued message of the ready subscriptions was taken
        (a node that must answer only the newest of several queued messages answers here)."""
