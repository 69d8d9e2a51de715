"""The simulator node: a thin rclpy adapter over :class:`pkm_sim.Simulator`.

    ros2 run redundant_pkm simulator --ros-args --params-file config/simulator.yaml
    pkm-simulator --ros-args -p mode:=realtime          # in the venv

Publishes (names in :mod:`pkm_ros.common`): ``/clock`` and ``joint_states`` (the 9
chain joints in q order, :data:`pkm_sim.JOINT_NAMES`; effort = applied actuator effort,
N m / N, the reaction force of a locked slider, 0 on the passive beta joints) every
control period; ``pkm/end_effector_pose`` and ``pkm/kinematic_state`` every
``state_decimation`` periods; ``pkm/disturbance`` when the applied wrench changes;
``pkm/markers`` at ``marker_rate`` (Hz of sim time); ``/diagnostics`` on status changes;
``/tf`` every ``tf_decimation`` periods (the frames of :mod:`pkm_sim.frames` in ``frame_id``,
stamped with sim time) and ``/tf_static`` once (the rails, transient local).
Subscribes to ``pkm/actuator_efforts`` (sensor_msgs/JointState, the 6 actuators by
name, effort in N m / N).  Serves disturbance injection/clearing and simulation control.

Modes:

* ``lockstep`` (default): after publishing the state stamped t_k the node waits for the
  efforts stamped t_k, then steps to t_k+1.  Nothing depends on wall time, so a scenario
  run twice gives identical joint states.  If no answer comes within ``effort_timeout``
  (wall s) it warns, re-publishes the state (so a restarted controller picks up) and
  keeps waiting (``lockstep_timeout_action: wait``) or steps once with the last efforts
  (``hold``).
* ``realtime``: steps every control period of wall time (divided by ``realtime_factor``)
  with the latest efforts while they answer a state at most ``effort_max_age`` periods
  old (default :data:`MAX_EFFORT_AGE_PERIODS`), zero efforts once they are older (held or
  late efforts are a loop delay the gains cannot stabilise); answers older than the applied ones are ignored.  When none
  arrived for ``effort_timeout`` s it says so (applying zero efforts), and says so again
  when they come back.

The disturbance wrench held over the period [t_k, t_k+1) is the one scheduled at t_k
(compared in integer nanoseconds): the schedule of :mod:`pkm_sim.disturbance`, which the
ROS-free runs of the experiment use too.  The model logic lives in the cores: the schedule,
:class:`pkm_sim.kinematics.ScalarChains` (singular values, type-I indicator), :mod:`pkm_sim.frames`,
the run control (play, pause, step N, ``end_time``, ``effort_timeout``) in :mod:`pkm_sim.run_control`;
the markers in :mod:`pkm_ros.markers`, the realtime period clock in :mod:`pkm_ros.timing`.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Sequence

import numpy as np

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from pkm_msgs.msg import KinematicState
from pkm_msgs.srv import (ClearDisturbance, GetSimulationState, InjectDisturbance, ResetSimulation,
                          SetSimulationState, StepSimulation)

from pkm_ros import cdr
from pkm_ros import lockstep
from pkm_ros.common import (REALTIME_PRIORITY, SERVICES, TOPICS, DeferredReplies, HotNode, ParamSpec, control_qos,
                            declare_parameters, diagnostic_array, log_at, run_node_main, set_stamp,
                            status_qos, steady_clock, tf_qos, tf_static_qos)
from pkm_ros.markers import mechanism_markers
from pkm_ros.timing import PeriodClock

from . import frames
from . import kinematics as kin
from .disturbance import DisturbanceSchedule, startup_disturbance, startup_disturbance_error
from .efforts import EffortInput
from .errors import ConvergenceError
from .integrators import INTEGRATORS
from .robot import BETA_IDX, JOINT_NAMES, PAPER_START, POSE_IDX, THETA_IDX, ZETA_IDX, load_robot
from .run_control import EffortWatch, RunControl, StartGate, reset_checked
from .service_limits import check_disturbance, check_disturbance_id
from .sim_state import SimState
from .sim_time import period_ns, seconds_to_ns
from .simulator import Simulator

__all__ = ["SimulatorNode", "SIMULATOR_PARAMETERS", "main"]

#: Realtime: default ``effort_max_age``, the control periods by which the state that efforts answer
#: may lag the simulation (later answers are ignored, older held efforts zeroed; ``_fresh_enough``).
MAX_EFFORT_AGE_PERIODS = 3
#: Default ``tf_decimation``: /tf every 5 control periods (1 kHz of sim time at the 0.2 ms period).
TF_DECIMATION = 5
#: s (wall) between two warnings about clamped efforts (rclpy's throttle_duration_sec)
CLAMP_WARNING_PERIOD = 1.0
_ZERO_EFFORT = np.zeros(6)  # N m, N: applied instead of stale efforts (never written)

#: Parameters of the simulator node (defaults = config/simulator.yaml).
SIMULATOR_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
              names_file=True),
    ParamSpec("integrator", INTEGRATORS[0], "integrator of the DAE (pkm_sim.INTEGRATORS)", choices=tuple(INTEGRATORS)),
    ParamSpec("substeps", 1, "integrator steps per control period (1)", lo=1, hi=10000),
    ParamSpec("backend", "fast", "fast: the compiled kernels of pkm_sim.fast; numpy: the readable reference "
              "(pkm_sim.Simulator backend)", choices=("fast", "numpy")),
    ParamSpec("control_period", 0.0002, "s, control period = one simulator step (default 0.2 ms: the Table 3 "
              "gains are unstable sampled at 1 kHz); a whole number of ns", lo=1e-6, hi=0.1),
    ParamSpec("mode", "lockstep", "lockstep: step when the efforts answering the current state arrive "
              "(deterministic); realtime: step on a wall-clock schedule", choices=("lockstep", "realtime")),
    ParamSpec("realtime_factor", 1.0, "realtime mode: sim seconds per wall second (1 = real time)", lo=1e-3, hi=100.0),
    REALTIME_PRIORITY,
    ParamSpec("initial_pose", list(PAPER_START), "[x m, y m, alpha rad]: start pose (at rest); "
              "default the paper path's start", length=3),
    ParamSpec("initial_zeta", [0.0, 0.0, 0.0], "m, start slider positions from mid-stroke (locked chains 0)", length=3),
    ParamSpec("branches", [1, 1, 1], "IK working mode per chain (+1/-1, sign of the root of eq. 4)", lo=-1, hi=1,
              length=3),
    ParamSpec("margin_measure", "det", "type-II margin: det = |det A|/(l3^3 h), sigma = sigma_min of normalised A "
              "(unit-free)", choices=("det", "sigma")),
    ParamSpec("type2_threshold", kin.TYPE2_THRESHOLD, "unit-free type-II margin below which the state is "
              "classified near_type_2", lo=0.0, hi=10.0, dynamic=True),
    ParamSpec("type1_threshold", kin.TYPE1_THRESHOLD, "unit-free type-I indicator below which the state is "
              "classified near_type_1", lo=0.0, hi=1.0, dynamic=True),
    ParamSpec("state_decimation", 1, "publish pose and kinematic state every N control periods (1 = every one)",
              lo=1, hi=1000000, dynamic=True),
    ParamSpec("marker_rate", 30.0, "Hz of sim time, MarkerArray rate (0 = off)", lo=0.0, hi=1000.0, dynamic=True),
    ParamSpec("tf_decimation", TF_DECIMATION, "publish /tf (carriage_i, link2_i, link3_i, platform in frame_id) "
              "every N control periods (0 = no /tf)", lo=0, hi=1000000, dynamic=True),
    ParamSpec("frame_id", "world", "frame of the base (pose, markers, parent of the /tf and /tf_static frames)"),
    ParamSpec("effort_timeout", 0.5, "s of wall time without efforts before the node warns (lockstep) or "
              "applies zero efforts (realtime)", lo=1e-3, hi=3600.0, dynamic=True),
    ParamSpec("effort_max_age", MAX_EFFORT_AGE_PERIODS, "realtime: efforts answering a state more than this many control periods "
              "old are stale: a late answer is ignored and held efforts give way to zero efforts", lo=1, hi=100000,
              dynamic=True),
    ParamSpec("lockstep_timeout_action", "wait", "lockstep, after effort_timeout: wait (re-publish the state "
              "and keep waiting) or hold (step once with the last efforts)", choices=("wait", "hold"), dynamic=True),
    ParamSpec("wait_for_subscribers", True, "publish the first state (and start the clock) only once a controller "
              "and a planner are connected: no message lost at start-up"),
    ParamSpec("start_paused", False, "start paused (resume with pkm/set_simulation_state)"),
    ParamSpec("end_time", 0.0, "s of sim time at which the simulation stops (0 = never)", lo=0.0, hi=1e9, dynamic=True),
    ParamSpec("qos_depth", 100, "keep-last depth of the published topics (a recorder may lag this many messages)",
              lo=1, hi=100000),
    ParamSpec("max_force", 1000.0, "N, largest |(Fx, Fy)| a disturbance request may ask for", lo=0.0, hi=1e6,
              dynamic=True),
    ParamSpec("max_torque", 100.0, "N m, largest |Mz| a disturbance request may ask for", lo=0.0, hi=1e6,
              dynamic=True),
    ParamSpec("disturbance.wrench", [0.0, 0.0, 0.0], "[Fx N, Fy N, Mz N m] scheduled at start-up and after "
              "every reset (zero: none)", length=3),
    ParamSpec("disturbance.start_time", 0.0, "s of sim time at which the scheduled disturbance starts", lo=0.0,
              hi=1e9),
    ParamSpec("disturbance.duration", -1.0, "s at full value (< 0: until cleared; 0 is refused, as in "
              "pkm/inject_disturbance)", lo=-1.0, hi=1e9),
    ParamSpec("disturbance.ramp", 0.0, "s, linear ramp in and out (0: a step)", lo=0.0, hi=100.0),
)


# ----------------------------------------------------------------------------- the node
class SimulatorNode(HotNode):
    """The simulator node (see the module docstring). ``fast_path``: see :func:`pkm_ros.common.spin_node`."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "simulator", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        p = declare_parameters(self, SIMULATOR_PARAMETERS)
        self.realtime_priority = int(p["realtime_priority"])  # read by the fast loop (pkm_ros.common)
        self.p = p
        why = startup_disturbance_error(p)
        if why:
            raise ValueError(why)
        self.robot = load_robot(p["robot"])
        self.dt_ns = period_ns("control_period", p["control_period"])
        self.mode = p["mode"]
        self.sim = Simulator(self.robot, dt=self.dt_ns * 1e-9, integrator=p["integrator"], substeps=p["substeps"],
                             margin_measure=p["margin_measure"], backend=p["backend"])
        self._initial = (list(p["initial_pose"]), list(p["initial_zeta"]), [int(b) for b in p["branches"]])
        self._locked_idx = np.flatnonzero(self.robot.locked)
        self._chains = kin.ScalarChains(self.robot, self._initial[2])  # singular values per published state
        depth = p["qos_depth"]
        qos = control_qos(depth)
        self.pub_clock = self.create_publisher(Clock, TOPICS["clock"], qos)
        self.pub_joints = self.create_publisher(JointState, TOPICS["joint_states"], qos)
        self.pub_pose = self.optional_publisher(PoseStamped, TOPICS["pose"], qos)
        self.pub_kin = self.optional_publisher(KinematicState, TOPICS["kinematic_state"], qos)
        self.pub_wrench = self.create_publisher(WrenchStamped, TOPICS["disturbance"], qos)
        self.pub_markers = self.optional_publisher(MarkerArray, TOPICS["markers"], control_qos(10))
        self.pub_tf = self.create_publisher(TFMessage, TOPICS["tf"], tf_qos(depth))
        self.pub_tf_static = self.create_publisher(TFMessage, TOPICS["tf_static"], tf_static_qos())
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPICS["diagnostics"], status_qos())
        self.sub_efforts = self.hot_subscription(JointState, TOPICS["efforts"], self._on_efforts, control_qos(10),
                                                raw=True)
        self.create_service(InjectDisturbance, SERVICES["inject_disturbance"], self._srv_inject)
        self.create_service(ClearDisturbance, SERVICES["clear_disturbance"], self._srv_clear)
        self.create_service(ResetSimulation, SERVICES["reset_simulation"], self._srv_reset)
        self._step_replies = DeferredReplies(
            self.create_service(StepSimulation, SERVICES["step_simulation"], self._srv_step))
        self._step_gc = self.create_guard_condition(self._settle_step_waiters)  # triggered from the loop
        self.create_service(SetSimulationState, SERVICES["set_simulation_state"], self._srv_set_state)
        self.create_service(GetSimulationState, SERVICES["get_simulation_state"], self._srv_get_state)
        self.watch_parameters(SIMULATOR_PARAMETERS)

        self._frame = p["frame_id"]
        self._tf = cdr.TfMessageEncoder(self._frame, frames.DYNAMIC_FRAMES)
        self._stamp_msg = TimeMsg()  # for the markers
        self._effort_in = EffortInput(self.robot.effort_limits)  # by name, checked, clamped

        # loop state
        self._disturbances = DisturbanceSchedule()
        self.run = RunControl(playing=not p["start_paused"])  # play/pause/step/finished, steps_taken
        self._started = False  # initial state published
        self._gate = StartGate()  # wait_for_subscribers
        self._last_effort = np.zeros(6)
        self._watch = EffortWatch(time.monotonic())  # effort_timeout: warn, hold, zero
        self._effort_now: np.ndarray | None = None  # lockstep: the efforts answering the current state
        self._applied_stamp: int | None = None  # realtime: stamp (ns) of the state the applied efforts answer
        self._stale_logged = False
        self._published_wrench: np.ndarray | None = None
        self._next_marker_ns = 0
        self._rt = PeriodClock()  # realtime: the wall-clock periods (on the fast path, their lateness)
        self._first_step_wall: float | None = None
        self._reset_core(self.sim.reset(*self._initial))
        rails = frames.static_frames(self.robot)  # the rails never move: sent once, kept for late joiners
        self.pub_tf_static.publish(cdr.TfMessageEncoder(self._frame, rails.names).encode(0, rails.xy, rails.yaw))

        self._watchdog = self.create_timer(0.02, self._on_watchdog, clock=steady_clock())  # wall time: it starts the clock
        self._rt_timer = None
        if self.mode == "realtime" and not self.fast_path:
            self._rt_timer = self.create_timer(self._wall_period(), self._on_realtime_timer, clock=steady_clock())
        self.get_logger().info(
            f"{self.robot.name}, {self.mode}, control period {self.dt_ns * 1e-9:g} s, integrator "
            f"{p['integrator']}, start pose {self._initial[0]} zeta {self._initial[1]}"
            + (", paused" if not self.run.playing else ""))

    @property
    def steps_taken(self) -> int:
        """Steps since start (for tools and tests)."""
        return self.run.steps_taken

    # ------------------------------------------------------------------ core state
    def _reset_core(self, state: SimState) -> None:
        self.state = state
        self.k = 0
        self.stamp = 0
        self._effort_now = None
        self._last_effort = np.zeros(6)
        self._applied_stamp = None
        self._next_marker_ns = 0
        self._published_wrench = None
        self.run.reset()
        self._disturbances.reset(startup_disturbance(self.p))

    def _wall_period(self) -> float:
        return self.dt_ns * 1e-9 / self.p["realtime_factor"]

    # ------------------------------------------------------------------ publishing
    def _publish_state(self) -> None:
        """Clock and joint states every period (serialized here: the hot path), the rest as configured."""
        s = self.state
        ns = self.stamp
        self.pub_joints.publish(cdr.encode_joint_state(ns, JOINT_NAMES, s.q[:9], s.qd[:9],
                                                       s.joint_effort(self._locked_idx)))  # critical path first
        self.pub_clock.publish(cdr.encode_clock(ns))
        if self.k % self.p["state_decimation"] == 0:
            self._publish_pose_and_kinematics(ns)  # (each only while someone listens)
        dec = self.p["tf_decimation"]
        if dec and self.k % dec == 0:
            f = frames.dynamic_frames(self.robot, s.q)
            self.pub_tf.publish(self._tf.encode(ns, f.xy.tolist(), f.yaw.tolist()))
        w = self._disturbances.wrench_at(ns)
        if self._published_wrench is None or not np.array_equal(w, self._published_wrench):
            ws = WrenchStamped()
            set_stamp(ws.header.stamp, ns)
            ws.header.frame_id = self.p["frame_id"]
            ws.wrench.force.x, ws.wrench.force.y, ws.wrench.torque.z = float(w[0]), float(w[1]), float(w[2])
            self.pub_wrench.publish(ws)
            self._published_wrench = w
        rate = self.p["marker_rate"]
        if rate > 0.0 and ns >= self._next_marker_ns and self.listened(self.pub_markers):
            self._next_marker_ns = ns + int(round(1e9 / rate))
            set_stamp(self._stamp_msg, ns)
            self.pub_markers.publish(mechanism_markers(self.robot, s.q, s.type2_margin, w, self._stamp_msg,
                                                       self._frame))
        self._watch.published = time.monotonic()

    def _publish_pose_and_kinematics(self, ns: int) -> None:
        s = self.state
        q = s.q
        if self.listened(self.pub_pose):
            x, y, a = q[POSE_IDX]
            self.pub_pose.publish(cdr.encode_pose_stamped(ns, self._frame, float(x), float(y), float(a)))
        if not self.listened(self.pub_kin):
            return
        zeta = q[ZETA_IDX]
        sv, t1 = self._chains.singular_values_and_type1(float(q[POSE_IDX[2]]), q[THETA_IDX].tolist(),
                                                        q[BETA_IDX].tolist())
        m2 = float(s.type2_margin)
        th2, th1 = self.p["type2_threshold"], self.p["type1_threshold"]
        cls = kin.classify(m2, t1, type2_threshold=th2, type1_threshold=th1)
        code = {"regular": KinematicState.CLASS_REGULAR, "near_type_1": KinematicState.CLASS_NEAR_TYPE_1,
                "near_type_2": KinematicState.CLASS_NEAR_TYPE_2}[cls]
        self.pub_kin.publish(cdr.encode_kinematic_state(
            ns, self._frame, float(s.det_A_normalized), m2, self.p["margin_measure"], t1, sv, code, float(th2),
            float(th1), float(s.constraint_residual), float(s.velocity_residual), zeta))

    def _diag(self, level: int, message: str, **values: Any) -> None:
        self.run.status = message
        log_at(self.get_logger(), level, message)
        values.setdefault("sim_time", f"{self.stamp * 1e-9:.9f}")
        values.setdefault("step", self.k)
        values.setdefault("mode", self.mode)
        self.pub_diag.publish(diagnostic_array(self, level, message, values, self.stamp))

    # ------------------------------------------------------------------ stepping
    def _can_step(self) -> bool:
        return self._started and self.run.can_step()

    def _advance(self, effort: np.ndarray) -> bool:
        """One control period under ``effort`` (held) and the wrench scheduled at the current stamp."""
        w = self._disturbances.wrench_at(self.stamp)
        t0 = time.thread_time()
        try:
            self.state = self.sim.step(effort, w)
            self.core_time += time.thread_time() - t0
        except (ConvergenceError, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            self._diag(2, self.run.fail(self.stamp, exc))
            if self.run.must_settle():
                self._step_gc.trigger()
            return False
        if self.k == 0:
            self._first_step_wall = time.monotonic()
        self.k += 1
        self.stamp = self.k * self.dt_ns
        self._effort_now = None
        finished = self.run.stepped(self.stamp, self.p["end_time"])
        self._publish_state()
        if self.run.must_settle():
            self._step_gc.trigger()  # the replies go out from the executor (this may be the fast loop)
        if finished:
            wall = time.monotonic() - self._first_step_wall if self._first_step_wall else 0.0
            rate = f"; {self.k / wall:.0f} control periods per wall s" if wall > 0 else ""
            self._diag(0, f"end_time reached: stopped at t = {self.stamp * 1e-9:.6f} s after {self.k} steps{rate}"
                          + (self._rt.summary() if self.mode == "realtime" else ""))
        return True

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
        with self._lock:
            now = time.monotonic()
            if self.mode == "realtime" and not self._fresh_enough(stamp):
                return
            if self._watch.arrived(now):
                self._diag(0, f"efforts received again at t = {self.stamp * 1e-9:.6f} s: loop resumed")
            if self.mode == "realtime":
                self._last_effort = e
                self._applied_stamp = stamp
                self._stale_logged = False
                return
            if not lockstep.answers(stamp, self.stamp):
                return  # an answer to an older state (e.g. a re-published one): already used
            self._last_effort = e
            self._effort_now = e
            if self._can_step():
                self._advance(e)

    def _fresh_enough(self, stamp: int) -> bool:
        """Realtime: may the efforts answering the state stamped ``stamp`` (ns) be applied?

        Not an answer to an older state than the applied efforts answer (out of order), nor one
        to a state more than ``effort_max_age`` periods old (:func:`pkm_ros.lockstep.realtime_answer`):
        applied as they came, late answers threw the robot through singular poses until the
        position projection diverged.  A late answer counts as none: the last efforts are held,
        and zeroed after ``effort_timeout``.
        """
        max_age = self.p["effort_max_age"]
        verdict = lockstep.realtime_answer(stamp, self.stamp, self._applied_stamp, max_age * self.dt_ns)
        if verdict in (lockstep.Freshness.LATE, lockstep.Freshness.AHEAD):
            self.get_logger().info(f"ignored efforts answering the state at t = {stamp * 1e-9:.6f} s at t = "
                                   f"{self.stamp * 1e-9:.6f} s: "
                                   + (f"more than {max_age} periods late" if verdict is lockstep.Freshness.LATE
                                      else "a state not simulated yet"), throttle_duration_sec=1.0)
        return verdict is lockstep.Freshness.FRESH

    # ------------------------------------------------------------------ timers
    def _loop_ready(self) -> bool:
        """Lockstep start-up: a controller (efforts publisher, state subscriber) and a planner are connected."""
        return (self.sub_efforts.get_publisher_count() >= 1 and self.pub_joints.get_subscription_count() >= 1
                and self.pub_clock.get_subscription_count() >= 1
                and self.count_publishers(self._resolved(TOPICS["setpoints"])) >= 1)

    def _resolved(self, name: str) -> str:
        if name.startswith("/"):
            return name
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{name}"

    def _start(self) -> None:
        self.refresh_listeners()
        self._started = True
        self._publish_state()
        self._watch.last_effort = time.monotonic()
        if self.mode == "realtime":
            self._rt.start(int(self._wall_period() * 1e9))
            self.wake_hot_loop()  # _start runs on the executor thread: the fast loop may be in a 50 ms wait
        self._diag(0, f"running: first state published at t = {self.stamp * 1e-9:.6f} s")

    def _on_watchdog(self) -> None:
        with self._lock:
            now = time.monotonic()
            if not self._started:
                if not self.run.can_step():
                    self.run.status = "paused before the first state"
                    return
                if self.p["wait_for_subscribers"]:
                    connected = self._loop_ready()
                    if not connected:
                        self.run.status = "waiting for a controller and a planner to connect"
                    if not self._gate.open(now, connected):
                        return
                self._start()
                return
            timeout = self.p["effort_timeout"]
            if self.mode == "realtime":
                if self._can_step() and self._watch.realtime_silent(now, timeout):
                    self._diag(1, f"no efforts for {timeout:g} s (wall): applying zero efforts from t = "
                                  f"{self.stamp * 1e-9:.6f} s")
                return
            if not (self._can_step() and self._effort_now is None):
                return
            late, first = self._watch.lockstep_late(now, timeout)
            if late:
                if first:
                    then = ("re-publishing the state and waiting" if self.p["lockstep_timeout_action"] == "wait"
                            else "holding the last efforts")
                    self._diag(1, f"lockstep: no efforts for t = {self.stamp * 1e-9:.6f} s within {timeout:g} s "
                                  f"(wall); {then}")
                if self.p["lockstep_timeout_action"] == "hold":
                    self._advance(self._last_effort)
                else:
                    self._publish_state()  # a restarted controller or planner picks up from here

    def _realtime_step(self) -> None:
        with self._lock:
            if not self._can_step():
                return
            e = self._last_effort
            if self._watch.zeroed or not self._effort_current():
                e = _ZERO_EFFORT
                self._rt.zero_periods += 1
            self._advance(e)

    def _effort_current(self) -> bool:
        """Realtime: do the held efforts answer a state at most ``effort_max_age`` periods old?

        A held command goes stale like a late one: a stalled controller's last efforts held over
        tens of periods while the robot moves (a restarted process stalls for some ms on a loaded
        machine) threw the robot through singular poses; zero efforts let it coast instead."""
        a = self._applied_stamp
        if lockstep.held_answer_current(a, self.stamp, self.p["effort_max_age"] * self.dt_ns):
            return True
        if a is not None and not self._stale_logged:
            self._stale_logged = True
            self.get_logger().info(f"efforts answering t = {a * 1e-9:.6f} s are stale at t = "
                                   f"{self.stamp * 1e-9:.6f} s: applying zero efforts until fresh ones come",
                                   throttle_duration_sec=1.0)
        return False

    def _on_realtime_timer(self) -> None:
        self._realtime_step()

    def hot_deadline_ns(self) -> int | None:
        return self._rt.next_ns if self.mode == "realtime" else None

    def on_hot_deadline(self) -> None:
        self._rt.tick(int(self._wall_period() * 1e9))
        self._realtime_step()

    # ------------------------------------------------------------------ services
    def _srv_inject(self, req: InjectDisturbance.Request, res: InjectDisturbance.Response):
        with self._lock:
            f, m = req.wrench.force, req.wrench.torque
            why = check_disturbance((f.x, f.y, f.z), (m.x, m.y, m.z), req.start_time, req.duration, req.ramp,
                                    self.p["max_force"], self.p["max_torque"])
            if why:
                res.success, res.message, res.id = False, f"rejected: {why}", 0
                self.get_logger().warning(f"inject_disturbance {res.message}")
                return res
            d = self._disturbances.inject(
                (f.x, f.y, m.z), self.stamp if req.start_time < 0 else seconds_to_ns(req.start_time),
                None if req.duration < 0 else seconds_to_ns(req.duration), seconds_to_ns(req.ramp))
            res.success, res.message, res.id = True, "scheduled " + d.describe(), d.id
            self.get_logger().info(res.message)
            return res

    def _srv_clear(self, req: ClearDisturbance.Request, res: ClearDisturbance.Response):
        with self._lock:
            why = check_disturbance_id(int(req.id))
            if why:
                res.success, res.message, res.cleared = False, f"rejected: {why}", 0
                return res
            res.cleared = self._disturbances.clear(int(req.id))
            res.success = req.id == 0 or res.cleared > 0
            res.message = (f"cleared {res.cleared} disturbance(s)" if res.success
                           else f"no disturbance with id {req.id} (active ids: {self._disturbances.ids()})")
            return res

    def _srv_reset(self, req: ResetSimulation.Request, res: ResetSimulation.Response):
        with self._lock:
            pose = list(req.pose) if len(req.pose) else self._initial[0]
            zeta = list(req.zeta) if len(req.zeta) else self._initial[1]
            br = [int(b) for b in req.branches] if len(req.branches) else self._initial[2]
            res.success, res.message = self._reset_to(pose, zeta, br)
            return res

    def _reset_to(self, pose: list, zeta: list, br: list) -> tuple[bool, str]:
        """Reset to a state at rest at t = 0 (ResetSimulation, SetSimulationState STOPPED); (success, message)."""
        state, message = reset_checked(self.sim, pose, zeta, br)
        if state is None:
            return False, message
        self._reset_core(state)
        self._diag(0, message)
        if self._started:
            self._publish_state()
        return True, message

    def _srv_step(self, req: StepSimulation.Request, res: StepSimulation.Response):
        with self._lock:
            n = int(req.steps)
            res.success, res.message, target = self.run.request_steps(n)
            if res.success:
                self._kick()
                if req.wait_until_done and self.run.steps_taken < target:
                    self.run.wait_for(target, n, res)  # answered by _settle_step_waiters
                    self._step_replies.defer(res)
                elif req.wait_until_done:
                    res.message = self.run.taken_message(n, self.stamp)
            return res

    def _settle_step_waiters(self) -> None:
        """Answer the waiting StepSimulation requests whose steps were taken or can no longer be."""
        with self._lock:
            done = self.run.settle(self.stamp)
        for res, ok, message in done:
            res.success, res.message = ok, message
            self._step_replies.send(res)

    def _srv_set_state(self, req: SetSimulationState.Request, res: SetSimulationState.Response):
        R = SetSimulationState.Request
        with self._lock:
            if req.state == R.STATE_PLAYING:
                res.success, res.message = True, self.run.play()
                self._kick()
            elif req.state == R.STATE_PAUSED:
                res.success, res.message = True, self.run.pause(self.stamp)
            elif req.state == R.STATE_STOPPED:  # simulation_interfaces: paused and reset
                self.run.pause(self.stamp)
                ok, message = self._reset_to(*(list(v) for v in self._initial))
                res.success, res.message = ok, ("stopped: " + message) if ok else message
            else:
                res.success, res.message = False, (
                    f"rejected: state {req.state}; valid: STATE_STOPPED (0), STATE_PLAYING (1) or STATE_PAUSED (2)"
                    + (" (STATE_QUITTING is not supported: stop the process)" if req.state == R.STATE_QUITTING else ""))
        self._settle_step_waiters()
        return res

    def _kick(self) -> None:
        """After resume/step: take the step whose efforts already arrived while paused."""
        if self.mode == "lockstep" and self._started and self._effort_now is not None and self._can_step():
            self._advance(self._effort_now)
        if self.mode == "realtime" and self._started:
            self._rt.start(int(self._wall_period() * 1e9))
            self._watch.last_effort = time.monotonic()

    def _srv_get_state(self, req: GetSimulationState.Request, res: GetSimulationState.Response):
        with self._lock:
            R = GetSimulationState.Response
            res.state = {"finished": R.STATE_FINISHED, "playing": R.STATE_PLAYING,
                         "paused": R.STATE_PAUSED}[self.run.state()]
            set_stamp(res.sim_time, self.stamp)
            res.step = self.k
            res.mode = self.mode
            res.success = True
            res.failure = self.run.failure
            waiting = self.mode == "lockstep" and self._started and self._effort_now is None and not self.run.finished
            res.message = self.run.status + ("; waiting for efforts" if waiting and self._can_step() else "")
            return res

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (HotNode.watch_parameters): read from the next period on."""
        with self._lock:
            self.p.update(changes)
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-simulator``, ``ros2 run redundant_pkm simulator``)."""
    return run_node_main(lambda fast_path: SimulatorNode(fast_path=fast_path), args)


if __name__ == "__main__":
    raise SystemExit(main())
