"""``pkm``'s service call against a real server: a repeatable request is resent once, any other is not."""
from __future__ import annotations

import threading
import time

import pytest
import rclpy


@pytest.mark.parametrize("repeatable", [True, False])
def test_cli_call_resends_only_a_repeatable_request(ros_context, ros_domain, repeatable):
    """``pkm``'s service call (pkm_tools.cli.ros_session.call_service) against a real server that answers its first
    request after 1.5 s and any later one at once (its callbacks run in parallel, so each request's
    arrival is seen when it arrives): a repeatable request (a query, a value to set) is sent again
    once, :data:`~pkm_tools.cli.ros_session.RESEND_S` after the first and before that one was answered, and the
    first answer to arrive wins (the resend's); any other (a step, a disturbance) is sent once and
    its own answer awaited."""
    from rclpy.callback_groups import ReentrantCallbackGroup

    from pkm_msgs.srv import GetSimulationState

    from pkm_tools.cli import ros_session

    seen, answered = [], []

    def answer(req, res):
        seen.append(time.monotonic())
        res.step = len(seen)
        if res.step == 1:
            time.sleep(1.5)
        answered.append((res.step, time.monotonic()))
        return res

    node = rclpy.create_node("slow_server", context=ros_context)
    node.create_service(GetSimulationState, "slow_state", answer, callback_group=ReentrantCallbackGroup())
    ex = rclpy.executors.MultiThreadedExecutor(num_threads=3, context=ros_context)
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    try:
        with ros_session.ros_context(ros_domain) as ctx:
            res = ros_session.call_service(ctx, GetSimulationState, "/slow_state", GetSimulationState.Request(),
                                           repeatable=repeatable)
            time.sleep(2.0)  # a further resend would have come by now
    finally:
        ex.shutdown()
        node.destroy_node()
    first_answered = dict(answered)[1]
    if repeatable:
        assert len(seen) == 2, seen
        assert 0.9 * ros_session.RESEND_S <= seen[1] - seen[0] and seen[1] < first_answered, (seen, answered)
        assert answered[0][0] == 2 and res.step == 2  # the resend's answer came first, and won
    else:
        assert len(seen) == 1 and res.step == 1
