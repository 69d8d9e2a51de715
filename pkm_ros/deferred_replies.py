"""Answers sent later, without holding the executor: a service's (:class:`DeferredReplies`) and an
action's result (:class:`DeferredResultActionServer`).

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

__all__ = ["DeferredReplies", "DeferredResultActionServer"]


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


class DeferredReplies:
    """Answer some requests of a service later, without holding the executor.

    rclpy's executors send the response that a service callback returns
    (``Service.send_response(response, header)``).  A callback that must answer only once
    something has happened (StepSimulation with ``wait_until_done``) calls :meth:`defer`
    on its response and returns it: the executor's send is held, with the request's
    header, until :meth:`send` is called for that response.  The executor goes on serving
    every other callback meanwhile (a blocking wait in the callback would stall it, and on
    a single-threaded executor deadlock the steps it waits for).
    """

    def __init__(self, service: Any) -> None:
        self._send_now = service.send_response
        self._lock = threading.Lock()
        self._deferred: set[int] = set()  # ids of responses whose send is to be held
        self._held: dict[int, tuple[Any, Any]] = {}  # id -> (response, header)
        service.send_response = self._send_or_hold

    def defer(self, response: Any) -> None:
        """Hold the executor's send of ``response`` (the object the callback returns)."""
        with self._lock:
            self._deferred.add(id(response))

    def _send_or_hold(self, response: Any, header: Any) -> None:
        with self._lock:
            key = id(response)
            if key in self._deferred:
                self._deferred.discard(key)
                self._held[key] = (response, header)
                return
        self._send_now(response, header)

    def send(self, response: Any) -> None:
        """Send a deferred ``response`` now (or let the executor send it, if it has not yet)."""
        with self._lock:
            key = id(response)
            if key in self._deferred:  # the callback has not returned it yet: no hold
                self._deferred.discard(key)
                return
            item = self._held.pop(key, None)
        if item is not None:
            self._send_now(*item)
