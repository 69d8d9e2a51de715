"""Commanding the robot over ROS (docs/ros.md, "Commanding the robot"): goals on the goal_pose
topic and the pkm/move_to action (feedback, result, cancel, preemption, rejections), the
controller's JointTrajectory input with ``pkm launch --no-planner``, ``pkm move``, the shipped
example client, and a goal-driven run that is the same bag twice (once in a namespace).

Real processes over Fast DDS (``pkm launch``, ``pkm move``), each test in its own ROS domain.
Truths: the goal poses themselves (reached within the settled error of the paper run, from the
ROS-free loop), the limits of the move (the stop within ``goal.stop_time``), the continuity of
what the planner published (its steps against the steps around them), the trajectory's points
(reached by the measured joints), and one run against another.
"""
from __future__ import annotations

import math
import re
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pkm_msgs.msg import ActuatorSetpoints, GoalProgress
from pkm_ros.interfaces import TOPICS, control_qos, status_qos
from pkm_ros.stamps import set_stamp, stamp_ns
from pkm_ros.names import resolve_topic
from pkm_sim.robot import ACTUATOR_NAMES, PAPER_END, load_robot
from pkm_tools.bag import read_bag

from ros_helpers import DT_NS, PKM, bag_plain, core_run, run_pkm

ROOT = Path(__file__).resolve().parents[2]


def _quaternion_z(alpha: float) -> tuple[float, float]:
    return math.sin(alpha / 2.0), math.cos(alpha / 2.0)


def _pose_msg(x: float, y: float, alpha: float, stamp_ns_: int = 0) -> PoseStamped:
    m = PoseStamped()
    m.pose.position.x, m.pose.position.y = x, y
    m.pose.orientation.z, m.pose.orientation.w = _quaternion_z(alpha)
    set_stamp(m.header.stamp, stamp_ns_)
    return m


class _Probe:
    """A node in the test process, spun on a thread: setpoints (stamp -> position, velocity),
    goal progress, the planner's diagnostics, joint states; publishers of goals and trajectories."""

    def __init__(self, domain: int, ns: str = "") -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("goal_probe", context=self.ctx, start_parameter_services=False)
        self.lock = threading.Lock()
        self.setpoints: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # position, velocity, pose rate
        self.progress: list[GoalProgress] = []
        self.diags: list[str] = []
        self.joints: list[tuple[int, np.ndarray]] = []
        q = control_qos(2000)
        self.node.create_subscription(ActuatorSetpoints, resolve_topic(TOPICS["setpoints"], ns), self._sp, q)
        self.node.create_subscription(GoalProgress, resolve_topic(TOPICS["goal_progress"], ns), self._pr, status_qos())
        self.node.create_subscription(DiagnosticArray, resolve_topic(TOPICS["diagnostics"], ns), self._dg, status_qos())
        self.node.create_subscription(JointState, resolve_topic(TOPICS["joint_states"], ns), self._js, q)
        self.goal_pub = self.node.create_publisher(PoseStamped, resolve_topic(TOPICS["goal_pose"], ns), 10)
        self.traj_pub = self.node.create_publisher(JointTrajectory, resolve_topic(TOPICS["joint_trajectory"], ns), 10)
        self._stop = threading.Event()
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._th = threading.Thread(target=self._spin, daemon=True)
        self._th.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.02)

    def _sp(self, m):
        with self.lock:
            self.setpoints[stamp_ns(m.header.stamp)] = (np.array(m.position), np.array(m.velocity), np.array(m.qd[9:]))

    def _pr(self, m):
        with self.lock:
            self.progress.append(m)

    def _dg(self, m):
        with self.lock:
            self.diags += [s.message for s in m.status]

    def _js(self, m):
        with self.lock:
            self.joints.append((stamp_ns(m.header.stamp), np.array(m.position)))

    def wait(self, cond, timeout=120.0, what=""):
        t0 = time.monotonic()
        while not cond():
            assert time.monotonic() - t0 < timeout, f"timed out waiting for {what}; diagnostics: {self.diags[-5:]}"
            time.sleep(0.05)

    def matched(self, pub, node_name: str) -> None:
        """Until ``pub`` is matched with a reader of the node ``node_name`` (and every reader it knows of)."""
        def ready():
            infos = self.node.get_subscriptions_info_by_topic(pub.topic_name)
            return any(i.node_name == node_name for i in infos) and pub.get_subscription_count() >= len(infos)
        self.wait(ready, what=f"{node_name} reading {pub.topic_name}")

    def accepted(self, label: str) -> re.Match:
        """The planner's line on an accepted goal: its start and planned end (sim s)."""
        pat = re.compile(rf"goal '{re.escape(label)}' accepted: .* t = ([0-9.]+) to ([0-9.]+) s")
        found: list[re.Match] = []

        def seen():
            with self.lock:
                found[:] = [m for m in map(pat.search, self.diags) if m]
            return bool(found)
        self.wait(seen, what=f"goal {label!r} accepted")
        return found[-1]

    def close(self):
        self._stop.set()
        self._th.join(5.0)
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


class _Lines(list):
    reader: threading.Thread


def _lines_of(proc) -> _Lines:
    """The lines of ``proc``'s output as they come (read on a thread: the test goes on meanwhile)."""
    lines = _Lines()

    def read():
        for raw in proc.stdout:
            lines.append(raw.decode(errors="replace"))
    lines.reader = threading.Thread(target=read, daemon=True)
    lines.reader.start()
    return lines


def _pkm(ros_processes, args, timeout=120.0):
    """``pkm ARGS``: (exit code, stdout + stderr)."""
    return run_pkm(ros_processes, args, timeout, check=False)


def _launch(ros_processes, tmp_path, *args):
    return ros_processes.start(PKM + ["launch", *args, "--log-dir", str(tmp_path / f"logs{len(ros_processes.procs)}")])


def _settled_error() -> tuple[float, float]:
    """(m, rad): the pose error of the paper run (3PRRR, gradient flow, 0.2 N m) at its end, 0.9 s after
    its move (the ROS-free loop): what a goal's final error is held to (doubled)."""
    n = 6000
    q = core_run(n, ((0, n, (0.0, 0.0, 0.2)),))[n * DT_NS]
    return (2.0 * math.hypot(q[9] - PAPER_END[0], q[10] - PAPER_END[1]), 2.0 * abs(q[11] - PAPER_END[2]))


# ----------------------------------------------------------------------------- determinism
def test_a_goal_driven_run_is_the_same_bag_twice_once_in_a_namespace(ros_processes, ros_domain, tmp_path):
    """goals_3prrr twice, recorded, in lockstep: in the root namespace and in /r1.  The goal (a
    goal_pose stamped 0.02 s, sent while the run waits paused) starts at the same sim time both
    times; every topic of the two bags (diagnostics apart: wall-clock stamps) is equal message for
    message, the goal's own progress and pose included."""
    until = 0.45
    bags = {}
    for ns in ("", "/r1"):
        bag = tmp_path / f"bag{ns.replace('/', '_')}"
        bags[ns] = bag
        extra = ["--namespace", ns] if ns else []
        launch = _launch(ros_processes, tmp_path, "goals_3prrr", "--record", str(bag), "--until", str(until),
                         "--start-paused", "--set", "simulator.effort_timeout=60.0", *extra)
        lines = _lines_of(launch)
        probe = _Probe(ros_domain, ns)
        try:
            probe.matched(probe.goal_pub, "planner")
            probe.wait(lambda lines=lines: any("recording: every publisher matched" in ln for ln in lines),
                       what="the recorder matched (what the planner sends from then on is in the bag)")
            probe.goal_pub.publish(_pose_msg(0.12, 0.02, 0.5, stamp_ns_=20_000_000))
            m = probe.accepted("goal_pose")
            assert float(m.group(1)) == pytest.approx(0.02, abs=1e-9)
            code, out = _pkm(ros_processes, ["sim", "play", *extra])
            assert code == 0, out
            launch.wait(timeout=300)
            lines.reader.join(10.0)
            text = "".join(lines)
            assert launch.returncode == 0 and f"finished at t = {until:.6f} s" in text, text[-3000:]
        finally:
            probe.close()
    a, b = read_bag(bags[""]), read_bag(bags["/r1"])
    assert {"/r1" + t for t in a} == set(b)
    assert {"/goal_pose", "/pkm/goal_progress", "/pkm/start_state"} <= set(a)
    for topic in a:
        if topic == "/diagnostics":
            continue
        mine, theirs = [bag_plain(m) for _, m in a[topic]], [bag_plain(m) for _, m in b["/r1" + topic]]
        if topic in ("/pkm/setpoints", "/pkm/planned_pose"):  # published ahead: what the loop used
            end = int(round(until * 1e9))
            mine = [x for x in mine if x["header"]["stamp"]["sec"] * 10**9 + x["header"]["stamp"]["nanosec"] <= end]
            theirs = [x for x in theirs if x["header"]["stamp"]["sec"] * 10**9 + x["header"]["stamp"]["nanosec"] <= end]
        assert len(mine) == len(theirs) and mine, (topic, len(mine), len(theirs))
        assert mine == theirs, topic
    # and the goal was followed: the last progress is at the goal, its margin measured
    last = a["/pkm/goal_progress"][-1][1]
    assert last.distance_remaining < 2e-3 and last.type2_margin > 0.5, bag_plain(last)


# ----------------------------------------------------------------------------- one node set, many goals
def _continuous_at(sp: dict, k_s: int, what: str) -> None:
    """The published setpoints are continuous at grid index k_s, where a new plan took over: the step
    of position and velocity into k_s is no larger than the planned motion makes them around it
    (4 x the largest of the 20 steps before and after, plus rounding)."""
    ks = [k for k in range(k_s - 21, k_s + 21)]
    assert all(k * DT_NS in sp for k in ks), f"{what}: setpoints around k = {k_s} missing"
    P = np.array([sp[k * DT_NS][0] for k in ks])
    V = np.array([sp[k * DT_NS][1] for k in ks])
    for name, X in (("position", P), ("velocity", V)):
        d = np.abs(np.diff(X, axis=0)).max(axis=1)  # d[j]: step from ks[j] to ks[j + 1]; the switch is j = 20
        around = np.concatenate([d[:19], d[21:]])
        assert d[19] <= 4.0 * around.max() + 1e-9 and d[20] <= 4.0 * around.max() + 1e-9, \
            (what, name, d[18:22].tolist(), around.max())


def test_goals_move_the_robot_preempt_cancel_and_are_rejected_with_a_reason(ros_processes, ros_domain, tmp_path):
    """goals_3prrr in lockstep, one node set for the whole story: a goal_pose goes there; another one
    during its move preempts it with continuous setpoints; pkm move succeeds with its progress bar and
    twice in a row; the shipped example client succeeds; an unreachable goal is rejected with the
    chain and the point (exit 2); a goal preempted by another ends aborted (exit 1); Ctrl-C cancels
    a goal, which comes to rest within goal.stop_time and is held; pkm sim reset with a pose holds it;
    a configured path of another length is set in one request of its three lists."""
    tol_p, tol_a = _settled_error()
    launch = _launch(ros_processes, tmp_path, "goals_3prrr", "--set", "simulator.effort_timeout=60.0")
    probe = _Probe(ros_domain)
    robot = load_robot("3prrr")
    try:
        probe.matched(probe.goal_pub, "planner")
        # 1. the goal topic: goes there, within the paper run's settled error (doubled)
        probe.goal_pub.publish(_pose_msg(0.10, 0.03, 0.55))
        m1 = probe.accepted("goal_pose")
        probe.wait(lambda: any("goal 'goal_pose' succeeded" in d for d in probe.diags), what="goal_pose reached")
        last = probe.progress[-1]
        assert math.hypot(last.measured_pose[0] - 0.10, last.measured_pose[1] - 0.03) <= tol_p, last
        assert abs(last.measured_pose[2] - 0.55) <= tol_a, last
        # 2. a goal during a move preempts it; the setpoints stay continuous at the switch
        probe.diags.clear()
        probe.goal_pub.publish(_pose_msg(-0.05, 0.0, 0.35))
        m2 = probe.accepted("goal_pose")
        t_mid = 0.5 * (float(m2.group(1)) + float(m2.group(2)))
        probe.wait(lambda: probe.progress and stamp_ns(probe.progress[-1].header.stamp) > t_mid * 1e9,
                   what="the middle of the move")
        probe.goal_pub.publish(_pose_msg(0.05, 0.05, 0.6))
        probe.wait(lambda: sum("accepted" in d for d in probe.diags) >= 2, what="the preempting goal")
        assert any("goal 'goal_pose' preempted" in d for d in probe.diags), probe.diags
        m3 = [m for m in map(re.compile(r"accepted: .* t = ([0-9.]+) to ([0-9.]+) s").search, probe.diags) if m][-1]
        k_s = int(round(float(m3.group(1)) * 1e9 / DT_NS))
        assert float(m2.group(1)) * 1e9 / DT_NS < k_s < float(m2.group(2)) * 1e9 / DT_NS  # during the move
        probe.wait(lambda: (k_s + 25) * DT_NS in probe.setpoints, what="setpoints after the switch")
        v_switch = np.abs(probe.setpoints[k_s * DT_NS][1]).max()
        assert v_switch > 0.05, v_switch  # it was moving (rad/s, m/s)
        _continuous_at(dict(probe.setpoints), k_s, "goal_pose preempted mid-move")
        probe.wait(lambda: any("goal 'goal_pose' succeeded" in d for d in probe.diags), what="the third goal")
        del m1
        # 3. pkm move: success with its progress bar; then another goal in a row, without a reset
        for x, y, a in ((0.12, 0.0, 0.45),):  # (and the example client's goal next: two in a row)
            code, out = _pkm(ros_processes, ["move", str(x), str(y), str(a)])
            assert code == 0, out
            bars = [ln for ln in out.splitlines() if ln.startswith("[")]
            assert len(bars) >= 3 and "margin" in bars[-1] and "error" in bars[-1], out
            assert re.search(r"pkm move: succeeded: reached: error [0-9.]+ mm", out), out
            err_mm = float(re.search(r"final pose \(.*\), error ([0-9.]+) mm", out).group(1))
            assert err_mm * 1e-3 <= tol_p, out
        # 4. the shipped example client, as it is
        ex = ros_processes.start([sys.executable, str(ROOT / "examples" / "move_to_client.py"), "0.08", "0.02", "0.5"])
        out, _ = ex.communicate(timeout=120)
        text = out.decode(errors="replace")
        assert ex.returncode == 0 and "succeeded" in text and "progress" in text, text
        # 5. rejected: unreachable, with the chain and the first unreachable point, on one line (exit 2)
        code, out = _pkm(ros_processes, ["move", "0.6", "0.0", "0.5"])
        assert code == 2, out
        line = [ln for ln in out.splitlines() if "rejected" in ln]
        assert len(line) == 1 and re.search(r"unreachable: chain \d cannot reach the pose \(x = ", line[0]), out
        # 6. preemption between action goals: the first ends aborted (exit 1), the newer succeeds
        probe.diags.clear()
        first = ros_processes.start(PKM + ["move", "0.12", "0.03", "0.5", "--duration", "2.0"])
        probe.wait(lambda: any(re.search(r"goal 'pkm_move_\S+' accepted", d) for d in probe.diags),
                   what="the first action goal")
        code, out = _pkm(ros_processes, ["move", "0.03", "0.0", "0.45"])
        assert code == 0, out
        out1, _ = first.communicate(timeout=120)
        text1 = out1.decode(errors="replace")
        assert first.returncode == 1 and "preempted" in text1, text1
        # 7. Ctrl-C cancels: the platform comes to rest within goal.stop_time and is held there
        probe.diags.clear()
        with probe.lock:
            probe.progress.clear()
        mover = ros_processes.start(PKM + ["move", "0.12", "0.03", "0.5", "--duration", "3.0"])
        probe.wait(lambda: probe.progress and probe.progress[-1].progress > 0.1, what="a move under way")
        mover.send_signal(signal.SIGINT)
        out, _ = mover.communicate(timeout=120)
        text = out.decode(errors="replace")
        assert mover.returncode == 130 and "canceled: at rest at t = " in text, text
        stop = [d for d in probe.diags if "canceled" in d][-1]
        m = re.search(r"at rest at t = ([0-9.]+) s after a stop of ([0-9.]+) s", stop)
        t_rest, t_stop = float(m.group(1)), float(m.group(2))
        assert 0.0 < t_stop <= 0.3 + 1e-9, stop  # goal.stop_time
        k_rest, k_stop = (int(round(t * 1e9 / DT_NS)) for t in (t_rest, t_rest - t_stop))
        probe.wait(lambda: (k_rest + 50) * DT_NS in probe.setpoints, what="setpoints after the stop")
        assert np.abs(probe.setpoints[k_stop * DT_NS][2]).max() > 1e-3  # moving when the stop began
        _continuous_at(dict(probe.setpoints), k_stop, "the stop of a cancel")
        held = [probe.setpoints[(k_rest + j) * DT_NS][2] for j in range(0, 50)]
        assert max(np.abs(v).max() for v in held) < 1e-12  # the planned pose rests from there on
        # 8. pkm sim reset with a pose: the planner holds that pose (pkm/start_state), nothing moves
        code, out = _pkm(ros_processes, ["sim", "reset", "0.05", "-0.02", "0.4"])
        assert code == 0, out
        probe.wait(lambda: any("restarted at (x = 0.0500 m, y = -0.0200 m" in d for d in probe.diags),
                   what="the planner holding the reset pose")
        with probe.lock:
            probe.joints.clear()
        probe.wait(lambda: len(probe.joints) > 500, what="states after the reset")
        from pkm_planner.goal_types import measured_state

        poses = np.array([measured_state(robot, s, q).pose for s, q in list(probe.joints)[-400:]])
        assert np.abs(poses - [0.05, -0.02, 0.4]).max() < 2e-3, poses[-1]
        # 9. a configured path of another number of poses: its three lists in one (atomic) request
        code, out = _pkm(ros_processes, ["param", "set", "planner", "path.poses",
                                         "[0.1, 0.0, 0.45, 0.05, 0.0, 0.45, 0.1, 0.02, 0.5]",
                                         "path.durations", "[0.3, 0.3]", "path.holds", "[0.0, 0.1, 0.2]"])
        assert code == 0 and "Set parameter successful" in out, out
        code, out = _pkm(ros_processes, ["param", "set", "planner", "path.poses", "[0.1, 0.0, 0.45, 0.05, 0.0, 0.45]"])
        assert code == 1 and "change together" in out, out
    finally:
        probe.close()
        ros_processes.stop(launch, timeout=30.0)


def test_an_optimized_goal_from_a_slider_at_its_stroke_end_is_answered_and_succeeds(ros_processes, ros_domain,
                                                                                    tmp_path):
    """goals_3prrr in lockstep: pkm move with strategy fixed leaves chain 1's slider at its lower stroke
    end (inside the optimiser's stroke clearance, as a fixed goal after the gradient flow does); then
    an optimised goal, each from a fresh pkm move process.  Its goal request is answered (accepted)
    and it succeeds within the paper run's settled error; the sliders stay within the stroke."""
    tol_p, _ = _settled_error()
    lim = load_robot("3prrr").zeta_limits
    launch = _launch(ros_processes, tmp_path, "goals_3prrr", "--set", "simulator.effort_timeout=60.0")
    probe = _Probe(ros_domain)
    try:
        probe.matched(probe.goal_pub, "planner")
        code, out = _pkm(ros_processes, ["move", "0.10", "0.0", "0.45", "--strategy", "fixed",
                                         "--zeta", repr(float(lim[0, 0])), "0.0", "0.0"])
        assert code == 0 and "pkm move: succeeded" in out, out
        probe.diags.clear()
        code, out = _pkm(ros_processes, ["move", "0.03", "0.06", "0.55", "--strategy", "optimized"])
        assert "no answer" not in out, (out, probe.diags[-5:])
        assert code == 0 and "pkm move: succeeded" in out, (out, probe.diags[-5:])
        err_mm = float(re.search(r"final pose \(.*\), error ([0-9.]+) mm", out).group(1))
        assert err_mm * 1e-3 <= tol_p, out
        with probe.lock:
            Z = np.array([p for p, _, _ in probe.setpoints.values()])[:, 3:]  # the sliders' setpoints, m
        assert Z.size and np.all((Z >= lim[:, 0] - 1e-12) & (Z <= lim[:, 1] + 1e-12)), Z.min(axis=0)
    finally:
        probe.close()
        ros_processes.stop(launch, timeout=30.0)


# ----------------------------------------------------------------------------- 3RRR: a type-II crossing
def test_a_3rrr_goal_through_a_type2_singularity_is_rejected_with_its_time_and_margin(ros_context):
    """The planner node (3RRR, sliders locked) refuses the paper's move, which crosses det A = 0, saying
    when and with what margin, on /diagnostics; with allow_singular it takes it.  Truth: the planned
    pose at the time it names is singular (|det A|/(l3^3 h) from pkm_sim.kinematics near 0), and the
    crossing lies between the paper path's ends."""
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter

    from pkm_msgs.action import MoveTo
    from pkm_planner.ros.node import PlannerNode
    from pkm_sim import kinematics as K
    from pkm_sim.robot import PAPER_START

    over = [Parameter("robot", value="3rrr"), Parameter("strategy", value="none")]  # the paper path: at rest at t = 0
    planner = PlannerNode(context=ros_context, parameter_overrides=over)
    client_node = rclpy.create_node("client", context=ros_context, start_parameter_services=False)
    diags: list[str] = []
    client_node.create_subscription(DiagnosticArray, TOPICS["diagnostics"],
                                    lambda m: diags.extend(s.message for s in m.status), status_qos())
    client = ActionClient(client_node, MoveTo, "pkm/move_to")
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    for n in (planner, client_node):
        ex.add_node(n)

    def spin_until(cond, timeout=30.0):
        t0 = time.monotonic()
        while not cond():
            assert time.monotonic() - t0 < timeout
            ex.spin_once(timeout_sec=0.02)

    def send(**kw):
        f = client.send_goal_async(MoveTo.Goal(poses=[_pose_msg(*PAPER_END)], **kw))
        spin_until(f.done)
        return f.result()
    try:
        spin_until(client.server_is_ready)
        assert not send(label="through").accepted
        spin_until(lambda: any("goal 'through' rejected" in d for d in diags))
        why = next(d for d in diags if "goal 'through' rejected" in d)
        m = re.search(r"crosses a type-II singularity at t = ([0-9.]+) s .* \(([0-9.]+) at the nearest sample", why)
        assert m, why
        t_c, margin = float(m.group(1)), float(m.group(2))
        assert 0.0 < margin < 0.05, why
        # the planned pose there: the quintic from rest of the move the planner planned (duration from its limits)
        from pkm_planner.moves import MoveLimits, move_duration
        from pkm_planner.trajectory import quintic

        T = move_duration(np.array(PAPER_START), np.zeros(3), np.zeros(3), np.array(PAPER_END), MoveLimits())
        s = float(quintic(t_c / T)[0])
        X = np.array(PAPER_START) + s * (np.array(PAPER_END) - np.array(PAPER_START))
        robot = load_robot("3rrr")
        det = K.evaluate_grid(robot, X[None, :], np.zeros(3), (1, 1, 1)).det_A_normalized[0]
        assert abs(det) < 2e-3, (t_c, det)
        h = send(label="allowed", allow_singular=True)
        assert h.accepted
    finally:
        client.destroy()
        ex.shutdown()
        planner.destroy_node()
        client_node.destroy_node()


# ----------------------------------------------------------------------------- a planner of your own
def test_the_controller_follows_a_joint_trajectory_without_the_planner(ros_processes, ros_domain, tmp_path):
    """pkm launch --no-planner: no planner node; the controller holds the start, then follows a
    trajectory_msgs/JointTrajectory (the six actuators in another order) to its last point, which
    the measured joints reach; a setpoints message from a planner that appears is ignored with one
    clear word; a trajectory without an actuator is refused with the reason."""
    from pkm_sim import kinematics as K
    from pkm_sim.robot import JOINT_NAMES

    robot = load_robot("3prrr")
    pose, zeta = np.array([0.12, 0.02, 0.5]), np.array([0.02, -0.01, 0.0])
    theta = K.inverse_kinematics(robot, pose, zeta, (1, 1, 1))[0]
    target = dict(zip(ACTUATOR_NAMES, [*theta, *zeta]))
    launch = _launch(ros_processes, tmp_path, "goals_3prrr", "--no-planner", "--set", "simulator.effort_timeout=60.0")
    probe = _Probe(ros_domain)
    try:
        probe.matched(probe.traj_pub, "controller")
        probe.wait(lambda: len(probe.joints) > 200, what="states (the controller answering without a planner)")
        assert "planner" not in probe.node.get_node_names()
        names = list(reversed(ACTUATOR_NAMES))  # any order
        tr = JointTrajectory(joint_names=names)
        for t, frac, vel in ((0.3, 0.5, True), (0.6, 1.0, True)):
            js = probe.joints[-1][1]
            start = dict(zip(ACTUATOR_NAMES, [js[JOINT_NAMES.index(n)] for n in ACTUATOR_NAMES]))
            pt = JointTrajectoryPoint(positions=[start[n] + frac * (target[n] - start[n]) for n in names])
            if vel:
                pt.velocities = [0.0] * 6
            pt.time_from_start.sec, pt.time_from_start.nanosec = 0, int(t * 1e9)
            tr.points.append(pt)
        t_sent = probe.joints[-1][0]
        probe.traj_pub.publish(tr)
        probe.wait(lambda: probe.joints[-1][0] > t_sent + 1.5e9, what="1.5 s of sim time after the trajectory")
        js = probe.joints[-1][1]
        got = np.array([js[JOINT_NAMES.index(n)] for n in ACTUATOR_NAMES])
        assert np.abs(got - np.array([target[n] for n in ACTUATOR_NAMES])).max() < 2e-3, got
        # a second source: a planner's setpoints are ignored, said once
        sp_pub = probe.node.create_publisher(ActuatorSetpoints, TOPICS["setpoints"], control_qos(10))
        probe.matched(sp_pub, "controller")
        sp_pub.publish(ActuatorSetpoints(name=list(ACTUATOR_NAMES), position=[0.0] * 6, velocity=[0.0] * 6))
        probe.wait(lambda: any("setpoints from a planner on pkm/setpoints are ignored" in d for d in probe.diags),
                   what="the controller's word on a second source")
        bad = JointTrajectory(joint_names=names[:5], points=[JointTrajectoryPoint(positions=[0.0] * 5)])
        probe.traj_pub.publish(bad)
        probe.wait(lambda: any("JointTrajectory rejected: joint_names" in d for d in probe.diags), what="a refusal")
    finally:
        probe.close()
        ros_processes.stop(launch, timeout=30.0)
