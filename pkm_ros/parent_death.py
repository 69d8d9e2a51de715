"""Stop a node when the launcher that started it dies (Linux ``PR_SET_PDEATHSIG``).

``pkm launch`` sets :data:`ENV_VAR` to its own pid in each node's environment; a node
calls :func:`follow_parent` at start and so gets SIGTERM (its clean shutdown, as rclpy
handles it) when that process ends, however it ends, SIGKILL included.  Without the
variable (``ros2 run``, ``ros2 launch``, a node started by hand) nothing changes.

Two facts it relies on: the death signal is kept across ``execve`` (the wheels'
bootstrapper re-executes Python once at start: same process, same parent), and it fires
when the parent *thread* that forked the node ends, so the launcher starts its nodes
from a thread that lives as long as the launcher (:class:`pkm_tools.launch.NodeProcesses`).
ROS-free; no effect off Linux.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys

__all__ = ["ENV_VAR", "follow_parent"]

#: Environment variable holding the launcher's pid.
ENV_VAR = "PKM_LAUNCHER_PID"
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def follow_parent(sig: int = signal.SIGTERM) -> bool:
    """If :data:`ENV_VAR` names our parent, ask the kernel for ``sig`` when it dies.

    Returns True when armed.  If the parent died already (between fork and here: we were
    re-parented), the signal is raised at once, as the kernel would have done.
    """
    want = os.environ.get(ENV_VAR, "")
    if not want.isdigit() or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != int(want):  # the launcher is gone already: its death signal was missed
        os.kill(os.getpid(), sig)
    return True
