"""An rclpy action server whose goals execute for as long as the node says, without a thread or
a busy executor per goal.

rclpy runs an action's execute callback as a task of the node's executor and sends the result
when it returns.  A goal that lasts (a move of the planner: seconds of sim time) would have to
block there (a blocked executor serves nothing else) or be a coroutine awaiting a future, which
rclpy's executor resumes on every spin while it waits (a busy loop sharing the GIL with the fast
loop).  Here :meth:`ServerGoalHandle.execute` (the goal goes EXECUTING at once, as usual) only
records the goal; :meth:`DeferredResultActionServer.finish`, called from any thread once the goal
is over, schedules the execute callback, which then sets the final state and returns the result.
"""
from __future__ import annotations

import threading
from typing import Any, Callable

from rclpy.action import ActionServer

__all__ = ["DeferredResultActionServer"]


class DeferredResultActionServer(ActionServer):
    """:class:`rclpy.action.ActionServer` whose execute callback runs when :meth:`finish` is called
    (module docstring); every other callback as rclpy's."""

    def __init__(self, node: Any, action_type: Any, action_name: str, execute_callback: Callable[..., Any],
                 **kwargs: Any) -> None:
        self._waiting: dict[bytes, tuple[Any, Any]] = {}
        self._waiting_lock = threading.Lock()
        super().__init__(node, action_type, action_name, execute_callback, **kwargs)

    def notify_execute(self, goal_handle: Any, execute_callback: Any) -> None:
        """Called by ``goal_handle.execute()``: the goal is EXECUTING; its callback waits for :meth:`finish`."""
        with self._waiting_lock:
            self._waiting[bytes(goal_handle.goal_id.uuid)] = (goal_handle, execute_callback)

    def finish(self, goal_handle: Any) -> None:
        """The goal is over: run its execute callback (in the executor), which sends the result."""
        with self._waiting_lock:
            item = self._waiting.pop(bytes(goal_handle.goal_id.uuid), None)
        if item is not None:
            super().notify_execute(item[0], item[1])
