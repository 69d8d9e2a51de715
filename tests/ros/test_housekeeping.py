"""What the nodes' executor threads do between periods (each wake is an executor spin, about
1 ms of CPU on a slow machine): real rclpy + Fast DDS, in process.

Optional publishers (pose, kinematic state, planned pose, controller state, markers) are built
only while someone subscribes, seen through the publisher's matched event (truth: DDS's own
matching of a subscriber the test creates and destroys), with no polling timer; the simulator's
watchdog checks every 0.02 s until the first state is out, then every effort_timeout / 5 s.
"""
from __future__ import annotations

import numpy as np

from geometry_msgs.msg import PoseStamped
from rclpy.timer import Timer

from pkm_ros.interfaces import TOPICS, control_qos

from ros_helpers import NodeSet


def test_a_subscriber_switches_an_optional_stream_on_and_off_without_a_polling_timer(ros_context):
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        sim, pose = ns.sim, ns.sim.outputs.pose
        ns.spin_for(0.3)  # the probe's subscriptions (controller state, kinematic state) match
        assert not sim.listened(pose)  # nobody subscribes to the pose
        assert sim.listened(sim.outputs.kinematic_state) and ns.controller.listened(ns.controller.pub_state)  # the probe does
        got: list[PoseStamped] = []
        sub = ns.client.create_subscription(PoseStamped, TOPICS["pose"], got.append, control_qos(100))
        ns.spin_until(lambda: sim.listened(pose), 10.0)  # the matched event, not a timer, switched it on
        sim.outputs.publish(sim.loop.k, sim.loop.stamp, sim.loop.state, np.zeros(3))
        ns.spin_until(lambda: len(got) >= 1, 10.0)
        ns.client.destroy_subscription(sub)
        ns.spin_until(lambda: not sim.listened(pose), 10.0)  # and off again when it left
        # the nodes poll nothing for it: their only timers are the simulator's watchdog
        timers = [e for n in (sim, ns.planner, ns.controller) for e in n.timers if isinstance(e, Timer)]
        assert len(timers) == 1, [t.timer_period_ns for t in timers]
    finally:
        ns.close()


def test_the_watchdog_checks_often_until_the_start_and_then_at_a_fifth_of_the_effort_timeout(ros_context):
    ns = NodeSet(ros_context)
    try:
        sim = ns.sim
        assert not sim.loop.started and sim._watchdog.timer_period_ns == 20_000_000
        ns.spin_until(lambda: sim.loop.k > 3, 30.0)  # started: the lockstep loop runs
        assert sim._watchdog.timer_period_ns == 100_000_000  # effort_timeout 0.5 s / 5
        assert ns.set_params(sim, effort_timeout=0.3)[0].successful
        assert sim._watchdog.timer_period_ns == 60_000_000
    finally:
        ns.close()
