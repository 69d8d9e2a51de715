"""Bad input is refused with one line: every ``pkm`` verb checks its
arguments before sending anything (one line, exit 2), every service checks its fields on
its own side, start-up parameters are converted where exact and otherwise refused on one
line, unknown names are errors naming the nearest valid one, a failed run exits non-zero,
setpoints beyond the robot are limited and answered at once, the clamp warning is throttled.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import rclpy
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from pkm_msgs.srv import ClearDisturbance, GetSimulationState, InjectDisturbance, StepSimulation
from pkm_ros import cdr
from pkm_sim.errors import ConfigError
from pkm_sim.robot import ACTUATOR_NAMES, load_robot
from pkm_ros.interfaces import SERVICES, TOPICS
from pkm_ros.parameters import coerce_parameter_value
from pkm_ros.stamps import stamp_ns
from pkm_tools.cli import build_parser, main as pkm_main
from pkm_tools.launch.overrides import check_until, checked_overrides

from ros_helpers import DT_NS, NodeSet

PKM = [sys.executable, "-m", "pkm_tools.cli"]
DOUBLE, INTEGER, STRING, DOUBLE_ARRAY = 3, 2, 4, 8  # rcl_interfaces/ParameterType


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


# ----------------------------------------------------------------------------- pkm verbs
@pytest.mark.parametrize("args, word", [
    (["sim", "step", "-5"], "steps"),
    (["sim", "step", "0"], "steps"),
    (["sim", "step", str(2**64 - 1)], "steps"),
    (["disturb", "--clear", "--id", "-3"], "id"),
    (["disturb", "--clear", "--id", str(2**32)], "id"),
    (["disturb", "--mz", "0.1", "--duration", "0"], "duration"),
    (["disturb", "--mz", "nan"], "nan"),
    (["disturb", "--fz", "1.0"], "force.z"),
    (["launch", "--until", "-1"], "until"),
    (["launch", "--until", "0"], "until"),
    (["topic", "echo", "joint_states", "-n", "-2"], "count"),
    (["--domain-id", "300", "sim", "state"], "domain-id"),
])
def test_pkm_verbs_refuse_bad_arguments_before_sending(ros_domain, args, word):
    """One line on stderr, exit 2, at once: nothing was sent (no node set runs in this domain;
    a request would wait for the service and fail with exit 1, a launch would start processes)."""
    p = subprocess.run(PKM + args, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (args, p.returncode, p.stderr[-2000:])
    err = _lines(p.stderr)
    assert len(err) == 1 and word in err[0], (args, p.stderr)
    assert "Traceback" not in p.stderr and p.stdout == ""


def test_bag_record_refuses_an_unknown_topic_before_it_records(ros_domain, tmp_path):
    """A topic name that is not the node set's (a typo) is one line naming it and the nearest
    valid name, exit 2, and no bag: it was silently left out of the recording."""
    bag = tmp_path / "bag"
    p = subprocess.run(PKM + ["bag", "record", str(bag), "--topics", "joint_states", "joint_state"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    err = _lines(p.stderr)
    assert len(err) == 1 and "'joint_state'" in err[0] and "did you mean 'joint_states'" in err[0], p.stderr
    assert not bag.exists()


def test_bag_topics_are_named_by_key_or_topic():
    from pkm_tools.bag import default_topics

    want = {"/joint_states": "sensor_msgs/msg/JointState", "/pkm/setpoints": "pkm_msgs/msg/ActuatorSetpoints",
            "/pkm/actuator_efforts": "sensor_msgs/msg/JointState"}
    assert default_topics(["joint_states", "/pkm/setpoints", "pkm/actuator_efforts"]) == want
    assert len(default_topics()) == 17
    with pytest.raises(ValueError, match="'/pkm/setpoint'.*did you mean '/pkm/setpoints'"):
        default_topics(["/pkm/setpoint"])


@pytest.mark.parametrize("value, expected", [("-.inf", -math.inf), ("-1", -1), ("-1e-3", -1e-3), ("-2.5", -2.5)])
def test_negative_values_are_values(value, expected):
    """``pkm param set controller rotary.u_clamp_min -.inf`` needs no ``--``; nor ``--fx -1e3``."""
    import yaml

    a = build_parser().parse_args(["param", "set", "controller", "rotary.u_clamp_min", value])
    assert coerce_parameter_value("rotary.u_clamp_min", yaml.safe_load(a.value), DOUBLE) == expected
    if math.isfinite(expected):
        assert build_parser().parse_args(["disturb", "--fx", "-1e3", "--mz", value]).mz == float(expected)


def test_simulator_services_check_their_fields(ros_context):
    """The service side refuses what a client other than ``pkm`` may send: steps = 2^64-1 (what
    the old client sent for -5), an id beyond the range, a disturbance of duration 0."""
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        ns.spin_until(lambda: ns.sim.loop.started or ns.sim.loop.run.status.startswith("paused"), 30.0)
        r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"], StepSimulation.Request(steps=2**64 - 1))
        assert not r.success and "steps" in r.message and "1000000000" in r.message, r.message
        assert ns.sim.loop.run.steps_left == 0
        r = ns.call(ClearDisturbance, "/" + SERVICES["clear_disturbance"], ClearDisturbance.Request(id=2**32 - 1))
        assert not r.success and "id" in r.message and "2147483647" in r.message, r.message
        req = InjectDisturbance.Request(start_time=-1.0, duration=0.0, ramp=0.0)
        req.wrench.torque.z = 0.1
        r = ns.call(InjectDisturbance, "/" + SERVICES["inject_disturbance"], req)
        assert not r.success and "duration" in r.message and r.id == 0
        st = ns.call(GetSimulationState, "/" + SERVICES["get_simulation_state"], GetSimulationState.Request())
        assert st.state == GetSimulationState.Response.STATE_PAUSED and st.step == 0 and st.failure == ""
    finally:
        ns.close()


def test_a_disturbance_at_the_default_start_time_acts_now_and_one_in_the_past_is_refused(ros_context):
    """``ros2 service call .../inject_disturbance "{wrench: {torque: {z: 0.3}}, duration: 0.5}"`` at sim
    time t > 0: start_time's default 0 means now (the wrench acts from t, it was scheduled at t = 0,
    long past, with success=True); a window that would end before t is refused, naming t; a reader
    that joins after the wrench was published still gets the wrench acting now (transient local, as
    ``pkm topic echo`` subscribes to it)."""
    from geometry_msgs.msg import WrenchStamped

    from pkm_tools.cli.topic import echo_qos

    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    try:
        r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"], StepSimulation.Request(steps=100))
        assert r.success, r.message
        ns.spin_until(lambda: ns.sim.loop.k == 100, 60.0)
        assert ns.sim.loop.stamp == 100 * DT_NS
        req = InjectDisturbance.Request(duration=0.5)  # start_time and ramp at their defaults: 0
        req.wrench.torque.z = 0.3
        r = ns.call(InjectDisturbance, "/" + SERVICES["inject_disturbance"], req)
        assert r.success and "from t = 0.02 s for 0.5 s" in r.message, r.message
        assert ns.sim.loop.disturbances.wrench_at(100 * DT_NS).tolist() == [0.0, 0.0, 0.3]
        past = InjectDisturbance.Request(start_time=0.001, duration=0.005)
        past.wrench.torque.z = 0.3
        r = ns.call(InjectDisturbance, "/" + SERVICES["inject_disturbance"], past)
        assert not r.success and r.id == 0 and "would end at t = 0.006 s" in r.message, r.message
        assert "before the current sim time t = 0.02 s" in r.message, r.message
        r = ns.call(StepSimulation, "/" + SERVICES["step_simulation"], StepSimulation.Request(steps=1))
        assert r.success, r.message
        ns.spin_until(lambda: ns.sim.loop.k == 101, 30.0)
        got: list = []
        qos = echo_qos(ns.client, "/" + TOPICS["disturbance"])
        late = ns.client.create_subscription(WrenchStamped, TOPICS["disturbance"], got.append, qos)
        ns.spin_until(lambda: got, 10.0)
        assert got[-1].wrench.torque.z == 0.3 and stamp_ns(got[-1].header.stamp) == 101 * DT_NS  # (published with the next state)
        ns.client.destroy_subscription(late)
    finally:
        ns.close()


def test_ros2_param_set_of_an_integer_for_a_double_is_converted(ros_context):
    """What ``ros2 param set /controller rotary.p 120`` sends: a SetParameters request whose
    ParameterValue is an INTEGER for a parameter declared DOUBLE, over DDS to the running node.
    rclpy refused it ("Wrong parameter type, expected '3' got '2'"); the node's pre-set callback
    converts it where exact (and a double 2.0 for an integer), a string stays refused."""
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from pkm_control.ros.node import ControllerNode

    node = ControllerNode(context=ros_context)
    client = rclpy.create_node("ros2cli", context=ros_context, start_parameter_services=False)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(client)
    cli = client.create_client(SetParameters, "/controller/set_parameters")

    def send(name, **value):
        fut = cli.call_async(SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(**value))]))
        t0 = time.monotonic()
        while not fut.done():
            assert time.monotonic() - t0 < 10.0
            ex.spin_once(timeout_sec=0.05)
        return fut.result().results[0]

    try:
        t0 = time.monotonic()
        while not cli.service_is_ready():
            assert time.monotonic() - t0 < 10.0
            ex.spin_once(timeout_sec=0.05)
        r = send("rotary.p", type=ParameterType.PARAMETER_INTEGER, integer_value=120)
        assert r.successful, r.reason
        p = node.get_parameter("rotary.p")
        assert p.type_ == Parameter.Type.DOUBLE and p.value == 120.0 and isinstance(p.value, float)
        r = send("state_decimation", type=ParameterType.PARAMETER_DOUBLE, double_value=2.0)
        assert r.successful and node.get_parameter("state_decimation").value == 2, r.reason
        r = send("rotary.p", type=ParameterType.PARAMETER_STRING, string_value="fast")
        assert not r.successful and node.get_parameter("rotary.p").value == 120.0
        r = send("rotary.p", type=ParameterType.PARAMETER_INTEGER, integer_value=-3)  # converted, then range-checked
        assert not r.successful and "rotary.p" in r.reason and "-3.0" in r.reason, r.reason
    finally:
        ex.shutdown()
        client.destroy_node()
        node.destroy_node()


_BAD_YAML = "/**:\n  ros__parameters:\n    robot: [3prrr\n"  # a flow sequence never closed


def test_a_yaml_syntax_error_in_any_file_the_tools_read_is_one_line_with_line_and_column(ros_domain, tmp_path):
    """Scenario (``pkm launch``), study (``pkm sweep``), ``--params-file`` and robot file (a node): one
    line naming the file, the line and column, what was expected; exit 2; nothing started (the
    scenario gave a 40-line PyYAML traceback, exit 1)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(_BAD_YAML)
    study = tmp_path / "study.yaml"
    study.write_text("name: s\nseed: [1\n")
    node = [sys.executable, "-m", "pkm_sim.ros.node", "--ros-args"]
    cases = [(PKM + ["launch", str(bad), "--log-dir", str(tmp_path / "logs")], "scenario", "line 4, column 1"),
             (PKM + ["sweep", str(study), "--out", str(tmp_path / "out")], "study file", "line 3, column 1"),
             (node + ["--params-file", str(bad)], "--params-file", "line 4, column 1"),
             (node + ["-p", f"robot:={bad}"], "robot description", "line 4, column 1")]
    procs = [(cmd, what, where, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
             for cmd, what, where in cases]
    for cmd, what, where, p in procs:
        out, err = p.communicate(timeout=120)
        lines = _lines(out + err)
        assert p.returncode == 2 and len(lines) == 1, (cmd, p.returncode, out + err)
        for word in (what, where, "expected ',' or ']'", "not valid YAML"):
            assert word in lines[0], (cmd, lines[0])
        assert str(bad) in lines[0] or str(study) in lines[0], lines[0]
    assert not (tmp_path / "logs").exists() and not (tmp_path / "out").exists()  # nothing started


def test_recording_into_an_existing_bag_is_refused_before_anything_starts(ros_domain, tmp_path):
    """``pkm launch --record DIR`` and ``pkm bag record DIR`` where DIR holds a bag: one line, exit 2,
    no node started, the old bag as it was (the nodes started, then rosbags' WriterError, exit 1)."""
    old = tmp_path / "old"
    old.mkdir()
    files = {"metadata.yaml": "rosbag2_bagfile_information: {version: 9}\n", "old_0.mcap": "\x89MCAP0\r\n"}
    for name, text in files.items():
        (old / name).write_text(text)
    before = {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in old.iterdir()}
    for args in (["launch", "--record", str(old), "--log-dir", str(tmp_path / "logs")], ["bag", "record", str(old)]):
        p = subprocess.run(PKM + args, capture_output=True, text=True, timeout=120)
        err = _lines(p.stderr + p.stdout)
        assert p.returncode == 2 and len(err) == 1, (args, p.returncode, p.stderr[-2000:])
        assert str(old) in err[0] and "already holds a bag" in err[0], err
    assert {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in old.iterdir()} == before
    assert not (tmp_path / "logs").exists()


# ----------------------------------------------------------------------------- parameter values and names
def test_values_are_converted_to_the_declared_type_where_exact():
    assert coerce_parameter_value("rotary.p", 100, DOUBLE) == 100.0
    assert isinstance(coerce_parameter_value("rotary.p", 100, DOUBLE), float)
    assert coerce_parameter_value("substeps", 2.0, INTEGER) == 2
    assert coerce_parameter_value("disturbance.wrench", [0, 0, 1], DOUBLE_ARRAY) == [0.0, 0.0, 1.0]
    for value, ptype, words in ((2.5, INTEGER, "an integer"), ("fast", DOUBLE, "floating-point"),
                                (True, DOUBLE, "floating-point"), (3, STRING, "a string")):
        with pytest.raises(ValueError, match=words):
            coerce_parameter_value("x", value, ptype)


def test_launch_set_names_and_types_are_checked():
    ov = checked_overrides({"controller": {"rotary.p": 100}}, ("simulator", "planner", "controller"))
    assert ov["controller"]["rotary.p"] == 100.0 and isinstance(ov["controller"]["rotary.p"], float)
    with pytest.raises(ConfigError, match="no_such_param"):
        checked_overrides({"simulator": {"no_such_param": 1.0}}, ("simulator", "planner", "controller"))
    with pytest.raises(ConfigError, match="did you mean 'simulator'"):
        checked_overrides({"simlator": {"end_time": 1.0}}, ("simulator", "planner", "controller"))
    with pytest.raises(ConfigError, match="did you mean 'end_time'"):
        checked_overrides({"simulator": {"end_tim": 1.0}}, ("simulator", "planner", "controller"))
    with pytest.raises(ConfigError, match="substeps"):
        checked_overrides({"simulator": {"substeps": 0}}, ("simulator", "planner", "controller"))
    for bad in (-1, 0, 0.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="until"):
            check_until(bad)
    assert check_until(0.05) == 0.05


def test_pkm_param_set_converts_to_the_declared_type(ros_context, ros_domain):
    """``pkm param set controller rotary.p 100`` sets 100.0 (the node declared a double);
    a wrong type is refused in words; an unknown name is named with the nearest."""
    from pkm_control.ros.node import ControllerNode

    node = ControllerNode(context=ros_context)
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)])
    th.start()
    try:
        assert pkm_main(["param", "set", "controller", "rotary.p", "100"]) == 0
        assert node.get_parameter("rotary.p").value == 100.0
        assert pkm_main(["param", "set", "controller", "rotary.u_clamp_min", "-1"]) == 0
        assert node.get_parameter("rotary.u_clamp_min").value == -1.0
        assert pkm_main(["param", "set", "controller", "rotary.u_clamp_min", "-.inf"]) == 0
        assert node.get_parameter("rotary.u_clamp_min").value == -math.inf
        assert pkm_main(["param", "set", "controller", "rotary.p", "fast"]) == 2
        assert pkm_main(["param", "set", "controller", "rotary.pp", "1.0"]) == 2
        assert node.get_parameter("rotary.p").value == 100.0
    finally:
        stop.set()
        th.join()
        ex.shutdown()
        node.destroy_node()


# ----------------------------------------------------------------------------- node start-up
_STARTUP_CASES = [
    ("pkm_sim.ros.node", ["-p", "control_period:=-1.0"], "control_period"),
    ("pkm_sim.ros.node", ["-p", "control_period:=0.0"], "control_period"),
    ("pkm_sim.ros.node", ["-p", "control_period:=nan"], "control_period"),
    ("pkm_sim.ros.node", ["-p", "substeps:=0"], "substeps"),
    ("pkm_sim.ros.node", ["-p", "substeps:=2.5"], "an integer"),
    ("pkm_sim.ros.node", ["-p", "qos_depth:=0"], "qos_depth"),
    ("pkm_sim.ros.node", ["--params-file", "/nonexistent/params.yaml"], "params-file"),
    ("pkm_sim.ros.node", ["-p", "robot:=/tmp"], "/tmp"),
    ("pkm_sim.ros.node", ["-p", "foo_bar:=1.0"], "foo_bar"),
    ("pkm_sim.ros.node", ["-p", "disturbance.wrench:=[0.0,0.0,1.0e12]"], "max_torque"),
    ("pkm_sim.ros.node", ["-p", "disturbance.wrench:=[0.0,0.0,0.1]", "-p", "disturbance.duration:=0.0"],
     "duration"),
    ("pkm_control.ros.node", ["-p", "qos_dept:=3"], "did you mean 'qos_depth'"),
]


def test_bad_start_up_parameters_are_one_line_and_exit_2(ros_domain):
    procs = [(args, word, subprocess.Popen([sys.executable, "-m", mod, "--ros-args", *args], stdout=subprocess.PIPE,
                                           stderr=subprocess.PIPE, text=True))
             for mod, args, word in _STARTUP_CASES]
    failures = []
    for args, word, p in procs:
        try:
            out, err = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
        errors = [ln for ln in _lines(err + out) if "ERROR" in ln or "Traceback" in ln or "Error" in ln]
        if p.returncode != 2 or len(errors) != 1 or word not in errors[0] or "Traceback" in err:
            failures.append((args, p.returncode, (err + out)[-1500:]))
    assert not failures, failures


def test_integer_for_a_double_at_start_up_is_converted(ros_context):
    from pkm_control.ros.node import ControllerNode

    node = ControllerNode(context=ros_context, parameter_overrides=[Parameter("rotary.p", value=100)])
    try:
        assert node.get_parameter("rotary.p").value == 100.0 and node.controller.config.rotary.p == 100.0
    finally:
        node.destroy_node()


# ----------------------------------------------------------------------------- failed runs
def test_a_failed_run_exits_non_zero_naming_the_node_and_why(ros_processes):
    """A torque the limits allow but the integrator cannot follow: the simulation stops with
    "did not converge"; the launcher says failed and exits 1 (it said finished, exit 0)."""
    p = ros_processes.start(PKM + ["launch", "--until", "0.05", "--set", "simulator.max_torque=100000.0",
                                   "--set", "simulator.disturbance.wrench=[0.0,0.0,100000.0]"])
    out, _ = p.communicate(timeout=180)
    text = out.decode(errors="replace")
    assert p.returncode == 1, text[-3000:]
    assert "pkm launch: failed" in text and "simulator failed" in text and "converge" in text, text[-3000:]


def test_start_up_disturbance_beyond_the_limits_fails_the_launch(ros_processes):
    p = ros_processes.start(PKM + ["launch", "--until", "0.05", "--set",
                                   "simulator.disturbance.wrench=[0.0,0.0,1.0e12]"])
    out, _ = p.communicate(timeout=180)
    text = out.decode(errors="replace")
    assert p.returncode == 1, text[-3000:]
    assert "max_torque" in text and "simulator (exit code 2)" in text and "finished" not in text, text[-3000:]


# ----------------------------------------------------------------------------- setpoints
def test_controller_answers_a_bad_setpoint_at_once_with_the_limited_one(ros_context):
    """zeta 0.5 m and NaN setpoints: the efforts for that state go out at once (no stall until
    the simulator's effort_timeout), computed from the clamped / held setpoint; reported on
    /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from pkm_control.controller import Controller
    from pkm_control.ros.node import ControllerNode
    from pkm_ros.interfaces import TOPICS, control_qos, status_qos
    from pkm_ros.stamps import stamp_ns

    node = ControllerNode(context=ros_context, fast_path=True)
    probe = rclpy.create_node("probe", context=ros_context, start_parameter_services=False)
    efforts: dict[int, np.ndarray] = {}
    diags: list[str] = []
    probe.create_subscription(JointState, TOPICS["efforts"],
                              lambda m: efforts.__setitem__(stamp_ns(m.header.stamp), np.array(m.effort)), control_qos(100))
    probe.create_subscription(DiagnosticArray, TOPICS["diagnostics"], lambda m: diags.append(m.status[0].message),
                              status_qos())
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(probe)

    def spin_until(cond, timeout=10.0):
        t0 = time.monotonic()
        while not cond() and time.monotonic() - t0 < timeout:
            ex.spin_once(timeout_sec=0.02)
        return cond()

    robot = load_robot("3prrr")
    ref = Controller(robot, node.controller.config)
    try:
        assert spin_until(lambda: node.pub_efforts.get_subscription_count() >= 1 and
                          node.pub_diag.get_subscription_count() >= 1)
        xm = [0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
        clamped = [0.1, 0.2, 0.3, robot.stroke / 2, 0.0, 0.0]  # the stroke of the robot description
        for k, sp in ((1, [0.1, 0.2, 0.3, 0.5, 0.0, 0.0]), (2, [math.nan] * 6)):
            node._on_setpoint(cdr.encode_actuator_setpoints(k * DT_NS, 0, ACTUATOR_NAMES, sp, [0.0] * 6,
                                                            [0.0] * 6, (), (), ()))
            node._on_state(cdr.encode_joint_state(k * DT_NS, ACTUATOR_NAMES, xm, [0.0] * 6, ()))
            node.on_hot_batch()
            assert node.policy.steps == k, f"no answer for the state at step {k}"
            assert spin_until(lambda k=k: k * DT_NS in efforts), f"no efforts for step {k} on the topic"
            expected = ref.step(np.array(clamped), np.zeros(6), np.array(xm), np.zeros(6))
            np.testing.assert_allclose(efforts[k * DT_NS], expected, rtol=0, atol=1e-12)
        assert node.policy.setpoints_limited == 2
        assert spin_until(lambda: any("limited" in d and "stroke" in d for d in diags)), diags
    finally:
        ex.shutdown()
        probe.destroy_node()
        node.destroy_node()


# ----------------------------------------------------------------------------- clamp warning
def test_effort_clamp_warning_is_throttled_not_once(ros_context):
    """Two bursts of clamps, CLAMP_WARNING_PERIOD + 0.5 s apart: one warning per burst (the warning
    came once per process; one on every clamp would flood the log)."""
    from pkm_sim.ros.node import CLAMP_WARNING_PERIOD, SimulatorNode

    sim = SimulatorNode(context=ros_context, parameter_overrides=[Parameter("start_paused", value=True)])
    probe = rclpy.create_node("rosout_probe", context=ros_context, start_parameter_services=False)
    got: list[str] = []
    probe.create_subscription(Log, "/rosout", lambda m: got.append(m.msg) if m.name.endswith("simulator") else None,
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                         durability=DurabilityPolicy.TRANSIENT_LOCAL))
    ex = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    ex.add_node(probe)

    def warnings() -> int:
        return sum("exceed the robot's limits" in g for g in got)

    try:
        t0 = time.monotonic()
        while probe.count_publishers("/rosout") < 1 and time.monotonic() - t0 < 10:
            ex.spin_once(timeout_sec=0.05)
        too_big = np.array([1e6, 0, 0, 0, 0, 0])
        for _ in range(2):
            t_burst = time.monotonic()
            for _ in range(20):
                sim._parse_efforts(list(ACTUATOR_NAMES), too_big)
            assert time.monotonic() - t_burst < CLAMP_WARNING_PERIOD  # (the burst lies within one period)
            time.sleep(CLAMP_WARNING_PERIOD + 0.5)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:  # every warning sent is in by now
            ex.spin_once(timeout_sec=0.05)
        assert warnings() == 2, got
    finally:
        ex.shutdown()
        probe.destroy_node()
        sim.destroy_node()


def test_topic_hz_duration_counts_from_the_first_message(ros_context, ros_domain):
    """``pkm topic hz --duration D``: D wall s from the first message, which may come well after
    the match; none within ``--wait`` s is one line and exit 1 (it printed "0 msgs" lines and
    exited 0: a run that measured nothing looked like a measurement)."""
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("late_publisher", context=ros_context)
    pub = node.create_publisher(JointState, "late_states", 10)
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    silent = subprocess.run(PKM + ["topic", "hz", "/late_states", "--duration", "1.0", "--wait", "8.0"],
                            capture_output=True, text=True, timeout=60, env=env)
    assert silent.returncode == 1 and "no message on /late_states within 8 s" in silent.stderr, silent
    p = subprocess.Popen(PKM + ["topic", "hz", "/late_states", "--duration", "1.5", "--wait", "20.0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        while pub.get_subscription_count() < 1 and p.poll() is None:
            time.sleep(0.05)
        time.sleep(3.0)  # matched; the first message comes 3 s later, beyond the 1.5 s of --duration
        t0 = time.monotonic()
        while p.poll() is None and time.monotonic() - t0 < 10.0:
            pub.publish(JointState())
            time.sleep(0.01)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
        node.destroy_node()
    assert p.returncode == 0, err
    assert "msgs per wall s" in out, out
