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

PKM = [sys.executable, "-m", "pkm_sim.tools.cli"]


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
        assert p.returncode == 0, out.text()[-2000:]
        out.wait_for(lambda line: "pkm launch: stopped at t = " in line, timeout=10.0)
