"""``pkm launch`` and its bags under faults: the launcher signalled or SIGKILLed, a node
killed under ``--respawn``, a recording cut by SIGKILL and truncated (``pkm bag reindex``),
a recording stopped by SIGINT, and ``pkm bag info`` on things that are not bags.

Real processes over real DDS, each test in its own domain (``ros_processes`` checks that
nothing is left behind).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

PKM = [sys.executable, "-m", "pkm_tools.cli"]


class Output:
    """The merged output of a process, collected by a thread (the pipe never fills)."""

    def __init__(self, p: subprocess.Popen) -> None:
        self.p = p
        self.lines: list[str] = []
        self._cv = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for raw in self.p.stdout:
            with self._cv:
                self.lines.append(raw.decode(errors="replace"))
                self._cv.notify_all()
        with self._cv:
            self.lines.append("")  # EOF marker
            self._cv.notify_all()

    def text(self) -> str:
        with self._cv:
            return "".join(self.lines)

    def wait_for(self, pred, timeout: float = 120.0) -> str:
        """The first line for which ``pred(line)`` holds."""
        t0 = time.monotonic()
        i = 0
        with self._cv:
            while True:
                while i < len(self.lines):
                    line = self.lines[i]
                    i += 1
                    if line == "" and i == len(self.lines) and self.p.poll() is not None:
                        raise AssertionError(f"process ended before the line was seen:\n{self.text()[-3000:]}")
                    if pred(line):
                        return line
                left = timeout - (time.monotonic() - t0)
                assert left > 0, f"line not seen within {timeout} s:\n{''.join(self.lines)[-3000:]}"
                self._cv.wait(min(left, 1.0))


def children(pid: int) -> set[int]:
    """Direct children of ``pid`` (over all its threads: a node is the child of the thread that forked it)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out |= {int(x) for x in (task / "children").read_text().split()}
        except OSError:
            pass
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_gone(pids, timeout: float = 30.0) -> set[int]:
    t0 = time.monotonic()
    left = {p for p in pids if alive(p)}
    while left and time.monotonic() - t0 < timeout:
        time.sleep(0.2)
        left = {p for p in left if alive(p)}
    return left


def with_logs(out: Output, log_dir: Path, n: int = 2000) -> str:
    """The launcher's last output and each node log's last lines: why a node did not stop."""
    parts = [out.text()[-n:]]
    for f in sorted(log_dir.glob("*.log")):
        text = f.read_text(errors="replace")
        dump = min((i for i in (text.find("Thread 0x"), text.find("Current thread 0x")) if i >= 0), default=-1)
        # a node stopped by SIGTERM in its clean-up wrote every thread's stack (faulthandler): all of it
        parts.append(f"---- {f.name}\n" + (text[max(0, dump - n):dump + 12000] if dump >= 0 else text[-n:]))
    return "\n".join(parts)


def start_launch(ros_processes, args) -> tuple[subprocess.Popen, Output]:
    p = ros_processes.start(PKM + ["launch"] + list(args))
    return p, Output(p)


def node_pids(p: subprocess.Popen, timeout: float = 60.0) -> set[int]:
    t0 = time.monotonic()
    while len(kids := children(p.pid)) < 3:
        assert time.monotonic() - t0 < timeout and p.poll() is None, kids
        time.sleep(0.1)
    return kids


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGKILL], ids=lambda s: s.name)
def test_launcher_signalled_stops_its_nodes(ros_processes, tmp_path, sig):
    """TERM and HUP stop the set as Ctrl-C does (clean exit, status 0); a SIGKILLed launcher's
    nodes get their parent-death signal and stop too."""
    p, out = start_launch(ros_processes, ["paper_3prrr", "--until", "100", "--log-dir", str(tmp_path / "logs")])
    out.wait_for(lambda line: "steps per wall s" in line)  # running (the stop handlers are in place)
    kids = node_pids(p)
    os.kill(p.pid, sig)
    p.wait(60.0)
    left = wait_gone(kids)
    assert not left, f"nodes {left} outlived the launcher ({sig.name}):\n{out.text()[-2000:]}"
    if sig != signal.SIGKILL:
        assert p.returncode == 0, with_logs(out, tmp_path / "logs")
        out.wait_for(lambda line: "pkm launch: stopped at t = " in line, timeout=10.0)


# ----------------------------------------------------------------------------- bags
def _pkm(*args, timeout=120.0):
    return subprocess.run(PKM + list(args), capture_output=True, text=True, timeout=timeout)


def _top_level(data: bytes):
    """(opcode, start, end) of each complete top-level MCAP record (the spec's framing: magic, then
    opcode u8, length u64, content)."""
    import struct

    assert data[:8] == b"\x89MCAP0\r\n"
    i, out = 8, []
    while i + 9 <= len(data):
        op = data[i]
        (n,) = struct.unpack_from("<Q", data, i + 1)
        if i + 9 + n > len(data):
            break
        out.append((op, i, i + 9 + n))
        i += 9 + n
    return out


def _indexed_counts(data: bytes):
    """[(chunk start, chunk end, messages)] from the Message Index records (0x07) that follow each
    chunk: u16 channel, u32 byte length, then 16 bytes per message (independent of the chunk body)."""
    import struct

    chunks = []
    for op, a, b in _top_level(data):
        if op == 0x06:
            chunks.append([a, b, 0])
        elif op == 0x07 and chunks:
            (n,) = struct.unpack_from("<I", data, a + 9 + 2)
            chunks[-1][2] += n // 16
    return [tuple(c) for c in chunks]


def _record_and_kill(ros_processes, tmp_path, min_bytes: int) -> Path:
    bag = tmp_path / "bag"
    p, out = start_launch(ros_processes, ["paper_3prrr", "--until", "100", "--record", str(bag),
                                          "--log-dir", str(tmp_path / "logs")])
    mcap = bag / "bag.mcap"
    t0 = time.monotonic()
    while not (mcap.exists() and mcap.stat().st_size >= min_bytes):
        assert time.monotonic() - t0 < 300 and p.poll() is None, out.text()[-2000:]
        time.sleep(0.2)
    kids = node_pids(p)
    os.kill(p.pid, signal.SIGKILL)
    p.wait(30.0)
    assert not wait_gone(kids)
    assert not (bag / "metadata.yaml").exists()
    return bag


def test_bag_info_on_what_is_not_a_bag_is_one_line(tmp_path):
    """Missing path, a file, a folder without a bag: exit 2; a damaged bag: exit 1 and the way out."""
    plain = tmp_path / "plain"
    plain.mkdir()
    (tmp_path / "file.txt").write_text("not a bag\n")
    cases = {tmp_path / "missing": (2, "no such bag folder"), tmp_path / "file.txt": (2, "not a bag folder"),
             plain: (2, "not a bag")}
    for path, (code, text) in cases.items():
        r = _pkm("bag", "info", str(path))
        assert r.returncode == code and r.stdout == "", (path, r)
        assert len(r.stderr.strip().splitlines()) == 1 and text in r.stderr, (path, r.stderr)


def test_bag_info_on_a_truncated_bag_points_at_reindex(ros_processes, tmp_path):
    bag = tmp_path / "bag"
    r = _pkm("launch", "paper_3prrr", "--until", "0.01", "--record", str(bag), "--log-dir", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stderr[-2000:]
    mcap = bag / "bag.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) * 2 // 3])  # metadata.yaml still there, the file cut
    r = _pkm("bag", "info", str(bag))
    assert r.returncode == 1 and r.stdout == "", r
    assert len(r.stderr.strip().splitlines()) == 1 and f"pkm bag reindex {bag}" in r.stderr, r.stderr
    (bag / "metadata.yaml").unlink()  # what a killed recorder leaves
    r = _pkm("bag", "info", str(bag))
    assert r.returncode == 1 and "no metadata.yaml" in r.stderr and f"pkm bag reindex {bag}" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_reindex_rebuilds_the_metadata_rosbags_wrote(ros_processes, tmp_path):
    """A complete bag whose metadata.yaml is deleted: reindex writes it again, equal to the writer's own."""
    import yaml

    from pkm_tools.bag import read_bag

    bag = tmp_path / "bag"
    r = _pkm("launch", "paper_3prrr", "--until", "0.01", "--record", str(bag), "--log-dir", str(tmp_path / "logs"))
    assert r.returncode == 0, r.stderr[-2000:]
    before = yaml.safe_load((bag / "metadata.yaml").read_text())
    msgs_before = read_bag(bag)
    (bag / "metadata.yaml").unlink()
    r = _pkm("bag", "reindex", str(bag))
    assert r.returncode == 0, r
    assert yaml.safe_load((bag / "metadata.yaml").read_text()) == before
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]  # nothing lost: no copy kept
    after = read_bag(bag)
    assert {t: [(ts, str(m)) for ts, m in v] for t, v in after.items()} == \
        {t: [(ts, str(m)) for ts, m in v] for t, v in msgs_before.items()}


def test_reindex_recovers_the_complete_chunks_of_a_killed_and_truncated_recording(ros_processes, tmp_path):
    from pkm_tools.bag import read_bag

    from ros_helpers import DT_NS

    bag = _record_and_kill(ros_processes, tmp_path, min_bytes=3 * 2**20 + 2**19)  # >= 3 chunks of 1 MiB
    mcap = bag / "bag.mcap"
    data = mcap.read_bytes()
    chunks = _indexed_counts(data)
    assert len(chunks) >= 3, chunks
    r = _pkm("bag", "info", str(bag))
    assert r.returncode == 1 and "pkm bag reindex" in r.stderr, r
    # cut at an arbitrary byte inside the third chunk: the first two survive
    cut = chunks[2][0] + 12_345
    mcap.write_bytes(data[:cut])
    expected = sum(n for a, b, n in chunks if b <= cut)
    assert expected == chunks[0][2] + chunks[1][2] > 0
    r = _pkm("bag", "reindex", str(bag))
    assert r.returncode == 0, r
    assert f"{expected} messages" in r.stdout and "2 chunks" in r.stdout, r.stdout
    assert (bag / "bag.mcap.orig").read_bytes() == data[:cut]  # the damaged original is kept
    r = _pkm("bag", "info", str(bag))
    assert r.returncode == 0 and f"Messages:          {expected}" in r.stdout, r
    msgs = read_bag(bag)  # every message deserializes
    assert sum(len(v) for v in msgs.values()) == expected
    clock = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs["/clock"]]
    assert clock == [k * DT_NS for k in range(len(clock))]  # every step from the first, none missing
    js = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/joint_states"]]
    # every joint state from the first, none missing (how far one topic runs ahead of another at a
    # chunk boundary depends on how the recorder's takes interleave the subscriptions: not checked)
    assert js and js == [k * DT_NS for k in range(len(js))]


def test_sigint_during_record_keeps_every_published_message_and_reports_the_bag(ros_processes, tmp_path):
    """Ctrl-C mid-run: the bag holds every state up to the simulator's last step (each answered
    effort's state too: the controller answered only what was published), and the step and
    message counts printed are the bag's."""
    import re

    from pkm_tools.bag import read_bag

    from ros_helpers import DT_NS

    bag = tmp_path / "bag"
    p, out = start_launch(ros_processes, ["paper_3prrr", "--until", "100", "--record", str(bag),
                                          "--log-dir", str(tmp_path / "logs")])
    out.wait_for(lambda line: re.search(r"t = \S+ s, [1-9]\d* steps", line) is not None)  # stepping
    time.sleep(1.0)
    os.kill(p.pid, signal.SIGINT)
    assert p.wait(120.0) == 0, with_logs(out, tmp_path / "logs")
    stopped = out.wait_for(lambda line: "pkm launch: stopped at t = " in line, timeout=10.0)
    printed_total = int(re.search(r"bag \S+: (\d+) messages", out.wait_for(lambda line: " messages" in line)).group(1))
    steps = int(re.search(r"after (\d+) steps", stopped).group(1))
    msgs = read_bag(bag)
    assert printed_total == sum(len(v) for v in msgs.values())

    def stamps(topic):
        return [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs[topic]]

    clock = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs["/clock"]]
    assert clock == [k * DT_NS for k in range(len(clock))]
    assert steps == len(clock) - 1 > 0, (steps, len(clock))  # the printed step is the bag's last
    for topic in ("/joint_states", "/pkm/end_effector_pose", "/pkm/kinematic_state"):
        assert sorted(set(stamps(topic))) == clock, topic
    answered = set(stamps("/pkm/actuator_efforts"))
    assert answered <= set(stamps("/joint_states")) and answered <= set(clock)
    assert set(clock[:-1]) <= answered  # the simulator stepped past each of these on its efforts


# ----------------------------------------------------------------------------- respawn
def _steps_probe(ros_context, namespace=""):
    """A function returning the simulator's step (pkm/get_simulation_state), or -1 if it does not answer within a minute."""
    import rclpy

    from pkm_msgs.srv import GetSimulationState

    node = rclpy.create_node("probe", context=ros_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    cli = node.create_client(GetSimulationState, "/pkm/get_simulation_state")

    def steps(timeout: float = 60.0) -> int:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:  # a loaded machine may miss one answer: ask again
            if cli.wait_for_service(timeout_sec=1.0):
                fut = cli.call_async(GetSimulationState.Request())
                ex.spin_until_future_complete(fut, timeout_sec=2.0)
                if fut.done() and fut.result() is not None:
                    return int(fut.result().step)
                cli.remove_pending_request(fut)
        return -1
    return steps


def _node_pid(launcher_pid: int, module: str) -> int:
    for pid in children(launcher_pid):
        try:
            if module in Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace"):
                return pid
        except OSError:
            pass
    return -1


def test_respawn_resumes_the_run_after_the_controller_and_the_planner_are_killed(ros_processes, ros_context, tmp_path):
    """``--respawn``: the killed controller, then the killed planner, are started again and the
    lockstep run completes to ``--until``; the launcher exits 0.  The respawn delay comes from the
    scenario's ``launcher`` section (which the nodes read as a parameter file and ignore)."""
    import re

    from pkm_tools.bag import read_bag
    from pkm_tools.launch import scenario_path

    from ros_helpers import DT_NS

    scen = tmp_path / "respawn.yaml"
    scen.write_text(scenario_path("paper_3prrr").read_text()
                    + "launcher:\n  ros__parameters:\n    respawn: []\n    respawn_delay: 0.2\n")
    n = 600
    bag = tmp_path / "bag"
    p, out = start_launch(ros_processes, [str(scen), "--respawn", "--until", str(n * DT_NS * 1e-9), "--record", str(bag),
                                          "--set", "simulator.effort_timeout=0.3", "--log-dir", str(tmp_path / "logs")])
    out.wait_for(lambda line: "respawning planner, controller after 0.2 s" in line)
    steps = _steps_probe(ros_context)
    for node, module, at in (("controller", "pkm_control.ros.node", 100),
                             ("planner", "pkm_planner.ros.node", 300)):
        t0 = time.monotonic()
        while steps() < at:
            assert time.monotonic() - t0 < 180 and p.poll() is None, out.text()[-2000:]
            time.sleep(0.05)
        old = _node_pid(p.pid, module)
        assert old > 0
        os.kill(old, signal.SIGKILL)
        k_killed = steps()
        assert 0 < k_killed < n, k_killed  # mid-run
        line = out.wait_for(lambda line, node=node: f"pkm launch: {node} respawned" in line)
        new = int(re.search(r"pid (\d+)", line).group(1))
        assert new != old and _node_pid(p.pid, module) == new
    assert p.wait(240.0) == 0, with_logs(out, tmp_path / "logs", 3000)
    out.wait_for(lambda line: f"finished at t = {n * DT_NS * 1e-9:.6f} s after {n} steps" in line, timeout=10.0)
    msgs = read_bag(bag, ["/clock", "/joint_states"])  # every step once, plus the states re-published while waiting
    clock = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in msgs["/clock"]]
    assert clock == sorted(clock) and sorted(set(clock)) == [k * DT_NS for k in range(n + 1)]
    assert len(clock) > n + 1  # the held state was re-published for the new controller
    js = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/joint_states"]}
    assert js == {k * DT_NS for k in range(n + 1)}


def test_launcher_section_and_respawn_options_are_checked(tmp_path):
    """ROS-free: the scenario's launcher section and --respawn; the simulator is refused with the reason."""
    from pkm_sim.errors import ConfigError
    from pkm_tools.launch import read_launcher_options, respawn_set, scenario_path

    assert read_launcher_options(scenario_path("paper_3prrr")).respawn == ()
    f = tmp_path / "s.yaml"
    f.write_text("launcher:\n  ros__parameters:\n    respawn: [controller]\n    respawn_delay: 2.5\n")
    o = read_launcher_options(f)
    assert o.respawn == ("controller",) and o.respawn_delay == 2.5
    assert respawn_set(["all"]) == ("planner", "controller")
    for text, needle in (("respawn: [simulator]", "cannot be respawned"), ("respawn: [ctrl]", "no node 'ctrl'"),
                         ("respawn_delay: -1", "respawn_delay: -1"), ("respwn: [planner]", "respwn: unknown key")):
        f.write_text(f"launcher:\n  ros__parameters:\n    {text}\n")
        with pytest.raises(ConfigError, match=needle):
            read_launcher_options(f)
    r = _pkm("launch", "--respawn", "simulator", timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "simulator cannot be respawned" in r.stderr
