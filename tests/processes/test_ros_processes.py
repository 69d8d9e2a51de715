"""The node set as processes (``pkm launch``), bags read back with rosbags, and faults:
a controller killed and restarted mid-run in lockstep and in realtime, bad requests
through the ``pkm`` tools.  Each test has its own ROS domain and leaves no process behind
(the ``ros_processes`` fixture checks).
"""
from __future__ import annotations

import re
import signal
import subprocess
import threading
import time

import numpy as np
import yaml

from pkm_ros.stamps import stamp_ns
from pkm_sim.ros.parameters import MAX_EFFORT_AGE_PERIODS
from pkm_tools.bag import default_topics, read_bag
from pkm_tools.launch import LaunchResult, launch, node_command, scenario_path

from ros_helpers import DT_NS, PKM, bag_plain as _plain, core_run, run_pkm as _run



def _scripted_topics(ns: str = "") -> set[str]:
    """The topics with messages in a bag of a scripted run: all of the node set's but the commands'."""
    from pkm_ros.interfaces import COMMAND_TOPICS, TOPICS
    from pkm_ros.names import resolve_topic

    return set(default_topics(namespace=ns)) - {resolve_topic(TOPICS[k], ns) for k in COMMAND_TOPICS}


def test_launch_records_a_complete_bag(ros_processes, tmp_path):
    n = 150
    bag = tmp_path / "bag"
    # effort_timeout 30 s: on a loaded machine the first answer can take longer than the default
    # 0.5 s, and the simulator then re-publishes the state it waits on (a second t = 0 in the bag,
    # as the protocol wants); here every topic must hold exactly one message per step
    _, out = _run(ros_processes, ["launch", "paper_3prrr", "--record", str(bag), "--until", str(n * DT_NS * 1e-9),
                                  "--log-dir", str(tmp_path / "logs"), "--set", "simulator.effort_timeout=30.0"])
    assert "finished at t = 0.030000 s after 150 steps" in out, out
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    msgs = read_bag(bag)  # every message deserializes with the definitions stored in the bag's typestore
    assert set(msgs) == _scripted_topics(), _scripted_topics() ^ set(msgs)
    grid = [k * DT_NS for k in range(n + 1)]

    def stamps(topic):
        return [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs[topic]]

    # one state, pose, kinematic state, effort and controller state per simulated step, no more
    for topic in ("/joint_states", "/pkm/end_effector_pose", "/pkm/kinematic_state", "/pkm/actuator_efforts",
                  "/pkm/controller_state"):
        assert stamps(topic) == grid, topic
    assert [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs["/clock"]] == grid
    sp = stamps("/pkm/setpoints")
    assert sp == sorted(sp) and set(grid) <= set(sp) and len(sp) == len(set(sp))
    assert stamps("/pkm/planned_pose") == sp
    assert len(msgs["/pkm/markers"]) == 1 + int(n * DT_NS * 1e-9 * 30.0)
    w = msgs["/pkm/disturbance"][0][1]
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z) == (0.0, 0.0, 0.2)  # the scenario's torque
    # bag time is sim time (the latest /clock when received; the state is sent just before its clock)
    assert msgs["/joint_states"][-1][0] in ((n - 1) * DT_NS, n * DT_NS)
    assert msgs["/clock"][-1][0] == n * DT_NS
    # the physics through three processes and DDS equals the ROS-free loop, bit for bit
    ref = core_run(n, ((0, n, (0.0, 0.0, 0.2)),))
    for (_, m), s in zip(msgs["/joint_states"], grid):
        np.testing.assert_array_equal(np.array(m.position), ref[s][:9])
    assert all(len(m.name) == 9 for _, m in msgs["/joint_states"])
    assert all(np.all(np.isfinite(m.effort)) for _, m in msgs["/pkm/actuator_efforts"])
    info = subprocess.run(PKM + ["bag", "info", str(bag)], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0 and "Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count: 151" in info.stdout


class _SimState:
    """``with _SimState(domain) as steps: steps()``: the simulator's step count, from its
    ``pkm/get_simulation_state`` service, asked anew at each call."""

    def __init__(self, domain):
        import rclpy

        from pkm_msgs.srv import GetSimulationState

        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, domain_id=domain)
        self._node = rclpy.create_node("sim_state", context=self._ctx, start_parameter_services=False)
        self._cli = self._node.create_client(GetSimulationState, "/pkm/get_simulation_state")
        self._req = GetSimulationState.Request()
        self._ex = rclpy.executors.SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self._node)

    def __enter__(self):
        t0 = time.monotonic()
        while not self._cli.service_is_ready():
            assert time.monotonic() - t0 < 30.0, "no pkm/get_simulation_state"
            self._ex.spin_once(timeout_sec=0.05)
        return self

    def __call__(self) -> int:
        from pkm_ros.service_call import first_answer

        r = first_answer(self._cli, self._req, 10.0, 1.0, lambda: self._ex.spin_once(timeout_sec=0.02))
        assert r is not None, "pkm/get_simulation_state did not answer"
        return int(r.step)

    def __exit__(self, *exc):
        import rclpy

        self._ex.shutdown()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)


class _Launch:
    """``launch`` in a thread, with its processes and live status reachable from the test."""

    def __init__(self, scenario, domain, tmp_path, until, overrides=None):
        self.status = LaunchResult()
        self.procs = None
        self.stop = threading.Event()
        self.bag = tmp_path / "bag"
        self.scenario = scenario_path(scenario)
        self.overrides = overrides or {}
        started = threading.Event()

        def on_started(procs):
            self.procs = procs
            started.set()

        def run():
            try:
                self.result = launch(scenario, record=self.bag, until=until, overrides=self.overrides,
                                     domain_id=domain, log_dir=tmp_path / "logs", stop_event=self.stop,
                                     on_started=on_started, status=self.status, supervise_processes=False,
                                     timeout=240.0, progress=lambda m: None)
            finally:
                started.set()

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()
        assert started.wait(60.0)
        assert self.procs is not None

    def wait_steps(self, k, timeout=120.0):
        t0 = time.monotonic()
        while self.status.steps < k:
            assert time.monotonic() - t0 < timeout, f"stuck at {self.status.steps} steps"
            assert self.thread.is_alive(), self.status.message
            time.sleep(0.05)

    def kill(self, name):
        p = self.procs.procs[name]
        import os

        os.killpg(p.pid, signal.SIGKILL)
        p.wait(10.0)

    def restart(self, name):
        ov = dict(self.overrides.get(name, {}))
        ov.setdefault("qos_depth", 20000)
        self.procs.start(name, node_command(name, self.scenario, ov))

    def join(self, timeout=180.0):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "launch did not finish"
        return self.result

    def diagnostics(self):
        return [s.message for _, d in read_bag(self.bag, ["/diagnostics"]).get("/diagnostics", []) for s in d.status]


def test_controller_killed_and_restarted_in_lockstep(ros_processes, ros_domain, tmp_path):
    n = 300
    L = _Launch("paper_3prrr", ros_domain, tmp_path, until=n * DT_NS * 1e-9,
                overrides={"simulator": {"effort_timeout": 0.3}})
    try:
        L.wait_steps(100)
        L.kill("controller")
        # the simulator's own step count, asked now (the launcher's status is polled, and may be stale):
        # once the killed controller's last answer is in, it does not move while the controller is gone
        with _SimState(ros_domain) as sim_state:
            held = [sim_state() for _ in range(2)]
            while held[-1] != held[-2]:  # (an answer sent just before the kill may still come)
                held.append(sim_state())
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.2:
                assert sim_state() == held[-1], "lockstep must wait while the controller is gone"
                time.sleep(0.1)
        assert L.procs.alive()["simulator"] and L.procs.alive()["planner"]
        L.restart("controller")
        r = L.join()
    finally:
        L.stop.set()
    assert r.finished and r.steps == n, r.message
    msgs = read_bag(L.bag, ["/joint_states", "/pkm/actuator_efforts"])
    js = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/joint_states"]]
    assert sorted(set(js)) == [k * DT_NS for k in range(n + 1)]  # every step once, plus re-published waits
    assert len(js) > n + 1  # the held state was re-published for the new controller
    assert all(np.all(np.isfinite(m.position)) for _, m in msgs["/joint_states"])
    diag = L.diagnostics()
    assert any("lockstep: no efforts" in m for m in diag), diag
    assert any("loop resumed" in m for m in diag), diag


def test_controller_killed_in_realtime_holds_then_zeroes_efforts(ros_processes, ros_domain, tmp_path):
    """Realtime: the robot holds its start pose against a small constant force (2 mN: small enough
    that the unactuated drift during a slow restart stays far from the workspace edge); the controller
    is killed: the simulator keeps stepping with the last efforts while they are current (a few
    periods), then with zero efforts, says so after the timeout, and takes the restarted
    controller's efforts again."""
    start = [0.150, 0.000, 0.4363323129985824]
    L = _Launch("realtime_1khz", ros_domain, tmp_path, until=100.0,
                overrides={"simulator": {"effort_timeout": 0.1, "disturbance.wrench": [0.002, 0.0, 0.0]},
                           "planner": {"path.poses": start + start, "path.durations": [0.3],
                                       "path.holds": [0.0, 100.0]}})
    def wait_status(text, timeout=60.0):
        t0 = time.monotonic()
        while text not in L.status.sim_status:
            assert time.monotonic() - t0 < timeout, L.status.sim_status
            assert L.thread.is_alive(), L.status.message
            time.sleep(0.02)

    try:
        L.wait_steps(300)
        t0 = time.monotonic()
        while "applying zero" in L.status.sim_status:  # efforts flowing (not the start-up wait)
            assert time.monotonic() - t0 < 60.0
            time.sleep(0.02)
        L.kill("controller")
        wait_status("applying zero efforts")  # after effort_timeout of wall time, however slow the machine
        assert L.procs.alive()["simulator"]
        L.wait_steps(L.status.steps + 100)
        L.restart("controller")
        wait_status("loop resumed")
        L.wait_steps(L.status.steps + 300)
    finally:
        L.stop.set()
    r = L.join(60.0)
    assert r.interrupted and not r.finished, r.sim_status
    diag = L.diagnostics()
    i_zero = next(i for i, m in enumerate(diag) if "applying zero efforts" in m)
    assert any("loop resumed" in m for m in diag[i_zero:]), diag
    msgs = read_bag(L.bag, ["/joint_states", "/pkm/actuator_efforts"])
    applied = [np.array(m.effort)[[1, 4, 7, 0, 3, 6]] for _, m in msgs["/joint_states"]]  # actuator order
    assert all(np.all(np.isfinite(e)) for e in applied)
    zero = np.array([np.all(e == 0.0) for e in applied])
    # the longest run of states stepped under exactly zero efforts: the controller's outage
    runs, i = [], 0
    while i < len(zero):
        if zero[i]:
            j = i
            while j < len(zero) and zero[j]:
                j += 1
            runs.append((j - i, i, j))
            i = j
        else:
            i += 1
    first = int(np.argmin(zero))  # the controller's first efforts (before them the start-up run)
    length, z0, z1 = max(r for r in runs if r[1] > first)
    # zero efforts (stale, then timed out) until the controller is back: at least from the simulator's
    # "applying zero efforts" to its "loop resumed" (the run's own diagnostics, stamped with sim time)
    said = [(stamp_ns(d.header.stamp), s.message) for _, d in read_bag(L.bag, ["/diagnostics"])["/diagnostics"]
            for s in d.status]
    t_zero = next(t for t, m in said if "applying zero efforts" in m)
    t_back = next(t for t, m in said if "loop resumed" in m and t > t_zero)
    stamps = [stamp_ns(m.header.stamp) for _, m in msgs["/joint_states"]]
    period = stamps[z0] - stamps[z0 - 1]  # (the scenario's control period)
    assert stamps[z0 - 1] <= t_zero and stamps[z1] >= t_back and length >= (t_back - t_zero) // period, (
        runs, t_zero, t_back)
    # before it, the last efforts the controller sent were held (the same values over several
    # periods; the bag may lack the very last effort messages of the killed process)
    before = applied[z0 - 1]
    assert np.any(before != 0.0)
    hold = 0
    while z0 - 1 - hold >= 0 and np.array_equal(applied[z0 - 1 - hold], before):
        hold += 1
    # held while current: the effort_max_age rule (the answer to a state more than 3 periods back
    # is stale), not a count of periods (that depends on how late the last answer came: 1 in CI)
    # joint_states at t_k carry the efforts applied from t_(k-1), held while t_(k-1) minus the state
    # they answer is at most max_age periods: held over at most max_age + 1 states, then zero
    assert 1 <= hold <= MAX_EFFORT_AGE_PERIODS + 1, hold
    answered = [stamp_ns(m.header.stamp) for _, m in msgs["/pkm/actuator_efforts"] if np.array_equal(m.effort, before)]
    if answered:  # the answer itself is in the bag (it may not be: the killed process's very last message)
        last_held = (stamps[z0 - 1] - answered[-1]) / (stamps[z0] - stamps[z0 - 1])
        assert MAX_EFFORT_AGE_PERIODS < last_held <= MAX_EFFORT_AGE_PERIODS + 1, (hold, last_held)
    # after it, the restarted controller's efforts are applied again: on most of the states that
    # follow (a stall of the new process longer than the timeout would zero some again: allowed)
    after = [bool(np.any(e != 0.0)) for e in applied[z1:]]
    assert sum(after) > len(after) / 2, (sum(after), len(after))
    # and bring the robot back from where it drifted (late answers to old states, applied as they
    # came, were a loop delay that threw the links several rad through singular poses; a hold of
    # a few periods on a loaded machine may overshoot by some tenths of a radian)
    pos = [np.array(m.position)[[1, 4, 7, 0, 3, 6]] for _, m in msgs["/joint_states"]]
    dev = np.array([np.max(np.abs(p - pos[0])) for p in pos])  # rad / m from the held start
    assert np.max(dev[z1:]) <= dev[z1] + 0.5, (dev[z1], np.max(dev[z1:]))
    assert dev[-1] < 0.5 * dev[z1] + 0.01, (dev[z1], dev[-1])


def test_pkm_tools_against_running_processes(ros_processes, ros_domain, tmp_path):
    """topic list/echo/hz, disturb, param and sim through the ``pkm`` tools against the node
    processes; bad requests are rejected with reasons."""
    # no end_time: the faster the loop, the sooner 1.2 s of sim time would end before the tools
    # (eight processes in DDS discovery at once) get to it
    L = _Launch("paper_3prrr", ros_domain, tmp_path, until=None, overrides={"simulator": {"end_time": 0.0}})
    try:
        L.wait_steps(20)
        unreachable = "[0.15, 0.0, 0.44, 0.9, 0.0, 0.5]"
        # two waves of tools side by side (each spends most of its time in DDS discovery; all
        # eight at once beside the loop at full speed starved discovery on 2 cores)
        waves = [{"list": ["topic", "list", "-t", "--wait", "4.0"],
                  "echo": ["topic", "echo", "/pkm/kinematic_state", "-n", "2"],
                  "hz": ["topic", "hz", "/clock", "--duration", "5.0", "--wait", "30.0"]},
                 {"nan": ["disturb", "--mz", "nan"],
                  "fz": ["disturb", "--fz", "1.0"],
                  "ok": ["disturb", "--mz", "0.2", "--duration", "0.01"],
                  "zero": ["disturb", "--mz", "0.1", "--start", "0", "--duration", "0.01"],  # 0: now
                  "past": ["disturb", "--mz", "0.1", "--start", "0.0001", "--duration", "0.0001"],
                  "goal": ["param", "set", "planner", "path.poses", unreachable],
                  "gain": ["param", "set", "controller", "rotary.p", "-3.0"]}]
        out = {}
        for calls in waves:
            procs = {k: ros_processes.start(PKM + v) for k, v in calls.items()}
            for k, p in procs.items():
                o, _ = p.communicate(timeout=120)
                out[k] = (p.returncode, o.decode(errors="replace"))
        code, text = out["list"]
        assert code == 0
        for t in ("/joint_states [sensor_msgs/msg/JointState]", "/pkm/setpoints [pkm_msgs/msg/ActuatorSetpoints]",
                  "/pkm/kinematic_state [pkm_msgs/msg/KinematicState]", "/clock [rosgraph_msgs/msg/Clock]"):
            assert t in text, text
        code, text = out["echo"]
        docs = [d for d in yaml.safe_load_all(text) if d]
        assert code == 0 and len(docs) == 2 and docs[0]["type2_margin"] > 0.5, text
        code, text = out["hz"]
        rates = [tuple(float(x) for x in m) for m in
                 re.findall(r"/clock: ([\d.]+) msgs per wall s over (\d+) msgs, ([\d.]+) per sim s", text)]
        assert code == 0 and rates, text
        for wall, n, sim in rates:  # /clock comes once per control period: 1/control_period per sim s
            assert n >= 2 and abs(sim * DT_NS * 1e-9 - 1.0) < 0.01, text
            assert wall >= (n - 1) / 1.5, text  # n messages within one report's ~1 s
        for k, word in (("nan", "finite"), ("fz", "planar")):  # refused before sending
            code, text = out[k]
            assert code == 2 and "success" not in text and word in text, text
        assert out["ok"][0] == 0 and "success: True" in out["ok"][1]
        for k in ("ok", "zero"):  # scheduled at the sim time the request came, not at t = 0, long past
            start = float(re.search(r"from t = ([\d.e+-]+) s", out[k][1]).group(1))
            assert out[k][0] == 0 and start >= 20 * DT_NS * 1e-9, out[k]
        code, text = out["past"]
        assert code == 1 and "success: False" in text and "before the current sim time" in text, text
        code, text = out["goal"]
        assert code == 1 and "unreachable" in text, text
        code, text = out["gain"]
        assert code == 1 and "failed" in text, text
        _run(ros_processes, ["sim", "pause"])
        st = yaml.safe_load(_run(ros_processes, ["sim", "state"])[1])
        assert st["state"] == "paused" and st["mode"] == "lockstep" and st["step"] > 20
        assert all(L.procs.alive().values())
    finally:
        L.stop.set()
        L.thread.join(60.0)


def _stamp(m):
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def test_two_robots_in_two_namespaces_share_a_domain(ros_processes, tmp_path):
    """Two node sets in /r1 and /r2 in one domain at once (lockstep, each recording its own bag),
    addressed by the pkm tools with --namespace; each bag holds only its own robot's topics and
    messages and equals a run of the same scenario alone in the domain, message for message.
    r2 pushes with another disturbance, so messages that crossed over would differ."""
    n = 250  # 0.05 s of sim time
    until = f"{n * DT_NS * 1e-9:.6f}"
    runs = {"r1": [], "r2": ["--set", "simulator.disturbance.wrench=[0.5,0.0,0.0]"]}
    # wall-time effort timeout out of the way: on a loaded machine a re-published state would add messages
    common = ["--until", until, "--set", "simulator.effort_timeout=60.0"]
    bags = {ns: tmp_path / f"bag_{ns}" for ns in runs}
    procs = {ns: ros_processes.start(PKM + ["launch", "paper_3prrr", "--namespace", ns, "--record", str(bags[ns]),
                                            "--log-dir", str(tmp_path / f"logs_{ns}"), "--keep-running"]
                                     + common + extra)
             for ns, extra in runs.items()}
    try:
        for ns in runs:  # pkm sim state --namespace: each set reaches its own end
            t0 = time.monotonic()
            while True:
                code, text = _run(ros_processes, ["sim", "state", "--namespace", ns], check=False)
                st = yaml.safe_load(text) if code == 0 else None
                if isinstance(st, dict) and st.get("step") == n:  # end_time: it steps no further
                    break
                assert all(p.poll() is None for p in procs.values()), {k: p.poll() for k, p in procs.items()}
                assert time.monotonic() - t0 < 240.0, text
                time.sleep(0.5)
        _, text = _run(ros_processes, ["topic", "list", "--namespace", "r1", "--wait", "3.0"])
        listed = set(text.split())
        assert {"/r1/clock", "/r1/joint_states", "/r1/pkm/kinematic_state", "/r1/pkm/setpoints"} <= listed, text
        assert all(t.startswith("/r1/") for t in listed), text
        for ns, fx in (("r1", 0.0), ("r2", 0.5)):  # the node names resolve under the namespace
            _, text = _run(ros_processes, ["param", "get", "--namespace", ns, "simulator", "disturbance.wrench"])
            assert yaml.safe_load(text[text.index("["):text.rindex("]") + 1])[0] == fx, text  # array('d', [...])
    finally:
        for p in procs.values():  # Ctrl-C: the launch stops its nodes and closes the bag
            ros_processes.stop(p, timeout=30.0)
    for ns, p in procs.items():
        assert p.returncode in (0, -2, 130), (ns, p.returncode, p.stdout.read().decode(errors="replace")[-3000:])
    alone = {}
    for ns, extra in runs.items():  # the same scenarios, one at a time, no namespace
        alone[ns] = tmp_path / f"alone_{ns}"
        _, out = _run(ros_processes, ["launch", "paper_3prrr", "--record", str(alone[ns]),
                                      "--log-dir", str(tmp_path / f"logs_alone_{ns}")] + common + extra)
        assert f"finished at t = {until} s after {n} steps" in out, out
    grid = [k * DT_NS for k in range(n + 1)]
    for ns in runs:
        msgs, ref = read_bag(bags[ns]), read_bag(alone[ns])
        assert set(msgs) == _scripted_topics(ns), set(msgs) ^ _scripted_topics(ns)
        assert all(t.startswith(f"/{ns}/") for t in msgs), sorted(msgs)  # its clock and diagnostics too
        assert set(ref) == _scripted_topics()
        # only its own nodes' diagnostics (the status names are the nodes' full names)
        assert {s.name for _, d in msgs[f"/{ns}/diagnostics"] for s in d.status} <= {
            f"/{ns}/simulator", f"/{ns}/planner", f"/{ns}/controller"}
        assert [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs[f"/{ns}/clock"]] == grid
        for topic in ref:
            if topic == "/diagnostics":  # wall-clock stamps and timing texts
                continue
            mine = [m for _, m in msgs[f"/{ns}{topic}"]]
            theirs = [m for _, m in ref[topic]]
            if topic in ("/pkm/setpoints", "/pkm/planned_pose"):  # published ahead: compare what the loop used
                mine = [m for m in mine if _stamp(m) <= grid[-1]]
                theirs = [m for m in theirs if _stamp(m) <= grid[-1]]
                assert [_stamp(m) for m in mine] == grid, topic
            assert len(mine) == len(theirs) and mine, (topic, len(mine), len(theirs))
            for a, b in zip(mine, theirs):
                assert _plain(a) == _plain(b), topic  # bit for bit (lockstep is deterministic)
        assert [_stamp(m) for _, m in msgs[f"/{ns}/joint_states"]] == grid
    # and the two robots did differ (r2 pushed with 0.5 N): crossed messages would have shown
    js = {ns: np.array([m.position for _, m in read_bag(bags[ns], [f"/{ns}/joint_states"])[f"/{ns}/joint_states"]])
          for ns in runs}
    assert np.max(np.abs(js["r1"][-1] - js["r2"][-1])) > 1e-6
