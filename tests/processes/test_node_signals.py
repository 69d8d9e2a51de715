"""How a node process (``pkm_ros.node_main.run_node_main``) answers SIGINT and SIGTERM.

Real processes with real rclpy.  The node factories below stand in for a node's constructor
at the moment a stop arrives: built halfway (a publisher made, another to come) or stuck in
its clean-up.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

# make_node: signals its own process, runs Python until the stop is seen (with rclpy's own
# handlers on, they shut the context down from a thread and end this loop), then builds on:
# with the context gone, create_publisher raised RCLError and the node exited 1
BUILDING = textwrap.dedent("""
    import os, signal, sys, time
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64
    from pkm_ros.node_main import run_node_main

    def make_node(fast_path):
        node = Node("signal_probe")
        node.create_publisher(Float64, "probe_a", 10)
        os.kill(os.getpid(), getattr(signal, sys.argv[1]))
        t0 = time.monotonic()
        while rclpy.ok() and time.monotonic() - t0 < 10.0:
            pass
        node.create_publisher(Float64, "probe_b", 10)
        print("BUILT", flush=True)
        return node

    raise SystemExit(run_node_main(make_node, []))
""")

# a node whose destroy_node never returns (SIGINT starts its clean-up)
STUCK = textwrap.dedent("""
    import time
    from rclpy.node import Node
    from pkm_ros.node_main import run_node_main

    class Stuck(Node):
        def __init__(self):
            super().__init__("stuck_probe")
            print("UP", flush=True)

        def destroy_node(self):
            print("CLEAN-UP", flush=True)
            time.sleep(60.0)

    raise SystemExit(run_node_main(lambda fast_path: Stuck(), []))
""")


# a node that says when it is built
PLAIN = textwrap.dedent("""
    from rclpy.node import Node
    from pkm_ros.node_main import run_node_main

    def make_node(fast_path):
        print("BUILT", flush=True)
        return Node("plain_probe")

    raise SystemExit(run_node_main(make_node, []))
""")


def _run(script: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True, text=True,
                            env=None if env is None else {**os.environ, **env})


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_stop_while_the_node_is_built_exits_cleanly(ros_domain, sig):
    """The stop ends the construction at once (no further rcl call on a dead context) and the
    process exits with status 0 and no traceback."""
    p = _run(BUILDING, sig)
    out, _ = p.communicate(timeout=60.0)
    assert p.returncode == 0, out
    assert "BUILT" not in out and "Traceback" not in out, out


def test_sigterm_ends_a_stuck_clean_up_and_says_where_it_was(ros_domain):
    """A second SIGINT is ignored during the clean-up; SIGTERM ends the process (signal
    status) after writing each thread's stack, the stuck call among them."""
    p = _run(STUCK)
    assert "UP" in p.stdout.readline()
    time.sleep(1.0)  # spinning
    p.send_signal(signal.SIGINT)
    line = p.stdout.readline()
    assert "CLEAN-UP" in line, line
    p.send_signal(signal.SIGINT)  # ignored
    time.sleep(0.5)
    assert p.poll() is None
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=10.0)
    assert p.returncode == -signal.SIGTERM, out
    assert "in destroy_node" in out and "Current thread" in out, out


def test_a_node_whose_launcher_is_gone_stops_before_it_is_built(ros_domain):
    """PKM_LAUNCHER_PID names a process that is not the node's parent (the launcher died before
    the node armed its parent-death signal): the node sends itself that signal and stops at
    once, status 0, no traceback."""
    from pkm_ros.parent_death import ENV_VAR

    p = _run(PLAIN, env={ENV_VAR: "1"})
    out, _ = p.communicate(timeout=60.0)
    assert p.returncode == 0, out
    assert "BUILT" not in out and "Traceback" not in out, out
