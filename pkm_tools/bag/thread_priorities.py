"""The recorder's scheduling: its threads under SCHED_BATCH (and a higher nice value beside a
realtime loop), so that its wakes do not preempt the loop it records (Linux)."""
from __future__ import annotations

import os
from typing import Iterable

__all__ = ["REALTIME_RECORDER_NICE", "lower_thread_priorities", "restore_thread_priorities"]


#: The nice increment of a recorder beside a realtime loop (``pkm launch --record`` of a scenario
#: in ``mode: realtime``): on a machine with few cores the fast loops then win the cores at
#: each period start, and the recorder catches up in the idle rest of the period.
REALTIME_RECORDER_NICE = 10


def lower_thread_priorities(increment: int, keep: Iterable[int] = (), batch: bool = False
                            ) -> dict[int, tuple[int, int, int]]:
    """Raise the nice value of every thread of this process by ``increment`` (Linux: nice is per
    thread) and, with ``batch``, put it under SCHED_BATCH, except the native thread ids ``keep``
    (a thread that forks the nodes: they inherit its nice value and policy).  Threads started
    later by a lowered thread inherit its values.

    SCHED_BATCH (sched(7)) keeps a thread's fair share of the CPU but its wake-ups do not
    preempt a running thread: a recorder woken by a message waits for the next tick or a free
    core instead of interrupting the loop it records (a lockstep loop's turns are short and
    latency-bound).  Unlike SCHED_IDLE it cannot starve under load, and an unprivileged
    thread may switch back.  Returns {thread id: (nice, policy, priority) before} for
    :func:`restore_thread_priorities`; {} where not supported."""
    out: dict[int, tuple[int, int, int]] = {}
    policy = getattr(os, "SCHED_BATCH", None) if batch else None
    if (increment <= 0 and policy is None) or not hasattr(os, "setpriority"):
        return out
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return out
    keep = set(keep)
    for tid in tids:
        if tid in keep:
            continue
        try:
            nice = os.getpriority(os.PRIO_PROCESS, tid)
            out[tid] = (nice, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
            if policy is not None and out[tid][1] == os.SCHED_OTHER:
                os.sched_setscheduler(tid, policy, os.sched_param(0))
            if increment > 0:
                os.setpriority(os.PRIO_PROCESS, tid, min(19, nice + int(increment)))
        except OSError:  # a thread that just ended
            pass
    return out


def restore_thread_priorities(before: dict[int, tuple[int, int, int]]) -> None:
    """Undo :func:`lower_thread_priorities` where allowed (the policy always goes back; lowering a
    nice value again needs CAP_SYS_NICE or an RLIMIT_NICE: refused, the thread keeps the higher one)."""
    for tid, (nice, policy, prio) in before.items():
        try:
            os.sched_setscheduler(tid, policy, os.sched_param(prio))
        except OSError:  # (a thread that ended)
            pass
        try:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        except OSError:
            pass
