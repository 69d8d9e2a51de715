"""Time and rclpy's own parameters on the real nodes (real rclpy + Fast DDS, in process):
use_sim_time set at run time through the parameter service, the node clock following the
simulator's /clock, and StepSimulation's wait_until_done.

Truths: rclpy's parameter service and clock (not the nodes' code), the step count the
request asked for, and the wall clock (time.time) for a node on wall time.
"""
from __future__ import annotations

import time

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from pkm_msgs.srv import SetSimulationState, StepSimulation
from pkm_ros.interfaces import SERVICES

from ros_helpers import DT_NS, NodeSet


def _set_remote(ns: NodeSet, node, name: str, value) -> list:
    """Set a parameter through the node's real parameter service (as `ros2 param set` does)."""
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return ns.call(SetParameters, f"{node.get_fully_qualified_name()}/set_parameters", req).results


def test_rclpy_builtin_parameters_are_never_refused_by_the_nodes(ros_context):
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        for node in (ns.sim, ns.planner, ns.controller):
            # every parameter rclpy declared itself (use_sim_time, start_type_description_service, ...)
            builtin = [n for n in node.get_parameters_by_prefix("") if n not in node._specs]
            assert "use_sim_time" in builtin, builtin
            for name in builtin:
                res = node._on_parameters([node.get_parameter(name)])
                assert res.successful, (node.get_name(), name, res.reason)
            # and at run time through the parameter service: on, then off again
            for value in (True, False):
                res = _set_remote(ns, node, "use_sim_time", value)
                assert len(res) == 1 and res[0].successful, (node.get_name(), res[0].reason)
                assert node.get_parameter("use_sim_time").value is value
            # the node's own checks still apply next to them
            res = _set_remote(ns, node, "qos_depth", 7)
            assert not res[0].successful and "qos_depth" in res[0].reason
    finally:
        ns.close()


def test_node_clock_follows_the_simulator_clock_once_use_sim_time_is_set(ros_context):
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        ctl = ns.controller
        # wall time before: within a second of time.time()
        assert abs(ctl.get_clock().now().nanoseconds * 1e-9 - time.time()) < 1.0
        assert _set_remote(ns, ctl, "use_sim_time", True)[0].successful
        ns.spin_for(0.3)  # the clock subscription matches the simulator's /clock publisher
        for steps in (40, 25):
            r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"],
                        StepSimulation.Request(steps=steps, wait_until_done=True))
            assert r.success, r.message
            target = ns.sim.loop.k * DT_NS  # the stamp of the last /clock published
            ns.spin_until(lambda target=target: ctl.get_clock().now().nanoseconds == target, 10.0)
            assert ctl.get_clock().now().nanoseconds == target == ns.sim.loop.stamp
        assert ns.sim.loop.k == 65
        # off again: back on wall time
        assert _set_remote(ns, ctl, "use_sim_time", False)[0].successful
        assert abs(ctl.get_clock().now().nanoseconds * 1e-9 - time.time()) < 1.0
    finally:
        ns.close()


def test_step_with_wait_until_done_replies_after_the_steps_and_reports_interruptions(ros_context):
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        step = "/" + SERVICES["step_simulation"]
        k0 = ns.sim.steps_taken
        cli = ns.client.create_client(StepSimulation, step)
        ns.spin_until(cli.service_is_ready, 10.0)
        fut = cli.call_async(StepSimulation.Request(steps=120, wait_until_done=True))
        seen = []  # steps taken at each spin while the answer is outstanding (the loop kept running)
        while not fut.done():
            seen.append(ns.sim.steps_taken)
            ns.ex.spin_once(timeout_sec=0.01)
            assert len(seen) < 100000
        r = fut.result()
        assert r.success and "120 step(s) taken" in r.message, r.message
        assert ns.sim.steps_taken == k0 + 120  # replied once every step was taken, not before
        assert len(set(seen)) > 2  # the executor served the loop while the reply was held
        # interrupted: a pause drops the remaining steps and the waiting request says so
        fut = cli.call_async(StepSimulation.Request(steps=10**6, wait_until_done=True))
        ns.spin_until(lambda: ns.sim.steps_taken > k0 + 130)
        assert not fut.done()
        p = ns.call(SetSimulationState, "/" + SERVICES["set_simulation_state"],
                    SetSimulationState.Request(state=SetSimulationState.Request.STATE_PAUSED))
        assert p.success
        ns.spin_until(fut.done, 10.0)
        assert not fut.result().success and "interrupted" in fut.result().message, fut.result().message
        # without wait_until_done the reply does not wait for the steps
        r = ns.call(StepSimulation, step, StepSimulation.Request(steps=5))
        assert r.success and "scheduled" in r.message
        ns.spin_until(lambda: ns.sim.loop.run.steps_left == 0)
        # STATE_STOPPED (simulation_interfaces: paused and reset): t = 0, paused
        s = ns.call(SetSimulationState, "/" + SERVICES["set_simulation_state"],
                    SetSimulationState.Request(state=SetSimulationState.Request.STATE_STOPPED))
        assert s.success and ns.sim.loop.stamp == 0 and not ns.sim.loop.run.playing, s.message
        q = ns.call(SetSimulationState, "/" + SERVICES["set_simulation_state"],
                    SetSimulationState.Request(state=SetSimulationState.Request.STATE_QUITTING))
        assert not q.success and "QUITTING" in q.message
        ns.client.destroy_client(cli)
    finally:
        ns.close()


def _spin_wait_set_in_thread(node):
    """The node's fast loop (pkm_ros.wait_set_loop.spin_node, as its process runs it) on a thread; stop() ends it."""
    import threading

    from pkm_ros.wait_set_loop import spin_node

    done = threading.Event()
    th = threading.Thread(target=spin_node, args=(node,), kwargs={"until": done.is_set}, daemon=True)
    th.start()

    def stop():
        done.set()
        node.wake_hot_loop()
        th.join(5.0)
        assert not th.is_alive()
    return stop


def test_fast_path_node_clock_follows_clock_and_the_executor_never_takes_it(ros_context):
    """On the fast path (the nodes' processes) /clock is taken by the fast loop: the node clock
    follows it, from start-up and after use_sim_time is switched on at run time, and rclpy's own
    /clock subscription is gone (it cost one executor spin per period).  The planner's own /clock
    subscription does it; a node without one gets one made; the controller needs none: the stamps
    of the joint states it controls set its clock (one /clock delivery less per period)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from pkm_control.ros.node import ControllerNode
    from pkm_planner.ros.node import PlannerNode
    from pkm_ros import cdr
    from pkm_ros.interfaces import TOPICS, control_qos
    from pkm_ros.wait_set_node import WaitSetNode
    from pkm_sim.robot import JOINT_NAMES

    src = rclpy.create_node("clock_source", context=ros_context, start_parameter_services=False)
    pub = src.create_publisher(Clock, TOPICS["clock"], control_qos(10))
    js = src.create_publisher(JointState, TOPICS["joint_states"], control_qos(10))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(src)
    sim_time = [Parameter("use_sim_time", value=True)]
    planner = PlannerNode(context=ros_context, fast_path=True, parameter_overrides=sim_time)
    bare = WaitSetNode("bare_hot_node", context=ros_context, fast_path=True, parameter_overrides=sim_time)
    later = WaitSetNode("bare_hot_node_later", context=ros_context, fast_path=True)
    ctl = ControllerNode(context=ros_context, fast_path=True, parameter_overrides=sim_time)
    nodes = (planner, bare, later, ctl)
    stops = [_spin_wait_set_in_thread(n) for n in nodes]
    try:
        def publish_until(node, ns, state=False):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
            t0 = time.monotonic()
            while node.get_clock().now().nanoseconds != ns:
                assert time.monotonic() - t0 < 10.0, (node.get_name(), node.get_clock().now().nanoseconds, ns)
                if state:
                    js.publish(cdr.encode_joint_state(ns, JOINT_NAMES, [0.0] * 9, [0.0] * 9, [0.0] * 9))
                else:
                    pub.publish(msg)
                ex.spin_once(timeout_sec=0.02)
        for node in (planner, bare):  # (early times: the planner integrates its plan up to each)
            publish_until(node, 1_000_000)
            publish_until(node, 1_200_000)
        assert abs(later.get_clock().now().nanoseconds * 1e-9 - time.time()) < 1.0  # still on wall time
        assert later.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
        publish_until(later, 2_000_000)
        for node in (planner, bare, later):  # one /clock subscription: the fast loop's, which no executor takes
            clock_subs = [s for s in node.subscriptions if s.msg_type is Clock]
            assert len(clock_subs) == 1 and clock_subs[0] in node.hot_subscriptions, node.get_name()
            assert not ex.can_execute(clock_subs[0])
        # the controller: /clock is not read at all, the states' stamps set the clock (and time may go back: a reset)
        before = ctl.get_clock().now().nanoseconds
        for _ in range(20):
            pub.publish(Clock())
            ex.spin_once(timeout_sec=0.01)
        assert ctl.get_clock().now().nanoseconds == before
        assert not [s for s in ctl.subscriptions if s.msg_type is Clock]
        publish_until(ctl, 3_000_000_000, state=True)
        publish_until(ctl, 200_000, state=True)
        assert later.set_parameters([Parameter("use_sim_time", value=False)])[0].successful  # off: wall time
        assert abs(later.get_clock().now().nanoseconds * 1e-9 - time.time()) < 1.0
    finally:
        for stop in stops:
            stop()
        for n in (*nodes, src):
            n.destroy_node()
        ex.shutdown()
