"""Test isolation for everything that talks DDS.

* The whole session runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
  ``ROS_DOMAIN_ID`` of its own, claimed with a lock file so that concurrent test runs
  (other checkouts, CI jobs on the same machine) never share a domain.
* ``ros_domain``: a further domain of its own for one test (set in the environment, so
  child processes inherit it); ``ros_context``: an initialised ``rclpy.Context`` on it,
  shut down afterwards.
* ``ros_processes``: start node processes through it; they are stopped at the end of the
  test and the test fails if any process of its domain is left behind.
* Every test has a domain of its own, so no node's start-up check for a live node of its name
  (:mod:`pkm_ros.live_nodes`) can find one: the session shortens its discovery wait to
  :data:`SUITE_DISCOVERY_WAIT` s (a test of the check starts its processes without it).
* The tests live in folders by package (:data:`FOLDER_MARKERS`); each test carries the markers
  of its folder, ``ros`` and ``processes``, so ``pytest -m "not ros and not processes"`` runs
  the model, planner and controller tests alone.  The helpers beside this file (ros_helpers,
  reference_cases, data/) serve every folder.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Iterator

import pytest

from pkm_tools.launch import stop_process_group

_LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp")) / "pkm_ros_domains"
_RANGE = range(120, 230)  # Fast DDS domains are 0..232; stay clear of the common low ids
_claimed: list[Path] = []
#: s of PKM_DISCOVERY_WAIT for the session (the nodes' default waits out Fast DDS's 3 s announcement period)
SUITE_DISCOVERY_WAIT = "0.2"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def claim_domain() -> int:
    """A ROS domain id no other live process has claimed (lock file with our pid)."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7) % len(_RANGE)
    for j in range(len(_RANGE)):
        d = _RANGE[(start + j) % len(_RANGE)]
        f = _LOCK_DIR / f"{d}.lock"
        try:
            fd = os.open(f, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                owner = int(f.read_text().strip() or "0")
            except (OSError, ValueError):
                continue
            if owner and _alive(owner):
                continue
            try:  # a stale claim: take it over
                f.unlink()
                fd = os.open(f, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except (FileExistsError, FileNotFoundError):
                continue
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        _claimed.append(f)
        return d
    raise RuntimeError(f"no free ROS domain id in {_RANGE}")


def release_domains() -> None:
    for f in _claimed:
        try:
            if f.read_text().strip() == str(os.getpid()):
                f.unlink()
        except OSError:
            pass
    _claimed.clear()


def processes_in_domain(domain: int) -> list[int]:
    """PIDs of live processes (of this user) whose environment has ROS_DOMAIN_ID=domain."""
    out = []
    me = os.getpid()
    for p in Path("/proc").iterdir():
        if not p.name.isdigit() or int(p.name) == me:
            continue
        try:
            env = (p / "environ").read_bytes().split(b"\0")
            stat = (p / "stat").read_text()
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={domain}".encode() in env and ") Z " not in stat:
            out.append(int(p.name))
    return out


@pytest.fixture(scope="session", autouse=True)
def _ros_session_isolation() -> Iterator[None]:
    from pkm_ros.live_nodes import WAIT_ENV

    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", WAIT_ENV)}
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    os.environ[WAIT_ENV] = SUITE_DISCOVERY_WAIT
    yield
    release_domains()
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> int:
    """A ROS domain id of this test alone (also in the environment, for child processes)."""
    d = claim_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return d


@pytest.fixture
def ros_context(ros_domain: int):
    """An initialised rclpy Context on the test's own domain."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)


class ProcessGroup:
    """Processes started by a test, each in its own process group."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.procs: list[subprocess.Popen] = []

    def start(self, cmd: list[str], **kw) -> subprocess.Popen:
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.STDOUT)
        p = subprocess.Popen(cmd, start_new_session=True, env=dict(os.environ), **kw)
        self.procs.append(p)
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 10.0) -> int | None:
        return stop_process_group(p, ((signal.SIGINT, timeout), (signal.SIGKILL, 5.0)))


@pytest.fixture
def ros_processes(ros_domain: int) -> Iterator[ProcessGroup]:
    """Start processes via ``ros_processes.start(cmd)``; none may be left in the domain afterwards."""
    group = ProcessGroup(ros_domain)
    yield group
    for p in group.procs:
        group.stop(p)
    t0 = time.monotonic()
    left = processes_in_domain(ros_domain)
    while left and time.monotonic() - t0 < 10.0:
        time.sleep(0.2)
        left = processes_in_domain(ros_domain)
    for pid in left:  # clean up before failing, so one failure does not leak into the next test
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not left, f"processes left behind in ROS domain {ros_domain}: {left}"


# ------------------------------------------------------------------ markers by folder

#: The folders of tests/ by package, and the markers every test in one carries:
#: ``pytest -m "not ros and not processes"`` runs model/, planner/ and control/ alone.
FOLDER_MARKERS: dict[str, tuple[str, ...]] = {
    "model": (),                        # pkm_sim: the model, the simulator, the compiled kernels
    "planner": (),                      # pkm_planner's core
    "control": (),                      # pkm_control's core
    "ros": ("ros",),                    # pkm_ros and the nodes in this process, over real rclpy and Fast DDS
    "processes": ("ros", "processes"),  # node sets, launches and bags as processes
    "tools": ("processes",),            # pkm_tools: the experiment's node sets, the studies' Dask workers
    "repo": ("processes",),             # the repository: linters, builds, docs in step with the code
}
MARKERS = {
    "ros": "uses rclpy and Fast DDS (tests/ros/, tests/processes/)",
    "processes": "starts processes of its own: node sets, Dask workers, builds, linters "
                 "(tests/processes/, tests/tools/, tests/repo/)",
}


def pytest_configure(config: pytest.Config) -> None:
    for name, what in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {what}")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Each test gets the markers of its folder (a test file outside the folders gets none)."""
    here = Path(__file__).resolve().parent
    for item in items:
        try:
            folder = item.path.resolve().relative_to(here).parts[0]
        except ValueError:
            continue
        for name in FOLDER_MARKERS.get(folder, ()):
            item.add_marker(name)
