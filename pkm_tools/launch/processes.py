"""The node processes of a launch: each in its own process group, started from one long-lived
thread, stopped by the kernel if the launcher dies, and stopped cleanly (SIGINT, then SIGTERM,
then SIGKILL) at the end."""
from __future__ import annotations

import os
import queue
import signal
import subprocess
import threading
from pathlib import Path
from typing import Any, Sequence

__all__ = ["STOP_SIGNALS", "stop_process_group", "ProcessSpawner", "NodeProcesses"]


#: Signals on which a launch stops its node set cleanly (SIGINT: Ctrl-C; SIGTERM: kill; SIGHUP: terminal closed).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def stop_process_group(p: subprocess.Popen, steps: Sequence[tuple[int, float]]) -> int | None:
    """Signal the process group of ``p`` with each (signal, s to wait) of ``steps`` in turn
    until it has exited; its return code (None if it outlived every step)."""
    for sig, wait in steps:
        if p.poll() is not None:
            break
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            break
        try:
            p.wait(wait)
        except subprocess.TimeoutExpired:
            continue
    return p.poll()


class ProcessSpawner:
    """Starts processes from one thread that lives until :meth:`close`.

    A node arms its parent-death signal (:mod:`pkm_ros.parent_death`) against the thread that
    forked it: started from a short-lived thread (the launch's supervisor, a test's thread) it
    would be stopped when that thread ends, not when the launcher does.
    """

    def __init__(self) -> None:
        self._jobs: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="pkm-launch-spawner", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            args, kwargs, box, done = job
            try:
                box.append(subprocess.Popen(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                box.append(exc)
            done.set()

    def popen(self, *args: Any, **kwargs: Any) -> subprocess.Popen:
        box: list[Any] = []
        done = threading.Event()
        self._jobs.put((args, kwargs, box, done))
        done.wait()
        if isinstance(box[0], BaseException):
            raise box[0]
        return box[0]

    def close(self) -> None:
        self._jobs.put(None)


class NodeProcesses:
    """The node processes of a launch; each in its own process group (clean shutdown), each
    stopped by the kernel if the launcher dies (:mod:`pkm_ros.parent_death`)."""

    def __init__(self, env: dict[str, str], log_dir: Path | None = None, echo: bool = True) -> None:
        from pkm_ros.live_nodes import NAMES_CHECKED_ENV
        from pkm_ros.parent_death import ENV_VAR

        self.env = dict(env)
        self.env[ENV_VAR] = str(os.getpid())
        self.env[NAMES_CHECKED_ENV] = "1"  # the launch checks the names before it starts any
        self.log_dir = log_dir
        self.echo = echo
        self.procs: dict[str, subprocess.Popen] = {}
        self.commands: dict[str, list[str]] = {}
        self._logs: list[Any] = []
        self._spawner = ProcessSpawner()
        #: {node name: CPUs} each started process is pinned to (:mod:`.cpu_layout`); {} = the OS places them
        self.cpus: dict[str, frozenset[int]] = {}

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            out = open(self.log_dir / f"{name}.log", "ab")
            self._logs.append(out)
            stdout, stderr = out, subprocess.STDOUT
        elif self.echo:
            stdout, stderr = None, None
        else:
            stdout, stderr = subprocess.DEVNULL, subprocess.DEVNULL
        p = self._spawner.popen(cmd, env=self.env, stdout=stdout, stderr=stderr, start_new_session=True)
        if name in self.cpus:  # at once: the interpreter has not started a thread yet, later ones inherit it
            from .cpu_layout import pin

            pin(p.pid, self.cpus[name])
        self.procs[name] = p
        self.commands[name] = list(cmd)
        return p

    @property
    def spawner_thread_id(self) -> int | None:
        """Native id of the thread that forks the nodes (they inherit its nice value)."""
        return self._spawner._thread.native_id

    def alive(self) -> dict[str, bool]:
        return {n: p.poll() is None for n, p in self.procs.items()}

    def stop(self, name: str, timeout: float = 5.0, interrupted: bool = False) -> int | None:
        """SIGINT once (the nodes shut down cleanly), then SIGTERM, then SIGKILL.

        ``interrupted``: SIGINT was sent already (a second one could hit the node's clean-up).
        """
        p = self.procs.get(name)
        if p is None:
            return None
        steps = ((signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0))
        if not interrupted:
            steps = ((signal.SIGINT, timeout),) + steps
        else:
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        return stop_process_group(p, steps)

    def stop_all(self, timeout: float = 5.0) -> dict[str, int | None]:
        sent = set()
        for n, p in self.procs.items():  # signal every node first, then wait for each
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                    sent.add(n)
                except ProcessLookupError:
                    pass
        codes = {n: self.stop(n, timeout, interrupted=n in sent) for n in list(self.procs)}
        for f in self._logs:
            f.close()
        self._logs = []
        self._spawner.close()
        return codes
