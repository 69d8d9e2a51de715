"""The planner node: a thin rclpy adapter over :class:`pkm_planner.Planner`.

    ros2 run redundant_pkm planner --ros-args --params-file config/planner.yaml
    pkm-planner --ros-args -p strategy:=fixed                 # in the venv

On ``/clock`` (the simulator's sim time t_k) it publishes the setpoints of the control
grid t = k * control_period up to ``lookahead_steps`` periods ahead of t_k (the plan is
open loop in time, so publishing ahead changes nothing but lets the controller find
the setpoint of t_k waiting when the state of t_k arrives):

* ``pkm/setpoints``: pkm_msgs/ActuatorSetpoints (actuator order, position, velocity,
  acceleration, and the planned q, qd, qdd for the feed-forward), stamped with the time
  it is for;
* ``pkm/planned_pose``: geometry_msgs/PoseStamped of the planned end-effector pose.

The stamp rules are :class:`pkm_sim.lockstep.StampSequence`'s: a repeated clock (the
simulator re-publishes after an effort timeout) re-sends the setpoints from t_k on, so a
restarted controller finds them; a clock that goes back (a reset) restarts the plan.  An
unreachable planned pose is reported on the log and ``/diagnostics`` and the last valid
setpoint is held (status ``STATUS_HOLDING``).

Goals (docs/ros.md, "Commanding the robot"; the rules are :mod:`pkm_planner.goals`'):
``goal_pose`` (geometry_msgs/PoseStamped, as RViz's and Foxglove's goal tools publish it) and
the action ``pkm/move_to`` (pkm_msgs/MoveTo: feedback, result, cancel) start a move from where
the platform is planned to be; ``pkm/goal_progress`` (pkm_msgs/GoalProgress) reports it.  From
the first goal on the node also reads ``joint_states`` (the measured pose and margin of the
feedback and of the success check); ``pkm/start_state`` tells it where a reset restarted.

Parameters: the core's (``robot``, ``branches``, ``path.*``, ``strategy``,
``<strategy>.*``, see ``config/planner.yaml``), the goals' (``goal.*``) and the node's
(``control_period``, ``lookahead_steps``, ``frame_id``, ``qos_depth``).  The core's parameters
may be changed while running (but ``robot`` and ``optimized.cache_dir``: they name files,
docs/security.md): a change is validated at once (a plan that leaves the workspace is rejected
with the reason) and takes effect at the next reset of the simulation; ``goal.*`` from the next goal.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any, Sequence

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterType
from rclpy.action import CancelResponse, GoalResponse
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from pkm_msgs.action import MoveTo
from pkm_msgs.msg import ActuatorSetpoints, GoalProgress
from pkm_msgs.srv import GetSimulationState

from pkm_ros import cdr
from pkm_ros.deferred_replies import DeferredResultActionServer
from pkm_ros.diagnostics import diagnostic_array, log_at
from pkm_ros.interfaces import ACTIONS, SERVICES, TOPICS, control_qos, latched_qos, status_qos
from pkm_ros.node_main import run_node_main
from pkm_ros.param_spec import ParamSpec
from pkm_ros.parameters import declare_parameters
from pkm_ros.stamps import set_stamp
from pkm_ros.wait_set_node import WaitSetNode
from pkm_sim.lockstep import Arrival, StampSequence
from pkm_sim.params import flatten_params
from pkm_sim.sim_time import period_ns
from pkm_sim.errors import ConfigError, SingularConfigurationError, UnreachablePoseError
from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES, load_robot

from . import goals as G
from .moves import MoveLimits
from .redundancy import GradientFlow, strategy_names
from .setpoints import Planner, strategy_parameters, unreachable_reason
from .trajectory import paper_path

__all__ = ["PlannerNode", "planner_parameters", "main"]

_DA = ParameterType.PARAMETER_DOUBLE_ARRAY
_IA = ParameterType.PARAMETER_INTEGER_ARRAY

_GRADIENT_DOC = {
    "measure": "type-II margin in phi: det = |det A|/(l3^3 h), log_det = its log (a barrier), sigma = sigma_min of "
               "normalised A (unit-free)",
    "margin_target": "unit-free; > 0: the margin term acts only while the margin is below it (not with log_det)",
    "weight_type2": "unit-free weight of the margin term of phi",
    "weight_leg_reach": "unit-free weight of the reach penalty (legs near stretched/folded)",
    "leg_reach_threshold": "unit-free leg reach measure |sin(beta_i - theta_i)| below which the reach factor and penalty act",
    "gain": "m^2/s^2, k_phi in zeta'' = k_phi grad phi + Gamma (eq. 22)",
    "damping": "1/s, Gamma damping -c zeta'",
    "stroke_margin": "m, width of the end-of-stroke zone at each end",
    "stroke_stiffness": "1/s^2, spring in the end-of-stroke zone",
    "stroke_damping": "1/s, damper in the end-of-stroke zone",
    "max_acceleration": "m/s^2, bound on |zeta''| (0 = none)",
    "step": "s, fixed integration step of eq. 22",
    "gradient": "analytic or central_difference",
    "fd_step": "m, central-difference step",
    "initial_zeta": "m, slider start positions (the simulator should start there)",
    "settle_time": "s, > 0: first run the flow at the frozen start pose and start where it settles",
    "preview_time": "s, phi also looks at the planned pose this far ahead",
}


def _yaml_defaults() -> dict[str, Any]:
    """config/planner.yaml flattened (the node's defaults), or {} where it is not installed."""
    try:
        from pkm_sim.robot import robots_dir

        from .setpoints import load_planner_params

        f = robots_dir().parent / "planner.yaml"
        return load_planner_params(f) if f.exists() else {}
    except Exception:  # noqa: BLE001 - fall back to the core's defaults
        return {}


def _like(default: Any, value: Any) -> Any:
    """``value`` with the element type of ``default`` (a YAML 0 for a float parameter is 0.0)."""
    if isinstance(default, bool) or value is None:
        return value
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, (list, tuple)) and isinstance(value, (list, tuple)) and default:
        return [_like(default[0], v) for v in value]
    return value


def planner_parameters() -> tuple[ParamSpec, ...]:
    """Parameters of the planner node; defaults from config/planner.yaml where it has them."""
    specs = _planner_specs()
    y = _yaml_defaults()
    return tuple(dataclasses.replace(s, default=_like(s.default, y[s.name])) if s.name in y and y[s.name] is not None
                 and not (isinstance(y[s.name], list) and not y[s.name]) else s for s in specs)


def _planner_specs() -> tuple[ParamSpec, ...]:
    pp = paper_path().to_params()
    specs = [
        ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
                  names_file=True),
        ParamSpec("branches", [1, 1, 1], "IK working mode per chain (+1/-1); [] = the robot's default", lo=-1, hi=1,
                  ptype=_IA, dynamic=True),
        ParamSpec("path.poses", pp["poses"], "flat [x0 y0 alpha0 x1 y1 alpha1 ...] (m, m, rad): the poses of the "
                  "pick-and-place path", ptype=_DA, dynamic=True),
        ParamSpec("path.durations", pp["durations"], "s, one per move (rest-to-rest quintic, straight line in "
                  "(x, y, alpha))", ptype=_DA, dynamic=True),
        ParamSpec("path.holds", pp["holds"], "s, rest at each pose before the next move (the last: final hold)",
                  ptype=_DA, dynamic=True),
        ParamSpec("path.start_time", pp["start_time"], "s of sim time at which the path starts", lo=0.0, hi=1e9,
                  dynamic=True),
        ParamSpec("strategy", "gradient", "redundancy strategy for zeta(t)", choices=tuple(strategy_names()),
                  dynamic=True),
        ParamSpec("fixed.zeta", [0.100, -0.050, 0.020], "m, slider positions held by strategy 'fixed' "
                  "(locked chains ignored)", length=3, dynamic=True),
        ParamSpec("control_period", 0.0002, "s, the simulator's control period: setpoints are published on the "
                  "grid k * control_period; a whole number of ns", lo=1e-6, hi=0.1),
        ParamSpec("lookahead_steps", 20, "setpoints published ahead of the clock, in control periods", lo=0,
                  hi=10000),
        ParamSpec("frame_id", "world", "frame of the planned pose"),
        ParamSpec("qos_depth", 200, "keep-last depth of the published topics (>= lookahead_steps)", lo=1, hi=100000),
    ]
    lim, gs = MoveLimits(), G.GoalSettings()
    specs += [ParamSpec(f"goal.{name}", float(v), doc, lo=lo, hi=1e6, dynamic=True) for name, v, doc, lo in (
        ("linear_speed", lim.linear_speed, "m/s, peak |(x', y')| of a move planned for a goal", 1e-6),
        ("linear_acceleration", lim.linear_acceleration, "m/s^2, peak |(x'', y'')| of a goal's move", 1e-6),
        ("angular_speed", lim.angular_speed, "rad/s, peak |alpha'| of a goal's move", 1e-6),
        ("angular_acceleration", lim.angular_acceleration, "rad/s^2, peak |alpha''| of a goal's move", 1e-6),
        ("stop_time", lim.stop_time, "s, the longest a cancel takes to bring the platform to rest", 1e-3),
        ("feedback_rate", gs.feedback_rate, "Hz of sim time, goal feedback (pkm/move_to, pkm/goal_progress)", 1e-3),
        ("position_tolerance", gs.position_tolerance, "m, |(x, y)| error below which a goal has succeeded", 1e-9),
        ("orientation_tolerance", gs.orientation_tolerance, "rad, |alpha| error below which a goal has succeeded",
         1e-9),
        ("settle_time", gs.settle_time, "s of sim time after the planned end within which the pose must settle",
         1e-6),
        ("max_delay", gs.max_delay, "s, a goal stamped further ahead of the sim time starts at once (a wall-clock "
         "stamp)", 1e-3))]
    specs.append(ParamSpec("goal.measure_from_start", False, "read joint_states (the measured pose and margin of a "
                           "goal's feedback and result) from the start; false: from the first goal on (one reader less "
                           "per period until then; the first goal's feedback may miss the states before the reader is "
                           "matched)"))
    for k, v in GradientFlow.DEFAULTS.items():
        if isinstance(v, tuple):
            v = [float(x) for x in v]
        specs.append(ParamSpec(f"gradient.{k}", v, _GRADIENT_DOC.get(k, "see pkm_planner.redundancy.GradientFlow"),
                               choices=(("det", "log_det", "sigma") if k == "measure" else
                                        ("analytic", "central_difference") if k == "gradient" else None),
                               length=3 if k == "initial_zeta" else None, dynamic=True))
    try:
        from .optimized import OptimizerOptions

        for f in dataclasses.fields(OptimizerOptions):
            doc = "see pkm_planner.optimized.OptimizerOptions (SI units)"
            default = [float(x) for x in f.default] if isinstance(f.default, tuple) else f.default
            specs.append(ParamSpec(f"optimized.{f.name}", default, doc, dynamic=True))
        specs.append(ParamSpec("optimized.start_zeta", None, "m, (3,) start of the optimised profile; unset/[]: "
                               "optimised too", ptype=_DA, dynamic=True))
        specs.append(ParamSpec("optimized.cache_dir", "default", "profile cache: 'default', '' (none) or a folder",
                               names_file=True))
    except ImportError:  # the optional strategy module is absent
        pass
    return tuple(specs)


_NODE_ONLY = ("control_period", "lookahead_steps", "frame_id", "qos_depth")


def _core_params(p: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in p.items() if k not in _NODE_ONLY and not k.startswith("goal.")}
    if out.get("branches") is not None and len(out["branches"]) == 0:
        out["branches"] = None
    return out


def _goal_settings(p: dict[str, Any]) -> G.GoalSettings:
    lim = MoveLimits(*(p[f"goal.{k}"] for k in ("linear_speed", "linear_acceleration", "angular_speed",
                                                "angular_acceleration", "stop_time")))
    return G.GoalSettings(lim, *(p[f"goal.{k}"] for k in ("feedback_rate", "position_tolerance",
                                                          "orientation_tolerance", "settle_time", "max_delay")))


def _strategy_params(p: dict[str, Any]) -> dict[str, dict[str, Any]]:
    flat = flatten_params(_core_params(p))
    return {name: strategy_parameters(flat, name) for name in strategy_names()}


def _pose_of(msg: PoseStamped, frame: str) -> Any:
    """[x, y, alpha] of a PoseStamped in ``frame`` (GoalRejected says why not)."""
    q, x = msg.pose.orientation, msg.pose.position
    return G.planar_pose(msg.header.frame_id, frame, (x.x, x.y, x.z), (q.x, q.y, q.z, q.w))


def _progress_message(pr: G.Progress, frame: str) -> GoalProgress:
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


class PlannerNode(WaitSetNode):
    """The planner node (see the module docstring)."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "planner", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        specs = planner_parameters()
        p = declare_parameters(self, specs)
        self.p = p
        self.dt_ns = period_ns("control_period", p["control_period"])
        self.core = G.GoalPlanner(lambda: Planner.from_params(_core_params(self.p)), self.dt_ns, _goal_settings(p),
                                  _strategy_params(p), p["strategy"])
        depth = max(p["qos_depth"], p["lookahead_steps"] + 10)
        self.pub_sp = self.create_publisher(ActuatorSetpoints, TOPICS["setpoints"], control_qos(depth))
        self.pub_pose = self.optional_publisher(PoseStamped, TOPICS["planned_pose"], control_qos(depth))
        self.pub_progress = self.optional_publisher(GoalProgress, TOPICS["goal_progress"], status_qos())
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.hot_subscription(Clock, TOPICS["clock"], self._on_clock, control_qos(50), raw=True)
        self.watch_parameters(specs)
        self._pending: Planner | None = None
        #: the last clock (ns) and the serialized setpoint and planned pose sent for each stamp
        self._stamps: StampSequence[tuple[bytes, bytes]] = StampSequence()
        self._next_k: int | None = None
        self._holding = False
        self._no_plan_reported = False
        self.published = 0
        self._goals: dict[bytes, G.Goal] = {}  # action goals by goal id
        self._accepted: G.Goal | None = None  # accepted by goal_callback, bound to its handle next
        self._joints: Any = None  # the joint_states subscription (from the first goal on)
        self._start_q9: list[float] | None = None  # pkm/start_state: the joints the run (re)started with
        self._start_count = 0  # start states received, and used by a reset
        self._start_used = 0
        self._awaiting: tuple[int, Planner | None, int] | None = None  # a reset waiting for its start state
        self._awaiting_clock = 0  # ns, the clock of the last reset
        self.create_subscription(PoseStamped, TOPICS["goal_pose"], self._on_goal_pose, 10)
        self.create_subscription(JointState, TOPICS["start_state"], self._on_start_state, latched_qos())
        self.action = DeferredResultActionServer(
            self, MoveTo, ACTIONS["move_to"], self._execute, goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel)
        # lockstep or realtime: whether publishing waits for a plan computed at run time (pkm_planner.goals);
        # asked once, at a clock (no polling timer)
        self._mode_client = self.create_client(GetSimulationState, SERVICES["get_simulation_state"])
        self._mode_asked = False
        self._initial_start = False  # the first start state that comes is the initial run's (not a reset's)
        if p["goal.measure_from_start"]:
            self._measure()
        why = unreachable_reason(self.planner)
        if why:
            self._diag(2, f"the configured path leaves the workspace: {why}; the last valid setpoint will be held")
        self.get_logger().info(
            f"{self.planner.robot.name}: strategy {self.planner.strategy_name}, path {self.planner.path.poses.tolist()} "
            f"(ends {self.planner.path.end_time:g} s), setpoints every {self.dt_ns * 1e-9:g} s, "
            f"{p['lookahead_steps']} ahead")

    @property
    def planner(self) -> Planner:
        """The plan being followed (the core's)."""
        return self.core.planner

    # ------------------------------------------------------------------ clock
    def _on_clock(self, data: bytes) -> None:
        try:
            c = cdr.decode_clock_ns(data)
        except cdr.CdrError as exc:
            self.get_logger().warning(f"ignored a /clock message: {exc}", throttle_duration_sec=2.0)
            return
        with self._lock:
            arrival = self._stamps.arrive(c)
            if self._awaiting is not None and arrival is not Arrival.BACK and time.monotonic_ns() >= self._awaiting[2]:
                self._reset_now()  # no start state came: the latest one (or none) it is
                self._refill(self._awaiting_clock)
            if arrival is Arrival.REPEAT:  # the state re-published: re-send from c on, for a restarted controller
                for sp, pose in self._stamps.resend(c):
                    self.pub_sp.publish(sp)
                    if pose:
                        self.pub_pose.publish(pose)
                return
            if self._stamps.last is None:  # the first clock (of the run): who listens now, not at the last event
                self.refresh_listeners()
                if arrival is Arrival.NEW and not self._start_used:  # the initial run: its start state is no reset's
                    self._start_used = self._start_count
                    self._initial_start = not self._start_count
            if not self._mode_asked and self._mode_client.service_is_ready():
                self._mode_asked = True
                self._mode_client.call_async(GetSimulationState.Request()).add_done_callback(self._on_mode)
            if arrival is Arrival.BACK:
                self._restart(c)
            self._stamps.mark(c)
            self._refill(c)
            self._events()

    def _refill(self, c: int, now: bool = False) -> None:
        """Publish the grid points up to ``lookahead_steps`` ahead of the clock ``c`` (ns): in chunks,
        when half the look-ahead is used up (the controller then wakes once for several setpoints
        instead of once per period), whole grid chunks of the batched planner (GridSetpoints), as the
        ROS-free loop computes them; ``now``: at least the chunk of the next point (a new plan)."""
        if self._awaiting is not None:
            return
        k_now = -(-c // self.dt_ns)  # first grid point at or after the clock
        if self._next_k is None or self._next_k < k_now:
            self._next_k = k_now
        ahead = self.p["lookahead_steps"]
        if self._next_k > k_now + ahead // 2 and not now:
            return
        last = self.core.grid.chunk_end(max(k_now + ahead, self._next_k if now else 0))
        while self._next_k <= last:
            if not self.core.may_publish(self._next_k) or not self._publish(self._next_k):
                break
            self._next_k += 1
        if self._stamps.sent_count() > 4 * (self.p["lookahead_steps"] + 1) + 16:
            self._stamps.forget_before(c)  # the grid points before the clock (k < k_now)

    def _restart(self, c: int) -> None:
        """Time went back (what was sent is forgotten already): the new plan, if any, from the start,
        once the simulator's start state of this run is in (at most 0.5 s of wall time later)."""
        self._next_k = None
        self._holding = False
        self._awaiting = (c, self._pending, time.monotonic_ns() + 500_000_000)
        self._pending = None
        if self._start_count > self._start_used or not self._start_count:  # in already, or never sent
            self._reset_now()

    def _reset_now(self) -> None:
        assert self._awaiting is not None
        c, pending, _ = self._awaiting
        self._awaiting = None
        self._awaiting_clock = c
        self._start_used = self._start_count
        self.core.reset(self._start_q9, pending)
        if pending is not None:
            self.get_logger().info(f"new plan in effect: strategy {self.planner.strategy_name}, path "
                                   f"{self.planner.path.poses.tolist()}")
        self._diag(0, f"time jumped back to {c * 1e-9:.6f} s (simulation reset): plan restarted", c)
        self._events()

    def _on_start_state(self, msg: JointState) -> None:
        """pkm/start_state: the joints at t = 0 of the run; a reset waiting for it goes on."""
        names = list(msg.name)
        if not all(n in names for n in JOINT_NAMES) or len(msg.position) != len(names):
            self.get_logger().warning(f"ignored a {TOPICS['start_state']} message: names {names}")
            return
        with self._lock:
            self._start_q9 = [float(msg.position[names.index(n)]) for n in JOINT_NAMES]
            self._start_count += 1
            if self._initial_start:  # it came after the first clock: the initial run's
                self._initial_start = False
                self._start_used = self._start_count
            elif self._awaiting is not None:
                c = self._awaiting[0]
                self._reset_now()
                self._refill(c)

    def hot_deadline_ns(self) -> int | None:
        return None if self._awaiting is None else self._awaiting[2]

    def on_hot_deadline(self) -> None:
        with self._lock:
            if self._awaiting is not None and time.monotonic_ns() >= self._awaiting[2]:
                c = self._awaiting[0]
                self._reset_now()
                self._refill(c)

    def _publish(self, k: int) -> bool:
        ns = k * self.dt_ns
        t = ns * 1e-9
        t0 = time.thread_time()
        try:
            sp = self.core.setpoint(k)
            self.core_time += time.thread_time() - t0
        except (UnreachablePoseError, SingularConfigurationError, ValueError, ArithmeticError) as exc:
            if not self._no_plan_reported:
                self._no_plan_reported = True
                self._diag(2, f"no valid setpoint at t = {t:.6f} s and none to hold: {exc}", ns)
            return False
        if not sp.valid and not self._holding:
            self._holding = True
            self._diag(1, f"planned pose unreachable: holding the last valid setpoint ({sp.error})", ns)
        elif sp.valid and self._holding:
            self._holding = False
            self._diag(0, f"planned pose reachable again at t = {t:.6f} s", ns)
        m = cdr.encode_actuator_setpoints(
            ns, ActuatorSetpoints.STATUS_OK if sp.valid else ActuatorSetpoints.STATUS_HOLDING, ACTUATOR_NAMES,
            sp.position, sp.velocity, sp.acceleration, sp.q, sp.qd, sp.qdd)
        self.pub_sp.publish(m)
        pm = b""
        if self.listened(self.pub_pose):
            x, y, a = sp.pose
            pm = cdr.encode_pose_stamped(ns, self.p["frame_id"], float(x), float(y), float(a))
            self.pub_pose.publish(pm)
        self._stamps.sent(ns, (m, pm))
        self.published += 1
        return True

    def _diag(self, level: int, message: str, s: int | None = None, goal: str | None = None) -> None:
        log_at(self.get_logger(), level, message)
        values = {"strategy": self.planner.strategy_name}
        if goal is not None:
            values["goal"] = goal
        self.pub_diag.publish(diagnostic_array(self, level, message, values, s))

    # ------------------------------------------------------------------ goals
    def _k_next(self) -> int:
        """The first grid point not published yet."""
        if self._next_k is not None:
            return self._next_k
        c = self._stamps.last
        return 0 if c is None else -(-c // self.dt_ns)

    def _submit(self, req: G.GoalRequest) -> G.Goal:
        """Under the lock: the core's checks and the new plan, published at once from the next grid point."""
        try:
            g = self.core.submit(req, self._k_next(), self._stamps.last)
        except G.GoalRejected as exc:
            why = exc
        except Exception as exc:  # noqa: BLE001 - a bad goal never stops the node: it is refused, with what went wrong
            why = G.GoalRejected(f"{type(exc).__name__}: {exc}")
        else:
            why = None
        if why is not None:
            self._events()
            self._diag(1, f"goal {req.label!r} rejected: {why}", self._stamps.last, req.label)
            raise why
        job = self.core.take_work()
        if job is not None:
            threading.Thread(target=self._work, args=(job,), name="planner-goal-work", daemon=True).start()
        self._refill(self._stamps.last or 0, now=True)
        self._events()
        return g

    def _work(self, job: Any) -> None:
        """A goal's slow job (an optimised profile), outside the lock; then publishing goes on."""
        job()
        with self._lock:
            self.core.work_done()
            self._refill(self._stamps.last or 0, now=True)
            self._events()

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        label = TOPICS["goal_pose"]
        with self._lock:
            try:
                pose = _pose_of(msg, self.p["frame_id"])
            except G.GoalRejected as exc:
                self._diag(1, f"goal {label!r} rejected: {exc}", self._stamps.last, label)
                return
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            try:
                self._submit(G.GoalRequest([pose], label=label, stamp_ns=stamp))
            except G.GoalRejected:  # (said by _submit)
                pass

    def _on_goal(self, goal: MoveTo.Goal) -> GoalResponse:
        label = goal.label or "move_to"
        with self._lock:
            self._accepted = None
            try:
                if not goal.poses:
                    raise G.GoalRejected("no pose: valid: one or more poses")
                poses = [_pose_of(p, self.p["frame_id"]) for p in goal.poses]
                st = goal.poses[0].header.stamp
                req = G.GoalRequest(poses, list(goal.durations), list(goal.holds), goal.strategy, list(goal.zeta),
                                    bool(goal.allow_singular), label, st.sec * 1_000_000_000 + st.nanosec)
            except G.GoalRejected as exc:
                self._diag(1, f"goal {label!r} rejected: {exc}", self._stamps.last, label)
                return GoalResponse.REJECT
            try:
                self._accepted = self._submit(req)
            except G.GoalRejected:
                return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle: Any) -> None:
        with self._lock:
            g, self._accepted = self._accepted, None
            if g is not None:
                g.handle = handle
                self._goals[bytes(handle.goal_id.uuid)] = g
        handle.execute()
        if g is None or g.outcome is not None:  # over already (or unknown): its result now
            self.action.finish(handle)

    def _on_cancel(self, handle: Any) -> CancelResponse:
        with self._lock:
            g = self._goals.get(bytes(handle.goal_id.uuid))
            if g is None or g.outcome is not None:
                return CancelResponse.REJECT
            self.core.cancel(g, self._k_next())
            self._refill(self._stamps.last or 0, now=True)
            self._events()
        return CancelResponse.ACCEPT

    def _execute(self, handle: Any) -> MoveTo.Result:
        """Runs once the goal is over (DeferredResultActionServer.finish): its final state and result."""
        with self._lock:
            g = self._goals.pop(bytes(handle.goal_id.uuid), None)
        r = MoveTo.Result()
        oc = None if g is None else g.outcome
        if oc is None:
            r.code, r.message = G.SHUTDOWN, "no such goal"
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
        elif oc.code == G.CANCELED and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return r

    def _events(self) -> None:
        """Under the lock: what the core has to say (feedback, ends, diagnostics); the measurements
        start with the first goal."""
        ev, self.core.events = self.core.events, []
        for item in ev:
            if item[0] == "progress":
                _, g, pr = item
                if g.handle is not None or self.listened(self.pub_progress):
                    msg = _progress_message(pr, self.p["frame_id"])
                    self.pub_progress.publish(msg)
                    if g.handle is not None:
                        g.handle.publish_feedback(MoveTo.Feedback(progress=msg))
            elif item[0] == "done":
                g = item[1]
                if g.handle is not None:
                    self.action.finish(g.handle)
            else:
                _, level, message, stamp, label = item
                self._diag(level, message, stamp, label)
        if self.core.active and self._joints is None:
            self._measure()

    def _measure(self) -> None:
        """Read joint_states from now on (the measured state of goals: goal.measure_from_start, or the first goal)."""
        self._joints = self.hot_subscription(JointState, TOPICS["joint_states"], self._on_joints, control_qos(50),
                                             raw=True)

    def _on_joints(self, data: bytes) -> None:
        """joint_states (from the first goal on): the measured state, the goal's checks at its stamp."""
        decoded = self.decoded_joint_state(data)
        if decoded is None:
            return
        s, names, pos, _, _ = decoded
        if tuple(names) != JOINT_NAMES or pos.shape[0] != 9:
            self.get_logger().warning(f"ignored a joint_states message: names {list(names)}", throttle_duration_sec=2.0)
            return
        with self._lock:
            t0 = time.thread_time()
            self.core.measure(s, pos)
            self.core.tick(s)
            self.core_time += time.thread_time() - t0
            if self.core.events:
                self._events()

    def _on_mode(self, future: Any) -> None:
        """The simulator's mode: in lockstep a plan computed at run time is waited for, in realtime the
        platform rests until it is ready (pkm_planner.goals)."""
        r = future.result()
        if r is not None:
            with self._lock:
                self.core.wait_for_plans = r.mode != "realtime"

    def close(self) -> None:
        """Shutting down: the goals end (SHUTDOWN) and their results go out."""
        with self._lock:
            self.core.shutdown()
            self._events()

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (WaitSetNode.watch_parameters): a new plan, validated now, in effect at the next reset."""
        new = dict(self.p)
        new.update(changes)
        try:
            load_robot(new["robot"])
            cand = Planner.from_params(_core_params(new))
        except (ConfigError, ValueError, UnreachablePoseError, SingularConfigurationError) as exc:
            alone = {k for k in changes if k.startswith("path.")}
            hint = ("; path.poses, path.durations and path.holds change together: set them in one request "
                    "(pkm param set planner path.poses [...] path.durations [...] path.holds [...], or the "
                    "set_parameters_atomically service)") if alone and len(alone) < 3 and "entries" in str(exc) else ""
            return f"rejected: {exc}{hint}"
        why = unreachable_reason(cand)
        if why:
            return f"rejected: {why}"
        try:
            cand.setpoint(cand.path.start_time)
            settings = _goal_settings(new).validate()
        except (UnreachablePoseError, SingularConfigurationError, ValueError) as exc:
            return f"rejected: the plan has no valid start: {exc}"
        with self._lock:
            self.p.update(changes)
            self._pending = cand
            self.core.settings = settings
            self.core.strategy_params = _strategy_params(self.p)
            self.core.default_strategy = self.p["strategy"]
        self.get_logger().info(f"plan parameters changed {sorted(changes)}: in effect at the next reset (for goals: "
                               "from the next one)")
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-planner``, ``ros2 run redundant_pkm planner``)."""
    return run_node_main(lambda fast_path: PlannerNode(fast_path=fast_path), args, name="planner")


if __name__ == "__main__":
    raise SystemExit(main())
