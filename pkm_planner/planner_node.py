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

The stamp rules are :class:`pkm_ros.lockstep.StampSequence`'s: a repeated clock (the
simulator re-publishes after an effort timeout) re-sends the setpoints from t_k on, so a
restarted controller finds them; a clock that goes back (a reset) restarts the plan.  An
unreachable planned pose is reported on the log and ``/diagnostics`` and the last valid
setpoint is held (status ``STATUS_HOLDING``).

Parameters: the core's (``robot``, ``branches``, ``path.*``, ``strategy``,
``<strategy>.*``, see ``config/planner.yaml``) and the node's (``control_period``,
``lookahead_steps``, ``frame_id``, ``qos_depth``).  The core's parameters may be changed
while running (but ``robot`` and ``optimized.cache_dir``: they name files, docs/security.md):
a change is validated at once (a plan that leaves the workspace is rejected with the
reason) and takes effect at the next reset of the simulation.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any, Sequence

from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterType
from rosgraph_msgs.msg import Clock

from pkm_msgs.msg import ActuatorSetpoints

from pkm_ros import cdr
from pkm_ros.common import (TOPICS, HotNode, ParamSpec, control_qos, declare_parameters, diagnostic_array, log_at,
                            run_node_main, status_qos)
from pkm_ros.lockstep import Arrival, StampSequence
from pkm_sim.sim_time import period_ns
from pkm_sim.errors import ConfigError, SingularConfigurationError, UnreachablePoseError
from pkm_sim.robot import ACTUATOR_NAMES, load_robot

from .redundancy import GradientFlow, strategy_names
from .setpoints import GridSetpoints, Planner, unreachable_reason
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
    out = {k: v for k, v in p.items() if k not in _NODE_ONLY}
    if out.get("branches") is not None and len(out["branches"]) == 0:
        out["branches"] = None
    return out


class PlannerNode(HotNode):
    """The planner node (see the module docstring)."""

    def __init__(self, *, fast_path: bool = False, node_name: str = "planner", **kwargs: Any) -> None:
        super().__init__(node_name, fast_path=fast_path, **kwargs)
        self._lock = threading.RLock()
        specs = planner_parameters()
        p = declare_parameters(self, specs)
        self.p = p
        self.dt_ns = period_ns("control_period", p["control_period"])
        self.planner = Planner.from_params(_core_params(p))
        self.grid = GridSetpoints(self.planner, self.dt_ns)
        depth = max(p["qos_depth"], p["lookahead_steps"] + 10)
        self.pub_sp = self.create_publisher(ActuatorSetpoints, TOPICS["setpoints"], control_qos(depth))
        self.pub_pose = self.optional_publisher(PoseStamped, TOPICS["planned_pose"], control_qos(depth))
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
        why = unreachable_reason(self.planner)
        if why:
            self._diag(2, f"the configured path leaves the workspace: {why}; the last valid setpoint will be held")
        self.get_logger().info(
            f"{self.planner.robot.name}: strategy {self.planner.strategy_name}, path {self.planner.path.poses.tolist()} "
            f"(ends {self.planner.path.end_time:g} s), setpoints every {self.dt_ns * 1e-9:g} s, "
            f"{p['lookahead_steps']} ahead")

    # ------------------------------------------------------------------ clock
    def _on_clock(self, data: bytes) -> None:
        try:
            c = cdr.decode_clock_ns(data)
        except cdr.CdrError as exc:
            self.get_logger().warning(f"ignored a /clock message: {exc}", throttle_duration_sec=2.0)
            return
        with self._lock:
            arrival = self._stamps.arrive(c)
            if arrival is Arrival.REPEAT:  # the state re-published: re-send from c on, for a restarted controller
                for sp, pose in self._stamps.resend(c):
                    self.pub_sp.publish(sp)
                    if pose:
                        self.pub_pose.publish(pose)
                return
            if arrival is Arrival.BACK:
                self._restart(c)
            self._stamps.mark(c)
            k_now = -(-c // self.dt_ns)  # first grid point at or after the clock
            if self._next_k is None or self._next_k < k_now:
                self._next_k = k_now
            ahead = self.p["lookahead_steps"]
            # refill in chunks (when half the look-ahead is used up): the controller then wakes
            # once for several setpoints instead of once per period; whole grid chunks of the
            # batched planner (GridSetpoints), as the ROS-free loop computes them
            if self._next_k > k_now + ahead // 2:
                return
            last = self.grid.chunk_end(k_now + ahead)
            while self._next_k <= last:
                if not self._publish(self._next_k):
                    break
                self._next_k += 1
            if self._stamps.sent_count() > 4 * (self.p["lookahead_steps"] + 1) + 16:
                self._stamps.forget_before(c)  # the grid points before the clock (k < k_now)

    def _restart(self, c: int) -> None:
        """Time went back (what was sent is forgotten already): the new plan, if any, from the start."""
        if self._pending is not None:
            self.planner = self._pending
            self.grid = GridSetpoints(self.planner, self.dt_ns)
            self._pending = None
            self.get_logger().info(f"new plan in effect: strategy {self.planner.strategy_name}, path "
                                   f"{self.planner.path.poses.tolist()}")
        self.planner.reset()
        self.grid.clear()
        self._next_k = None
        self._holding = False
        self._diag(0, f"time jumped back to {c * 1e-9:.6f} s (simulation reset): plan restarted", c)

    def _publish(self, k: int) -> bool:
        ns = k * self.dt_ns
        t = ns * 1e-9
        t0 = time.thread_time()
        try:
            sp = self.grid.get(k)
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

    def _diag(self, level: int, message: str, s: int | None = None) -> None:
        log_at(self.get_logger(), level, message)
        self.pub_diag.publish(diagnostic_array(self, level, message, {"strategy": self.planner.strategy_name}, s))

    # ------------------------------------------------------------------ parameters
    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """Checked changes (HotNode.watch_parameters): a new plan, validated now, in effect at the next reset."""
        new = dict(self.p)
        new.update(changes)
        try:
            load_robot(new["robot"])
            cand = Planner.from_params(_core_params(new))
        except (ConfigError, ValueError, UnreachablePoseError, SingularConfigurationError) as exc:
            return f"rejected: {exc}"
        why = unreachable_reason(cand)
        if why:
            return f"rejected: {why}"
        try:
            cand.setpoint(cand.path.start_time)
        except (UnreachablePoseError, SingularConfigurationError, ValueError) as exc:
            return f"rejected: the plan has no valid start: {exc}"
        with self._lock:
            self.p.update(changes)
            self._pending = cand
        self.get_logger().info(f"plan parameters changed {sorted(changes)}: in effect at the next reset")
        return None


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point (``pkm-planner``, ``ros2 run redundant_pkm planner``)."""
    return run_node_main(lambda fast_path: PlannerNode(fast_path=fast_path), args, name="planner")


if __name__ == "__main__":
    raise SystemExit(main())
