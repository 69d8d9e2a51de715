"""Two node sets on one domain: a node refuses to start beside a live node of its fully qualified
name (one line: the name, the domain, how to run beside it; exit 2), ``pkm launch`` refuses before
it starts anything, a node that died is no duplicate (a respawn starts at once), a namespace runs
beside, and a recorder writes only its own set's messages (not those of a peer publishing on the
same topics).  Real processes and DDS; each test on a domain of its own.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState

from pkm_ros.interfaces import control_qos
from pkm_ros.stamps import stamp_ns
from pkm_ros.wait_set_loop import spin_node
from pkm_ros.wait_set_node import WaitSetNode
from pkm_ros.live_nodes import ANSWER_TIMEOUT_S, live_nodes
from pkm_tools.bag import Recorder, read_bag
from pkm_tools.launch import LaunchResult, launch

from ros_helpers import DT_NS

PKM = [sys.executable, "-m", "pkm_tools.cli"]
SIMULATOR = [sys.executable, "-m", "pkm_sim.ros.node", "--ros-args", "-p", "wait_for_subscribers:=false"]


def _wait_live(ctx, fqn: str, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not live_nodes(ctx, [fqn], wait_s=0.5):
        assert time.monotonic() - t0 < timeout, f"{fqn} did not come up"


@contextlib.contextmanager
def _full_wait():
    """Processes started within it wait the nodes' own discovery time (the suite shortens it)."""
    from pkm_ros.live_nodes import WAIT_ENV

    old = os.environ.pop(WAIT_ENV, None)
    try:
        yield
    finally:
        if old is not None:
            os.environ[WAIT_ENV] = old


def _errors(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if "ERROR" in ln or "Traceback" in ln or "pkm:" in ln]


def test_a_node_refuses_to_start_beside_a_live_node_of_its_name(ros_processes, ros_context, ros_domain):
    """``ros2 run``'s path (the node's main): a second /simulator exits 2 on one line; one in a
    namespace starts; once the first is killed with SIGKILL (its node still listed until its
    participant's lease runs out), a new /simulator starts at once."""
    first = ros_processes.start(SIMULATOR)
    _wait_live(ros_context, "/simulator")
    t0 = time.monotonic()
    with _full_wait():
        second = ros_processes.start(SIMULATOR)
    out, _ = second.communicate(timeout=120)
    text = out.decode(errors="replace")
    errors = _errors(text)
    assert second.returncode == 2 and len(errors) == 1, text
    for word in ("/simulator", f"ROS domain {ros_domain}", "namespace", "--domain-id", "ROS_DOMAIN_ID"):
        assert word in errors[0], errors[0]
    assert time.monotonic() - t0 < 60.0 and first.poll() is None
    beside = ros_processes.start(SIMULATOR + ["-r", "__ns:=/r2"])
    _wait_live(ros_context, "/r2/simulator")
    os.killpg(first.pid, signal.SIGKILL)
    first.wait(10.0)
    again = ros_processes.start(SIMULATOR)
    _wait_live(ros_context, "/simulator", timeout=60.0)  # a dead node is no duplicate
    assert again.poll() is None and beside.poll() is None


def test_a_listed_node_that_does_not_answer_is_no_duplicate(ros_processes, ros_context):
    """The check's second step: a node that is listed in the graph but does not answer (here a process
    stopped with SIGSTOP; a node killed on another host stays listed until its participant's lease
    runs out) is no live duplicate: a node of its name starts."""
    frozen = ros_processes.start(SIMULATOR)
    _wait_live(ros_context, "/simulator")
    lister = rclpy.create_node("lister", context=ros_context)
    try:
        t0 = time.monotonic()
        while ("simulator", "/") not in lister.get_node_names_and_namespaces():  # (its name may come after its services)
            assert time.monotonic() - t0 < 30.0
            time.sleep(0.02)
        os.killpg(frozen.pid, signal.SIGSTOP)
        time.sleep(1.0)
        assert ("simulator", "/") in lister.get_node_names_and_namespaces()
    finally:
        lister.destroy_node()
    try:
        t0 = time.monotonic()
        assert live_nodes(ros_context, ["/simulator"], wait_s=0.5) == []
        assert time.monotonic() - t0 < 0.5 + ANSWER_TIMEOUT_S + 5.0
        with _full_wait():  # (it sees the frozen node listed)
            new = ros_processes.start(SIMULATOR)
        t0 = time.monotonic()
        while new.poll() is None and not live_nodes(ros_context, ["/simulator"], wait_s=0.5):
            assert time.monotonic() - t0 < 60.0, "the new simulator did not come up"
        assert new.poll() is None
    finally:
        os.killpg(frozen.pid, signal.SIGKILL)
        frozen.wait(10.0)


def test_a_second_launch_on_the_domain_refuses_before_it_starts_anything(ros_processes, ros_domain, tmp_path):
    """Two terminals, one domain, no namespace: the second ``pkm launch --record`` exits 2 on one
    line naming the three nodes, starts no node and writes no bag; the first run is unaffected (its
    bag holds exactly one state, clock and effort message per step, as a run alone)."""
    status = LaunchResult()
    stop = threading.Event()
    box = {}
    bag1, bag2 = tmp_path / "d1", tmp_path / "d2"

    def run():
        box["r"] = launch("paper_3prrr", record=bag1, domain_id=ros_domain, log_dir=tmp_path / "logs1",
                          stop_event=stop, status=status, timeout=240.0, progress=lambda m: None,
                          overrides={"simulator": {"end_time": 0.0, "effort_timeout": 30.0}})

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        while status.steps < 50:
            assert time.monotonic() - t0 < 120.0 and th.is_alive(), status.message
            time.sleep(0.05)
        with _full_wait():
            second = ros_processes.start(PKM + ["launch", "--until", "0.3", "--record", str(bag2),
                                                "--log-dir", str(tmp_path / "logs2")])
        out, _ = second.communicate(timeout=120)
        text = out.decode(errors="replace")
        assert second.returncode == 2 and len(_errors(text)) == 1 and "started" not in text, text
        for word in ("/simulator", "/planner", "/controller", f"ROS domain {ros_domain}", "--namespace"):
            assert word in text, text
        assert not bag2.exists() and not (tmp_path / "logs2").exists()
    finally:
        stop.set()
        th.join(120.0)
    r = box["r"]
    assert r.interrupted and not r.failed and r.steps >= 50, r.message
    msgs = read_bag(bag1, ["/clock", "/joint_states", "/pkm/actuator_efforts"])
    grid = [k * DT_NS for k in range(r.steps + 1)]  # each state once, none of another set's
    assert [stamp_ns(m.clock) for _, m in msgs["/clock"]] == grid
    assert [stamp_ns(m.header.stamp) for _, m in msgs["/joint_states"]] == grid
    efforts = [stamp_ns(m.header.stamp) for _, m in msgs["/pkm/actuator_efforts"]]
    assert efforts in (grid[:-1], grid)  # (the answer to the last state, sent as the pause came, may be in)


def test_a_recorder_writes_only_its_own_sets_messages(ros_context, tmp_path):
    """A peer publishes on the set's topic: its messages are left out of the bag and counted,
    naming its node; every message of the set's own publisher is in the bag.  On an input of the
    set (goal_pose: a user's goals) every publisher's messages are recorded."""
    talker = rclpy.create_node("simulator", context=ros_context)
    intruder = rclpy.create_node("intruder", context=ros_context)
    rec_node = WaitSetNode("pkm_bag_record", fast_path=True, context=ros_context, start_parameter_services=False)
    rec = Recorder(tmp_path / "bag", {"/joint_states": "sensor_msgs/msg/JointState",
                                      "/goal_pose": "geometry_msgs/msg/PoseStamped"},
                   own_nodes=["/simulator", "/planner", "/controller"], open_topics=["/goal_pose"])
    rec.attach(rec_node)
    own = talker.create_publisher(JointState, "joint_states", control_qos(100))
    other = intruder.create_publisher(JointState, "joint_states", control_qos(100))
    goals = intruder.create_publisher(PoseStamped, "goal_pose", control_qos(100))
    done = threading.Event()
    th = threading.Thread(target=spin_node, args=(rec_node,), kwargs={"until": done.is_set}, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        while rec.matched()["/joint_states"] < 2 or rec.matched()["/goal_pose"] < 1:
            assert time.monotonic() - t0 < 30.0
            time.sleep(0.02)
        n = 200
        for i in range(n):
            own.publish(JointState(name=["own"], position=[float(i)]))
            other.publish(JointState(name=["foreign"], position=[float(i)]))
            if i % 20 == 0:
                goal = PoseStamped()
                goal.header.frame_id = f"goal {i}"
                goals.publish(goal)
            time.sleep(0.001)
        t0 = time.monotonic()
        while (rec.counts["/joint_states"] + rec.foreign["/joint_states"] < 2 * n
               or rec.counts["/goal_pose"] < n // 20) and time.monotonic() - t0 < 30.0:
            time.sleep(0.05)
    finally:
        done.set()
        th.join(10.0)
        rec.close()
        for node in (rec_node, talker, intruder):
            node.destroy_node()
    bag = read_bag(tmp_path / "bag")
    msgs = bag["/joint_states"]
    assert [m.name for _, m in msgs] == [["own"]] * n
    assert [m.position[0] for _, m in msgs] == [float(i) for i in range(n)]
    assert [m.header.frame_id for _, m in bag["/goal_pose"]] == [f"goal {i}" for i in range(0, n, 20)]
    assert rec.foreign == {"/joint_states": n, "/goal_pose": 0} and rec.foreign_nodes == {"/intruder"}
    assert "/intruder" in rec.left_out() and f"{n} messages" in rec.left_out()


def test_the_discovery_wait_is_checked(ros_domain):
    env = dict(os.environ, PKM_DISCOVERY_WAIT="soon")
    p = subprocess.run(SIMULATOR, capture_output=True, text=True, timeout=120, env=env)
    errors = _errors(p.stderr + p.stdout)
    assert p.returncode == 2 and len(errors) == 1 and "PKM_DISCOVERY_WAIT" in errors[0], p.stderr
