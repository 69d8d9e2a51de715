"""The recorder's scheduling (pkm_tools.bag.lower_thread_priorities): its threads run under
SCHED_BATCH while ``pkm launch --record`` (or ``pkm bag record``) records, so that a recorder woken by a message does
not preempt the loop it records; the thread that forks the nodes, and so the nodes, keep the
normal policy, and an in-process caller gets its policy back at the end."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

from pkm_tools.bag import lower_thread_priorities, restore_thread_priorities


def _policies(pid: int | str) -> dict[int, int]:
    return {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}


def test_batch_lowers_every_thread_but_the_kept_ones_and_is_undone():
    started, done = threading.Event(), threading.Event()
    kept: list[int] = []

    def helper() -> None:
        kept.append(threading.get_native_id())
        started.set()
        done.wait(10.0)

    th = threading.Thread(target=helper, daemon=True)
    th.start()
    started.wait(10.0)
    before = lower_thread_priorities(0, keep=kept, batch=True)
    try:
        after = _policies("self")
        later: list[int] = []
        t2 = threading.Thread(target=lambda: later.append(os.sched_getscheduler(0)))
        t2.start()
        t2.join()
    finally:
        restore_thread_priorities(before)
        done.set()
    th.join()
    me = threading.get_native_id()
    assert after[me] == os.SCHED_BATCH
    assert after[kept[0]] == os.SCHED_OTHER
    assert later == [os.SCHED_BATCH]  # a thread started by a lowered one inherits the policy
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # undone
    assert all(os.getpriority(os.PRIO_PROCESS, t) == nice for t, (nice, _, _) in before.items()
               if os.path.exists(f"/proc/self/task/{t}"))


def test_nothing_to_lower_changes_nothing():
    assert lower_thread_priorities(0) == {}
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_a_recorded_lockstep_launch_batches_the_recorder_not_the_nodes(ros_processes, tmp_path):
    from pkm_tools.launch import launch

    seen: dict[str, dict[int, int]] = {}

    def on_started(procs):
        for name, p in procs.procs.items():
            seen[name] = _policies(p.pid)
        seen["launcher"] = _policies("self")
        seen["spawner"] = {procs.spawner_thread_id: os.sched_getscheduler(procs.spawner_thread_id)}

    r = launch("paper_3prrr", record=tmp_path / "bag", until=0.05, domain_id=ros_processes.domain,
               log_dir=tmp_path / "logs", on_started=on_started, progress=lambda m: None, timeout=120.0)
    assert r.finished and not r.failed, r.message
    spawner = next(iter(seen["spawner"]))
    assert seen["spawner"][spawner] == os.SCHED_OTHER
    recorder = {t: p for t, p in seen["launcher"].items() if t != spawner}
    assert recorder and set(recorder.values()) == {os.SCHED_BATCH}, recorder
    for name in ("simulator", "planner", "controller"):
        assert set(seen[name].values()) == {os.SCHED_OTHER}, (name, seen[name])
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the caller (here pytest) has its policy back


def test_pkm_bag_record_runs_under_sched_batch(ros_domain, tmp_path):
    """A standalone ``pkm bag record`` (beside a launch) records like ``pkm launch --record``:
    every thread of its process under SCHED_BATCH once it is recording."""
    p = subprocess.Popen([sys.executable, "-m", "pkm_tools.cli", "bag", "record", str(tmp_path / "bag"),
                          "--duration", "20"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stderr.readline()  # "pkm bag record: BAG: N topics; Ctrl-C to stop", then the policy is set
        seen: dict[int, int] = {}
        t0 = time.monotonic()
        while time.monotonic() - t0 < 20.0 and p.poll() is None:
            seen = _policies(p.pid)
            if set(seen.values()) == {os.SCHED_BATCH}:
                break
            time.sleep(0.1)
    finally:
        p.terminate()
        p.wait(timeout=30)
    assert "topics" in line, line
    assert len(seen) >= 3 and set(seen.values()) == {os.SCHED_BATCH}, seen
