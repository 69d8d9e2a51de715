"""The planner node's goal interfaces: the ``goal_pose`` topic, the ``pkm/move_to`` action
(feedback, result, cancel), ``pkm/goal_progress`` and the measured state of goals (``joint_states``,
from the first goal on), over :class:`pkm_planner.goals.GoalPlanner`."""
from __future__ import annotations

import threading
import time
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.action import CancelResponse, GoalResponse

from pkm_msgs.action import MoveTo
from pkm_msgs.msg import GoalProgress
from pkm_msgs.srv import GetSimulationState
from sensor_msgs.msg import JointState

from pkm_ros.deferred_replies import DeferredResultActionServer
from pkm_ros.interfaces import ACTIONS, SERVICES, TOPICS, control_qos, status_qos
from pkm_ros.stamps import set_stamp, stamp_ns
from pkm_sim.robot import JOINT_NAMES

from ..goal_types import CANCELED, SHUTDOWN, Goal, GoalRejected, GoalRequest, Progress, planar_pose

__all__ = ["GoalInterfaces"]


def pose_of(msg: PoseStamped, frame: str) -> Any:
    """[x, y, alpha] of a PoseStamped in ``frame`` (GoalRejected says why not)."""
    q, x = msg.pose.orientation, msg.pose.position
    return planar_pose(msg.header.frame_id, frame, (x.x, x.y, x.z), (q.x, q.y, q.z, q.w))


def progress_message(pr: Progress, frame: str) -> GoalProgress:
    m = GoalProgress()
    set_stamp(m.header.stamp, pr.stamp_ns)
    m.header.frame_id = frame
    m.goal, m.phase, m.progress, m.time_remaining = pr.label, pr.phase, pr.progress, pr.time_remaining
    m.planned_pose = [float(v) for v in pr.planned_pose]
    if pr.measured is not None:
        m.measured_pose = [float(v) for v in pr.measured.pose]
        m.position_error, m.orientation_error = pr.position_error, pr.orientation_error
        m.distance_remaining, m.type2_margin = pr.distance_remaining, pr.measured.margin
        m.zeta = [float(v) for v in pr.measured.zeta]
    return m


class GoalInterfaces:
    """The goal topic and the action of ``node`` (the PlannerNode); every call into the core under its lock."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.pub_progress = node.optional_publisher(GoalProgress, TOPICS["goal_progress"], status_qos())
        self._goals: dict[bytes, Goal] = {}  # action goals by goal id
        self._accepted: Goal | None = None  # accepted by goal_callback, bound to its handle next
        self._joints: Any = None  # the joint_states subscription (from the first goal on)
        node.create_subscription(PoseStamped, TOPICS["goal_pose"], self._on_goal_pose, 10)
        # lockstep or realtime: whether publishing waits for a plan computed at run time; asked once, at a clock
        self._mode_client = node.create_client(GetSimulationState, SERVICES["get_simulation_state"])
        self._mode_asked = False
        self.action = DeferredResultActionServer(
            node, MoveTo, ACTIONS["move_to"], self._execute, goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel)

    def _rejected(self, label: str, why: Exception) -> None:
        self.node.diag(1, f"goal {label!r} rejected: {why}", self.node.last_clock, label)

    def _submit(self, req: GoalRequest) -> Goal:
        """Under the lock: the core's checks and the new plan, published at once from the next grid point."""
        node = self.node
        try:
            goal = node.core.submit(req, node.stream.k_next(node.last_clock), node.last_clock)
        except GoalRejected as exc:
            why = exc
        except Exception as exc:  # noqa: BLE001 - a bad goal never stops the node: it is refused, with what went wrong
            why = GoalRejected(f"{type(exc).__name__}: {exc}")
        else:
            why = None
        if why is not None:
            node.handle_events()
            self._rejected(req.label, why)
            raise why
        job = node.core.take_work()
        if job is not None:
            threading.Thread(target=self._work, args=(job,), name="planner-goal-work", daemon=True).start()
        node.refill(node.last_clock or 0, now=True)
        return goal

    def _work(self, job: Any) -> None:
        """A goal's slow job (an optimised profile), outside the lock; then publishing goes on."""
        job()
        with self.node.lock:
            self.node.core.work_done()
            self.node.refill(self.node.last_clock or 0, now=True)

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        label = TOPICS["goal_pose"]
        with self.node.lock:
            try:
                pose = pose_of(msg, self.node.frame_id)
            except GoalRejected as exc:
                self._rejected(label, exc)
                return
            try:
                self._submit(GoalRequest([pose], label=label, stamp_ns=stamp_ns(msg.header.stamp)))
            except GoalRejected:  # (said by _submit)
                pass

    def _on_goal(self, goal: MoveTo.Goal) -> GoalResponse:
        label = goal.label or "move_to"
        with self.node.lock:
            self._accepted = None
            try:
                if not goal.poses:
                    raise GoalRejected("no pose: valid: one or more poses")
                poses = [pose_of(p, self.node.frame_id) for p in goal.poses]
                req = GoalRequest(poses, list(goal.durations), list(goal.holds), goal.strategy, list(goal.zeta),
                                  bool(goal.allow_singular), label, stamp_ns(goal.poses[0].header.stamp))
            except GoalRejected as exc:
                self._rejected(label, exc)
                return GoalResponse.REJECT
            try:
                self._accepted = self._submit(req)
            except GoalRejected:
                return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle: Any) -> None:
        with self.node.lock:
            goal, self._accepted = self._accepted, None
            if goal is not None:
                goal.handle = handle
                self._goals[bytes(handle.goal_id.uuid)] = goal
        handle.execute()
        if goal is None or goal.outcome is not None:  # over already (or unknown): its result now
            self.action.finish(handle)

    def _on_cancel(self, handle: Any) -> CancelResponse:
        node = self.node
        with node.lock:
            goal = self._goals.get(bytes(handle.goal_id.uuid))
            if goal is None or goal.outcome is not None:
                return CancelResponse.REJECT
            node.core.cancel(goal, node.stream.k_next(node.last_clock))
            node.refill(node.last_clock or 0, now=True)
        return CancelResponse.ACCEPT

    def _execute(self, handle: Any) -> MoveTo.Result:
        """Runs once the goal is over (DeferredResultActionServer.finish): its final state and result."""
        with self.node.lock:
            goal = self._goals.pop(bytes(handle.goal_id.uuid), None)
        r = MoveTo.Result()
        oc = None if goal is None else goal.outcome
        if oc is None:
            r.code, r.message = SHUTDOWN, "no such goal"
            handle.abort()
            return r
        r.code, r.success, r.message = oc.code, oc.success, oc.message
        if oc.final_pose is not None:
            r.final_pose = [float(v) for v in oc.final_pose]
            r.position_error, r.orientation_error = oc.position_error, oc.orientation_error
        r.min_type2_margin = oc.min_margin
        set_stamp(r.start_time, oc.start_ns)
        r.duration = oc.duration
        if oc.success:
            handle.succeed()
        elif oc.code == CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return r

    def progress(self, goal: Goal, pr: Progress) -> None:
        """A goal's feedback: on pkm/goal_progress, and to its action client."""
        if goal.handle is not None or self.node.listened(self.pub_progress):
            msg = progress_message(pr, self.node.frame_id)
            self.pub_progress.publish(msg)
            if goal.handle is not None:
                goal.handle.publish_feedback(MoveTo.Feedback(progress=msg))

    def done(self, goal: Goal) -> None:
        """A goal is over: its action result goes out."""
        if goal.handle is not None:
            self.action.finish(goal.handle)

    def measure_if_active(self) -> None:
        """Read joint_states once a goal is followed."""
        if self.node.core.active and self._joints is None:
            self.measure()

    def measure(self) -> None:
        """Read joint_states from now on (goal.measure_from_start, or the first goal)."""
        self._joints = self.node.hot_subscription(JointState, TOPICS["joint_states"], self._on_joints,
                                                  control_qos(50), raw=True)

    def _on_joints(self, data: bytes) -> None:
        """joint_states: the measured state, the goal's checks at its stamp."""
        node = self.node
        decoded = node.decoded_joint_state(data)
        if decoded is None:
            return
        s, names, pos, _, _ = decoded
        if tuple(names) != JOINT_NAMES or pos.shape[0] != 9:
            node.get_logger().warning(f"ignored a joint_states message: names {list(names)}", throttle_duration_sec=2.0)
            return
        with node.lock:
            t0 = time.thread_time()
            node.core.measure(s, pos)
            node.core.tick(s)
            node.core_time += time.thread_time() - t0
            if node.core.events:
                node.handle_events()

    def ask_mode(self) -> None:
        """Ask the simulator's mode once its service is there (at a clock; no polling timer)."""
        if not self._mode_asked and self._mode_client.service_is_ready():
            self._mode_asked = True
            self._mode_client.call_async(GetSimulationState.Request()).add_done_callback(self._on_mode)

    def _on_mode(self, future: Any) -> None:
        """In lockstep a plan computed at run time is waited for, in realtime the platform rests until it is ready."""
        r = future.result()
        if r is not None:
            with self.node.lock:
                self.node.core.wait_for_plans = r.mode != "realtime"
