"""Stopping a sweep cleanly: SIGINT, SIGTERM and SIGHUP all end it the same way.

The first of these signals raises :class:`Interrupted` (a :class:`KeyboardInterrupt`, so the
sweep's one interrupt path handles all three): the finished tasks stay on disk with their
manifest, the tasks in flight are cancelled and the local cluster is shut down, so no worker
process outlives the sweep.  Two places must not be cut in the middle, and there the signal
waits (:meth:`Interrupts.critical`): writing a finished task (its part and the manifest entry),
and starting the cluster (a cluster half started when the signal comes would not be closed).
Later signals, while the sweep shuts down, are ignored: a second Ctrl-C or a ``kill`` repeated
by a batch system must not cut the shutdown short and orphan the workers (SIGKILL still does).
"""
from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator

__all__ = ["Interrupted", "Interrupts", "STOP_SIGNALS"]

#: The signals that stop a sweep (SIGHUP does not exist on Windows).
STOP_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """The sweep was stopped by signal ``signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """128 + the signal number, as a shell reports a process ended by it (130 for SIGINT)."""
        return 128 + self.signum


class Interrupts(contextlib.AbstractContextManager):
    """Within ``with Interrupts() as stop:``, the stop signals raise :class:`Interrupted` once.

    Outside the main thread (where Python cannot install handlers) it does nothing: a caller
    that runs a sweep in a thread keeps its own signal handling."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._depth = 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> "Interrupts":
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def _handler(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            return  # already stopping: let the shutdown finish
        self.signum = signum
        if self._depth == 0:
            raise Interrupted(signum)

    @contextlib.contextmanager
    def critical(self) -> Iterator[None]:
        """A block a stop signal does not cut: the signal takes effect when it ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if self.signum is not None and self._depth == 0:
            raise Interrupted(self.signum)
