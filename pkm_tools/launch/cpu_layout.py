"""Where ``pkm launch`` puts its processes when it records a realtime run on few CPUs (Linux).

The loop's critical path is the simulator and the controller taking turns: the simulator
publishes a state, the controller answers, the simulator applies the answer.  The planner
publishes ahead of the clock and the recorder takes its messages in batches, so both have
slack.  On 2 CPUs a recorder's wake usually preempts one of the pair, and in realtime a late
answer is a period stepped with zero efforts.

:func:`layout` puts the pair on the first allowed CPU and the planner and the launcher (the
recorder) on the others.  It is not applied to:

- lockstep: a late answer delays the step and costs no effort, and the layout gains nothing;
- unrecorded runs: the pair gains from a CPU each;
- machines with 4 or more CPUs: they have room for every process.

``mode``: ``auto`` (the rule above) or ``off`` (leave placement to the OS), from
``pkm launch --cpu-layout`` or the scenario's ``launcher.cpu_layout``.
"""
from __future__ import annotations

import os
from typing import Iterable

from .launcher_options import CPU_LAYOUTS as MODES

__all__ = ["MODES", "MAX_CPUS", "allowed_cpus", "layout", "pin", "pin_self", "unpin", "describe"]

#: above this many allowed CPUs, ``auto`` lays nothing out (enough CPUs for every process)
MAX_CPUS = 3


def allowed_cpus() -> list[int]:
    """The CPUs this process may run on ([] where the OS does not say)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def layout(mode: str, recording: bool, realtime: bool,
           cpus: Iterable[int] | None = None) -> dict[str, frozenset[int]] | None:
    """{process: CPUs} for 'simulator', 'controller', 'planner' and 'launcher' (which holds the
    recorder), or None to leave placement to the OS.

    ``cpus`` defaults to :func:`allowed_cpus`.  ``auto`` lays out only a ``recording`` of a
    ``realtime`` run with 2 to :data:`MAX_CPUS` CPUs allowed.  Then the simulator and the
    controller share the first CPU, and the planner and the launcher share the rest.
    """
    if mode not in MODES:
        raise ValueError(f"cpu_layout: {mode!r}: expected one of {list(MODES)}")
    cpus = sorted(set(allowed_cpus() if cpus is None else cpus))
    if mode == "off" or not (recording and realtime) or not 2 <= len(cpus) <= MAX_CPUS:
        return None
    pair, rest = frozenset(cpus[:1]), frozenset(cpus[1:])
    return {"simulator": pair, "controller": pair, "planner": rest, "launcher": rest}


def _tasks(pid: int | str) -> list[int]:
    try:
        return [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return [] if pid == "self" else [int(pid)]


def pin(pid: int, cpus: Iterable[int]) -> dict[int, set[int]]:
    """Every thread of process ``pid`` onto ``cpus``; threads it starts later inherit them.
    Returns {thread id: its CPUs before}; threads that ended meanwhile are skipped."""
    before: dict[int, set[int]] = {}
    cpus = set(cpus)
    for tid in _tasks(pid):
        try:
            before[tid] = os.sched_getaffinity(tid)
            os.sched_setaffinity(tid, cpus)
        except (AttributeError, OSError):
            before.pop(tid, None)
    return before


def pin_self(cpus: Iterable[int]) -> dict[int, set[int]]:
    """:func:`pin` for this process's threads (undo with :func:`unpin`)."""
    return pin(os.getpid(), cpus)


def unpin(before: dict[int, set[int]], default: Iterable[int] | None = None) -> None:
    """Put the threads of :func:`pin_self` back.  Threads started after the pin go to
    ``default``, or to the CPUs the first thread had before."""
    fallback = set(default) if default is not None else next(iter(before.values()), None)
    for tid in _tasks(os.getpid()):
        cpus = before.get(tid, fallback)
        if cpus:
            try:
                os.sched_setaffinity(tid, cpus)
            except OSError:
                pass


def describe(lay: dict[str, frozenset[int]]) -> str:
    """'simulator+controller on CPU 0, planner+recorder on CPU 1' (for the start message)."""
    def cpus(s: frozenset[int]) -> str:
        return ("CPU " if len(s) == 1 else "CPUs ") + ",".join(map(str, sorted(s)))
    return (f"simulator+controller on {cpus(lay['simulator'])}, planner+recorder on {cpus(lay['launcher'])}")
