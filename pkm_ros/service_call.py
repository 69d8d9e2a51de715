"""A service request until its first answer, sent again where that is safe.

A fresh client sees a service ready before the server has matched the client's response
reader; rmw_fastrtps then drops the answer after a short wait ("failed to send response
(timeout)" in the server's log): the answer is lost, not late.  A request that means the same
sent twice (a query, a value to set) is therefore sent again while no answer has come; any
other is sent once.  Used by the ``pkm`` verbs and by ``pkm launch``.  ROS-free (it takes
any client with ``call_async``).
"""
from __future__ import annotations

import time
from typing import Any, Callable

__all__ = ["first_answer"]


def first_answer(client: Any, request: Any, timeout: float, resend_s: float | None,
                 idle: Callable[[], None], stop: Callable[[], bool] | None = None) -> Any:
    """The first answer to ``request`` on ``client`` within ``timeout`` s, or None.

    ``resend_s``: s between sends while no answer has come (None: sent once); an answer to
    any of the sends counts.  ``idle()`` runs between checks (spin an executor, or sleep when
    another thread spins the node); ``stop()`` True ends the wait early (None returned).
    """
    t0 = time.monotonic()
    futures: list[Any] = []
    while time.monotonic() - t0 < timeout and not (stop is not None and stop()):
        if not futures or resend_s is not None and time.monotonic() - t0 >= resend_s * len(futures):
            futures.append(client.call_async(request))
        for f in futures:
            if f.done():
                return f.result()
        idle()
    return None
