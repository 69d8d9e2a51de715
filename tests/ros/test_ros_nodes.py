"""The node set in one process on real rclpy + Fast DDS: the closed loop on the paper path,
lockstep determinism, the disturbance service, bad requests, run-time gains.

Truths: the ROS-free core loop (the same cores called in the lockstep order, without
ROS), the planned path, and the type hashes the middleware itself advertises.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import rclpy

from geometry_msgs.msg import Wrench
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from pkm_control.ros.parameters import CONTROLLER_PARAMETERS
from pkm_msgs.msg import ActuatorSetpoints, ControllerState, KinematicState
from pkm_msgs.srv import (ClearDisturbance, GetSimulationState, InjectDisturbance, ResetSimulation, SetSimulationState,
                          StepSimulation)
from pkm_planner.ros.parameters import planner_parameters
from pkm_planner.setpoints import Planner, load_planner_params
from pkm_sim import kinematics as kin
from pkm_sim.errors import UnreachablePoseError
from pkm_sim.params import load_node_parameters
from pkm_sim.robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX
from pkm_ros.interfaces import ACTIONS, SERVICES, TOPICS, control_qos
from pkm_ros.stamps import stamp_ns
from pkm_sim.ros.node import SIMULATOR_PARAMETERS

from ros_helpers import CONFIG, DT, DT_NS, NodeSet, core_run


# ----------------------------------------------------------------------------- defaults
def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return a == pytest.approx(b, rel=1e-15, abs=0.0) or (math.isinf(a) and a == b)
    return a == b


@pytest.mark.parametrize("namespace", ["", "/r1", "/fleet/r1"])
def test_node_defaults_are_the_config_files(namespace):
    """The files' sections are node-name wildcards (/**/simulator): a namespaced node finds them too."""
    sim_yaml = load_node_parameters(CONFIG / "simulator.yaml", f"{namespace}/simulator")
    code = {s.name: s.default for s in SIMULATOR_PARAMETERS}
    assert set(sim_yaml) == set(code)
    for k, v in sim_yaml.items():
        assert _same(v, code[k]), k
    pl = {s.name: s.default for s in planner_parameters()}
    pl_yaml = load_planner_params(CONFIG / "planner.yaml", f"{namespace}/planner")
    assert "path.poses" in pl_yaml
    for k, v in pl_yaml.items():
        if v is None or v == []:
            continue
        assert k in pl and _same(v, pl[k]), k
    ctl_yaml = load_node_parameters(CONFIG / "controller.yaml", f"{namespace}/controller")
    ctl = {s.name: s.default for s in CONTROLLER_PARAMETERS}
    assert "rotary.p" in ctl_yaml
    for k, v in ctl_yaml.items():
        assert _same(v, ctl[k]), k
    # every parameter says what it is and, for numbers, its unit or that it has none
    for s in (*SIMULATOR_PARAMETERS, *CONTROLLER_PARAMETERS, *planner_parameters()):
        assert len(s.description) > 10, s.name


# ----------------------------------------------------------------------------- closed loop
def test_closed_loop_in_process_follows_the_plan_and_matches_the_core(ros_context):
    n = 2000  # 0.4 s: the 0.3 s move and 0.1 s of the hold
    ns = NodeSet(ros_context, sim=[("end_time", n * DT)])
    try:
        ns.spin_until(lambda: ns.sim.loop.run.finished and ns.probe.counts["efforts"] >= n + 1, timeout=300.0)
        ns.spin_for(0.2)
        p = ns.probe
        grid = [k * DT_NS for k in range(n + 1)]
        # one message per control period on each loop topic, each stamped on the control grid
        assert sorted(p.joints) == grid
        assert p.counts["joints"] == n + 1
        assert sorted(p.efforts) == grid and p.counts["efforts"] == n + 1
        assert set(grid) <= set(p.setpoints)
        assert all(s % DT_NS == 0 for s in p.setpoints)
        assert sorted(p.ctl) == grid
        # the node set does not change the physics: bit-identical to the ROS-free loop
        ref = core_run(n)
        for s in grid:
            np.testing.assert_array_equal(p.joints[s][0], ref[s][:9])
        # the end effector made the move and settles on the planned end pose (truth: the planned
        # path, not the loop's output). 0.1 s after the move the PID's remaining error is 0.97 mm and
        # 8.0 mrad (measured); the bounds are 1.5x that, the planned move 0.34 m and 209 mrad.
        planner = Planner.from_params(load_planner_params(CONFIG / "planner.yaml"))
        X_start, X_plan = planner.path.evaluate(0.0)[0], planner.path.evaluate(n * DT)[0]
        assert abs(X_plan[2] - X_start[2]) > 0.2 and np.linalg.norm(X_plan[:2] - X_start[:2]) > 0.3
        pose = ns.sim.loop.state.pose
        assert np.linalg.norm(pose[:2] - X_plan[:2]) < 1.5e-3
        assert abs(pose[2] - X_plan[2]) < 1.2e-2
        # measured = what the simulator published; error = setpoint - measured
        cs = p.ctl[n * DT_NS]
        np.testing.assert_allclose(np.array(cs.error), np.array(cs.setpoint) - np.array(cs.measured), atol=1e-12)
        # kinematic state: finite, and its margin is the one of the state it describes
        assert p.kin and all(math.isfinite(k.type2_margin) and k.type2_margin > 0.5 for k in p.kin)
        assert all(np.all(np.isfinite(np.array(k.singular_values_j))) for k in p.kin)
        assert p.kin[-1].type2_margin == pytest.approx(ns.sim.loop.state.type2_margin, rel=1e-12)
        assert p.kin[-1].constraint_residual < 1e-9
        q = ns.sim.loop.state.q  # the published measures are those of pkm_sim.kinematics at the published state
        A, B = kin.jacobian_matrices(ns.sim.robot, q[POSE_IDX], q[THETA_IDX], q[BETA_IDX], q[ZETA_IDX])
        sv = kin.jacobian_singular_values(kin.jacobian(ns.sim.robot, q[POSE_IDX], q[THETA_IDX], q[BETA_IDX],
                                                       q[ZETA_IDX]), ns.sim.robot)
        np.testing.assert_allclose(np.array(p.kin[-1].singular_values_j), sv, rtol=1e-10)
        assert p.kin[-1].type1_indicator == pytest.approx(kin.type1_indicator(ns.sim.robot, q[THETA_IDX], q[BETA_IDX]), rel=1e-14)
        assert p.kin[-1].det_a_normalized == pytest.approx(kin.det_A_normalized(A, ns.sim.robot), rel=1e-12)
        assert list(p.kin[-1].zeta) == q[ZETA_IDX].tolist()
        # joint_states names and efforts: 9 joints, efforts of the actuated ones = applied efforts
        np.testing.assert_array_equal(p.joints[n * DT_NS][2][[1, 4, 7]], p.efforts[(n - 1) * DT_NS][:3])
        st = ns.call(GetSimulationState, "/" + SERVICES["get_simulation_state"], GetSimulationState.Request())
        assert st.state == GetSimulationState.Response.STATE_FINISHED and st.step == n
    finally:
        ns.close()


def test_lockstep_is_deterministic_whatever_the_interleaving(ros_domain):
    """Two runs give identical joint states, also when the planner publishes just in time
    instead of ahead (a different interleaving of the three nodes' messages)."""
    n = 120
    runs = []
    for lookahead in (20, 20, 0):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=ros_domain)
        ns = NodeSet(ctx, sim=[("end_time", n * DT)], planner=[("lookahead_steps", lookahead)])
        try:
            ns.spin_until(lambda ns=ns: ns.sim.loop.run.finished)
            ns.spin_for(0.1)
            runs.append({k: v[0] for k, v in ns.probe.joints.items()})
        finally:
            ns.close()
            rclpy.try_shutdown(context=ctx)
    assert len(runs[0]) == n + 1
    for r in runs[1:]:
        assert r.keys() == runs[0].keys()
        for k in r:
            np.testing.assert_array_equal(r[k], runs[0][k])


# ----------------------------------------------------------------------------- disturbance
def _step(ns, steps):
    k0 = ns.sim.loop.k
    r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"], StepSimulation.Request(steps=steps))
    assert r.success, r.message
    ns.spin_until(lambda: ns.sim.loop.k == k0 + steps)


def test_disturbance_service_changes_the_response_and_clearing_restores_it(ros_context):
    n1, n2 = 100, 250
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        req = InjectDisturbance.Request(wrench=Wrench(), start_time=0.0, duration=-1.0, ramp=0.0)
        req.wrench.torque.z = 0.5
        r = ns.call(InjectDisturbance, "/" + SERVICES["inject_disturbance"], req)
        assert r.success and r.id > 0, r.message
        _step(ns, n1)  # returns at once; applied by sim time while stepping
        alpha_dist = ns.sim.loop.state.pose[2]
        c = ns.call(ClearDisturbance, "/" + SERVICES["clear_disturbance"], ClearDisturbance.Request(id=r.id))
        assert c.success and c.cleared == 1
        _step(ns, n2)
        alpha_cleared = ns.sim.loop.state.pose[2]
        joints = {k: v[0] for k, v in ns.probe.joints.items()}
    finally:
        ns.close()
    # truths: the ROS-free loop without disturbance, and with it for exactly the first n1 periods
    big = 10**9
    refd = core_run(n1 + n2, ((0, n1, (0.0, 0.0, 0.5)),))
    for s, q in joints.items():
        np.testing.assert_array_equal(q, refd[s][:9])
    # the platform orientation alpha: with the torque on it turns away from the undisturbed
    # response; once cleared it returns towards it, where keeping the torque does not
    free = core_run(n1 + n2)
    alpha_free_on, alpha_free_end = free[n1 * DT_NS][11], free[(n1 + n2) * DT_NS][11]
    alpha_kept_end = core_run(n1 + n2, ((0, big, (0.0, 0.0, 0.5)),))[(n1 + n2) * DT_NS][11]
    dev_on = abs(alpha_dist - alpha_free_on)
    dev_end = abs(alpha_cleared - alpha_free_end)
    dev_kept = abs(alpha_kept_end - alpha_free_end)
    assert dev_on > 2e-3
    assert dev_end < 0.6 * dev_on
    assert dev_end < 0.35 * dev_kept


# ----------------------------------------------------------------------------- bad requests
def test_bad_requests_are_rejected_with_reasons_and_nothing_dies(ros_context):
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        inject = "/" + SERVICES["inject_disturbance"]

        def ask(**kw):
            req = InjectDisturbance.Request(wrench=Wrench(), start_time=kw.pop("start_time", -1.0),
                                            duration=kw.pop("duration", -1.0), ramp=kw.pop("ramp", 0.0))
            for k, v in kw.items():
                part, comp = k.split("_")
                setattr(getattr(req.wrench, part), comp, v)
            return ns.call(InjectDisturbance, inject, req)

        for kw, word in ((dict(torque_z=math.nan), "finite"), (dict(force_x=math.inf), "finite"),
                         (dict(force_z=1.0), "planar"), (dict(torque_x=0.1), "planar"),
                         (dict(force_x=1e7), "max_force"), (dict(torque_z=-1e4), "max_torque"),
                         (dict(torque_z=0.1, ramp=-1.0), "ramp"), (dict(torque_z=0.1, duration=math.nan), "finite")):
            r = ask(**kw)
            assert not r.success and r.id == 0, kw
            assert word in r.message, (kw, r.message)
        assert ns.call(ClearDisturbance, "/" + SERVICES["clear_disturbance"], ClearDisturbance.Request(id=999)).success is False
        r = ns.call(ResetSimulation, "/" + SERVICES["reset_simulation"], ResetSimulation.Request(pose=[5.0, 0.0, 0.0]))
        assert not r.success and "rejected" in r.message
        r = ns.call(ResetSimulation, "/" + SERVICES["reset_simulation"], ResetSimulation.Request(pose=[math.nan, 0, 0]))
        assert not r.success
        r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"], StepSimulation.Request(steps=0))
        assert not r.success
        r = ns.call(SetSimulationState, "/" + SERVICES["set_simulation_state"], SetSimulationState.Request(state=7))
        assert not r.success
        # non-finite efforts on the topic are ignored: the simulator neither steps on them nor
        # publishes NaN. They answer the state it waits on, after the controller's answer: taken,
        # they would be the efforts of the next step.
        _step(ns, 1)
        ns.spin_until(lambda: DT_NS in ns.probe.efforts)
        answer = ns.probe.efforts[DT_NS].copy()  # the controller's (the probe records the bad ones too)
        pub = ns.client.create_publisher(JointState, TOPICS["efforts"], control_qos(10))
        ns.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0)
        for bad in (JointState(name=["theta_1"], effort=[math.nan]), JointState(name=["nonsense"], effort=[1.0]),
                    JointState(effort=[0.0, math.inf, 0.0, 0.0, 0.0, 0.0])):
            bad.header.stamp.nanosec = DT_NS
            pub.publish(bad)
        ns.spin_for(0.3)
        assert ns.sim.loop.k == 1
        _step(ns, 1)
        ns.spin_until(lambda: 2 * DT_NS in ns.probe.joints)
        position, velocity, effort = ns.probe.joints[2 * DT_NS]
        assert np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))
        np.testing.assert_array_equal(effort[[1, 4, 7]], answer[:3])
        # controller gains: validated, rejected with the reason, valid ones accepted
        res = ns.set_params(ns.controller, **{"rotary.p": -5.0})[0]
        assert not res.successful and res.reason
        res = ns.set_params(ns.controller, **{"linear.d": math.nan})[0]
        assert not res.successful
        res = ns.set_params(ns.controller, **{"rotary.antiwindup_strategy": "bogus"})[0]
        assert not res.successful and "rotary.antiwindup_strategy" in res.reason
        res = ns.set_params(ns.controller, control_period=0.001)[0]
        assert not res.successful
        assert ns.set_params(ns.controller, **{"rotary.p": 150.0})[0].successful
        ctl = ns.controller.controller
        assert (ctl._pending_cfg or ctl.config).rotary.p == 150.0  # pending until the next period
        # the planner: an unreachable goal and a bad path are rejected with reasons
        poses = [0.15, 0.0, 0.436, 0.9, 0.0, 0.5]
        res = ns.set_params(ns.planner, **{"path.poses": poses})[0]
        assert not res.successful and "unreachable" in res.reason, res.reason
        res = ns.set_params(ns.planner, **{"path.durations": [-0.3]})[0]
        assert not res.successful and "durations" in res.reason
        res = ns.set_params(ns.planner, strategy="nonsense")[0]
        assert not res.successful
        ok = ns.set_params(ns.planner, **{"path.poses": [0.15, 0.0, 0.436, 0.0, 0.05, 0.5]})[0]
        assert ok.successful, ok.reason
        # still alive: it answers and still steps
        st = ns.call(GetSimulationState, "/" + SERVICES["get_simulation_state"], GetSimulationState.Request())
        assert st.state == GetSimulationState.Response.STATE_PAUSED
        k0 = ns.sim.loop.k
        _step(ns, 5)
        assert all(np.all(np.isfinite(v[0])) and np.all(np.isfinite(v[2])) for v in ns.probe.joints.values())
        # the new gain acts: on the topic, the rotary P terms are 150 times the errors (in the answers
        # to the states of the five steps; the state at k0 was answered before the change)
        stamps = [(k0 + j) * DT_NS for j in range(1, 6)]
        ns.spin_until(lambda: all(st in ns.probe.ctl for st in stamps))
        for st in stamps:
            cs = ns.probe.ctl[st]
            np.testing.assert_allclose(np.array(cs.p_term[:3]), 150.0 * np.array(cs.error[:3]), rtol=1e-12, atol=0)
        assert np.abs(np.array(ns.probe.ctl[stamps[-1]].error[:3])).max() > 0.0
    finally:
        ns.close()


def test_unreachable_planned_pose_holds_the_last_valid_setpoint(ros_context):
    """A path whose goal leaves the workspace (configured at start): reported, last valid setpoint held.

    Truths: the kinematics on the planned path (unreachable from the first held stamp on; the
    last valid setpoint is the IK of the pose planned for it), not the planner's own output."""
    poses = [0.15, 0.0, math.radians(25.0), 0.60, 0.0, math.radians(25.0)]
    planner_params = [("path.poses", poses), ("path.durations", [0.01]), ("path.holds", [0.0, 0.1]),
                      ("strategy", "none")]
    ns = NodeSet(ros_context, sim=[("end_time", 200 * DT)], planner=planner_params)
    try:
        diag = []
        from diagnostic_msgs.msg import DiagnosticArray

        sps: dict[int, ActuatorSetpoints] = {}
        ns.probe.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], diag.append, control_qos(100))
        ns.probe.node.create_subscription(ActuatorSetpoints, TOPICS["setpoints"],
                                          lambda m: sps.__setitem__(stamp_ns(m.header.stamp), m), control_qos(1000))
        ns.spin_until(lambda: ns.sim.loop.run.finished)
        ns.spin_for(0.2)
        last = max(sps)
        assert last >= 200 * DT_NS
        msgs = [s.message for d in diag for s in d.status]
        assert any("unreachable" in m for m in msgs), msgs
        stamps = sorted(sps)
        assert stamps[0] == 0 and all(b - a == DT_NS for a, b in zip(stamps, stamps[1:]))
        status = [sps[k].status for k in stamps]
        held = status.index(ActuatorSetpoints.STATUS_HOLDING)
        assert held > 0 and set(status[:held]) == {ActuatorSetpoints.STATUS_OK}
        assert set(status[held:]) == {ActuatorSetpoints.STATUS_HOLDING}  # once unreachable, for good
        assert stamps[held] <= 150 * DT_NS
        pp = load_planner_params(CONFIG / "planner.yaml")
        pp.update(dict(planner_params))
        path = Planner.from_params(pp).path
        robot = ns.sim.robot
        with pytest.raises(UnreachablePoseError):
            kin.inverse_kinematics(robot, path.evaluate(stamps[held] * 1e-9)[0], np.zeros(3), (1, 1, 1))
        valid = sps[stamps[held - 1]]
        theta, _ = kin.inverse_kinematics(robot, path.evaluate(stamps[held - 1] * 1e-9)[0], np.zeros(3), (1, 1, 1))
        np.testing.assert_allclose(np.array(valid.position), np.r_[theta, 0.0, 0.0, 0.0], rtol=0, atol=1e-12)
        # every held setpoint is that last valid position (finite: NaN == NaN would pass
        # assert_array_equal) at rest
        for k in stamps[held:]:
            h = sps[k]
            assert np.all(np.isfinite(h.position)), k
            np.testing.assert_array_equal(np.array(h.position), np.array(valid.position))
            np.testing.assert_array_equal(np.array(h.velocity), 0.0)
            np.testing.assert_array_equal(np.array(h.acceleration), 0.0)
    finally:
        ns.close()


def test_reset_restarts_plan_and_controller_and_repeats_the_run(ros_context):
    """ResetSimulation: time jumps back to 0, the planner and the controller restart on the
    jump, and the run after the reset repeats the first one exactly (lockstep determinism)."""
    n = 80
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        _step(ns, n)
        ns.spin_until(lambda: len(ns.probe.joint_list) >= n + 1)
        first = list(ns.probe.joint_list)
        r = ns.call(ResetSimulation, "/" + SERVICES["reset_simulation"], ResetSimulation.Request())
        assert r.success, r.message
        assert ns.sim.loop.k == 0 and ns.sim.loop.state.t == 0.0
        _step(ns, n)
        ns.spin_until(lambda: len(ns.probe.joint_list) >= 2 * (n + 1))
        second = ns.probe.joint_list[n + 1:]
    finally:
        ns.close()
    assert [s for s, _ in first] == [k * DT_NS for k in range(n + 1)]
    assert [s for s, _ in second] == [s for s, _ in first]
    for (_, a), (_, b) in zip(first, second):
        np.testing.assert_array_equal(a, b)


def test_tf_frames_follow_the_state_at_the_decimated_rate(ros_context):
    """/tf every tf_decimation periods, stamped with sim time, the platform at the simulated pose;
    /tf_static (transient local) reaches a subscriber that comes after it was sent; tf_decimation
    changes at run time and bad values are refused naming the parameter."""
    from pkm_sim import frames
    from pkm_ros.interfaces import latched_qos, tf_qos

    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        ns.spin_for(0.3)  # the static frames went out at start-up
        tf, static = [], []
        ns.client.create_subscription(TFMessage, TOPICS["tf"], tf.append, tf_qos())
        ns.client.create_subscription(TFMessage, TOPICS["tf_static"], static.append, latched_qos())
        ns.spin_until(lambda: static)
        ns.spin_for(0.3)
        robot = ns.sim.robot
        assert len(static) == 1 and [t.child_frame_id for t in static[0].transforms] == list(frames.STATIC_FRAMES)
        for i, t in enumerate(static[0].transforms):
            np.testing.assert_allclose((t.transform.translation.x, t.transform.translation.y), robot.base_point(i),
                                       atol=1e-15)
        _step(ns, 10)
        ns.spin_until(lambda: any(stamp_ns(m.transforms[0].header.stamp) == 10 * DT_NS for m in tf))
        pose = ns.sim.loop.state.pose
        last = {t.child_frame_id: t for t in tf[-1].transforms}
        assert all(t.header.frame_id == "world" for t in last.values()) and list(last) == list(frames.DYNAMIC_FRAMES)
        assert (last["platform"].transform.translation.x, last["platform"].transform.translation.y) == tuple(pose[:2])
        assert last["platform"].transform.rotation.z == pytest.approx(math.sin(0.5 * pose[2]), abs=1e-15)
        for bad in (-1, 2_000_000):
            res = ns.set_params(ns.sim, tf_decimation=bad)[0]
            assert not res.successful and "tf_decimation" in res.reason and str(bad) in res.reason, res.reason
        assert ns.set_params(ns.sim, tf_decimation=3)[0].successful
        _step(ns, 8)
        assert ns.set_params(ns.sim, tf_decimation=0)[0].successful  # off
        _step(ns, 4)
        ns.spin_for(0.3)
        stamps = [stamp_ns(m.transforms[0].header.stamp) // DT_NS for m in tf]
        assert stamps == [0, 5, 10, 12, 15, 18], stamps  # every 5 (default), then every 3 from k = 11 on, then none
    finally:
        ns.close()


def test_run_time_gain_change_applies_from_the_next_step(ros_context):
    n = 60
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        _step(ns, n)
        assert ns.set_params(ns.controller, **{"rotary.p": 0.0, "rotary.i": 0.0, "rotary.d": 0.0})[0].successful
        _step(ns, 1)
        ns.spin_until(lambda: n * DT_NS in ns.probe.ctl)
        cs = ns.probe.ctl[n * DT_NS]
        assert np.all(np.array(cs.p_term)[:3] == 0.0) and np.all(np.array(cs.d_term)[:3] == 0.0)
        prev = ns.probe.ctl[(n - 1) * DT_NS]
        assert np.any(np.array(prev.p_term)[:3] != 0.0)
    finally:
        ns.close()


def test_bag_types_are_the_types_the_middleware_advertises(ros_context):
    """The rosbags definitions registered from the .msg and .action text (and rosbags' own ROS 2
    tf2_msgs) hash to what rosidl generated."""
    from rclpy.action import ActionServer

    from pkm_msgs.action import MoveTo
    from pkm_msgs.msg import GoalProgress
    from pkm_tools.bag import typestore

    node = rclpy.create_node("hashes", context=ros_context)
    server = ActionServer(node, MoveTo, "move_to", lambda goal: MoveTo.Result())
    try:
        store = typestore()
        info = node.get_publishers_info_by_topic("/move_to/_action/feedback")
        assert str(info[0].topic_type_hash) == store.hash_rihs01("pkm_msgs/action/MoveTo_FeedbackMessage")
        names = {"f": (GoalProgress, "pkm_msgs/msg/GoalProgress"),
                 "a": (KinematicState, "pkm_msgs/msg/KinematicState"),
                 "b": (ActuatorSetpoints, "pkm_msgs/msg/ActuatorSetpoints"),
                 "c": (ControllerState, "pkm_msgs/msg/ControllerState"),
                 "d": (JointState, "sensor_msgs/msg/JointState"),
                 # the venv's tf2_msgs is built from scripts/tf2_msgs: the same type as ROS 2's
                 "e": (TFMessage, "tf2_msgs/msg/TFMessage")}
        for topic, (cls, _) in names.items():
            node.create_publisher(cls, topic, 10)
        for topic, (_, tname) in names.items():
            info = node.get_publishers_info_by_topic("/" + topic)
            assert info, topic
            assert str(info[0].topic_type_hash) == store.hash_rihs01(tname), tname
    finally:
        server.destroy()
        node.destroy_node()


def test_markers_draw_the_mechanism_and_its_margin():
    from builtin_interfaces.msg import Time
    from visualization_msgs.msg import Marker

    from pkm_sim.robot import load_robot
    from pkm_sim.ros.markers import mechanism_markers

    robot = load_robot("3prrr")
    pose = np.array([0.05, 0.02, 0.4])
    zeta = np.array([0.05, -0.03, 0.01])
    theta, beta = kin.inverse_kinematics(robot, pose, zeta, (1, 1, 1))
    q = np.zeros(12)
    q[ZETA_IDX], q[THETA_IDX], q[BETA_IDX], q[POSE_IDX] = zeta, theta, beta, pose
    by_ns = {m.ns: m for m in mechanism_markers(robot, q, 1.2, np.zeros(3), Time(), "world").markers}
    # the platform triangle is at the platform points of the pose: [x, y] + h e(alpha + gamma_i + pi/2)
    C = np.array([[p.x, p.y] for p in by_ns["platform"].points])
    np.testing.assert_allclose(C, kin.platform_points(robot, pose), atol=1e-12)
    A = np.array([[p.x, p.y] for p in by_ns["sliders"].points])
    np.testing.assert_allclose(A, kin.base_points(robot, zeta), atol=1e-12)
    assert by_ns["platform"].color.g > 0.9 and by_ns["platform"].color.r < 0.1  # far from type II: green
    assert by_ns["disturbance_force"].action == Marker.DELETE and by_ns["disturbance_torque"].action == Marker.DELETE
    near = {m.ns: m for m in mechanism_markers(robot, q, 0.0, np.array([1.0, 0.0, 0.2]), Time(), "w").markers}
    assert near["platform"].color.r > 0.9 and near["platform"].color.g < 0.1  # on the singularity: red
    arrow = near["disturbance_force"].points
    assert near["disturbance_force"].action == Marker.ADD and arrow[1].x > arrow[0].x  # along +x
    assert near["disturbance_torque"].action == Marker.ADD and len(near["disturbance_torque"].points) > 10
    assert all(m.header.frame_id == "w" for m in near.values())


def test_docs_list_every_parameter_topic_and_service():
    from pkm_tools import ros_doc

    text = ros_doc.doc_path().read_text()
    assert ros_doc.generated_section(text) == ros_doc.parameter_tables(), \
        "docs/ros.md is stale: run python -m pkm_tools.ros_doc --write"
    for name in (*TOPICS.values(), *SERVICES.values(), *ACTIONS.values()):
        assert f"`{name}`" in text, name


# ----------------------------------------------------------------------------- late answers
def test_realtime_simulator_ignores_late_and_out_of_order_efforts(ros_context):
    """Realtime: efforts answering a state more than MAX_EFFORT_AGE_PERIODS periods old, older than
    the applied ones, or not simulated yet are ignored, and held ones go stale after as many periods
    (a late or held answer is a loop delay)."""
    from rclpy.parameter import Parameter

    from pkm_ros import cdr
    from pkm_sim.robot import ACTUATOR_NAMES
    from pkm_sim.ros.node import MAX_EFFORT_AGE_PERIODS, SimulatorNode

    node = SimulatorNode(context=ros_context, parameter_overrides=[Parameter("mode", value="realtime")])
    try:
        loop = node.loop
        dt = loop.dt_ns
        loop.stamp = 20 * dt  # as if 20 periods were simulated

        def send(k, value):
            node._on_efforts(cdr.encode_joint_state(k * dt, ACTUATOR_NAMES, (), (), [value] * 6))
            return float(loop._last_effort[0])

        assert send(20 - MAX_EFFORT_AGE_PERIODS - 1, 1.0) == 0.0  # late: not applied
        assert send(21, 1.0) == 0.0  # a state not simulated yet
        assert send(20 - MAX_EFFORT_AGE_PERIODS, 2.0) == 2.0  # just in time
        assert send(20 - MAX_EFFORT_AGE_PERIODS, 3.0) == 3.0  # the same state again (its latest answer)
        assert send(19, 4.0) == 4.0
        assert send(18, 5.0) == 4.0  # out of order
        loop.stamp = (19 + MAX_EFFORT_AGE_PERIODS) * dt
        assert loop._held_efforts_fresh()[0]  # held while the state they answer is recent
        loop.stamp += dt
        assert not loop._held_efforts_fresh()[0]  # then stale: zero efforts are applied
        loop.stamp = 0
        assert loop.reset_to(*loop.initial)[0]  # a reset: answers to the new run's states apply again
        assert send(0, 6.0) == 6.0
    finally:
        node.destroy_node()


def test_fast_path_controller_answers_only_the_newest_queued_state(ros_context):
    """States queued while the controller was busy are superseded: one PID step, for the newest."""
    from pkm_control.ros.node import ControllerNode
    from pkm_ros import cdr
    from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES

    node = ControllerNode(context=ros_context, fast_path=True)
    try:
        for k in range(1, 6):  # a backlog of states, their setpoints already there
            node._on_setpoint(cdr.encode_actuator_setpoints(k * DT_NS, 0, ACTUATOR_NAMES, [0.0] * 6, [0.0] * 6,
                                                            [0.0] * 6, (), (), ()))
        for k in range(1, 6):
            node._on_state(cdr.encode_joint_state(k * DT_NS, JOINT_NAMES, [0.01] * 9, [0.0] * 9, [0.0] * 9))
        assert node.policy.steps == 0  # the answer waits until the queue is taken
        node.on_hot_batch()
        assert node.policy.steps == 1 and node._pairs.last == 5 * DT_NS
        node.on_hot_batch()
        assert node.policy.steps == 1  # answered once
    finally:
        node.destroy_node()
