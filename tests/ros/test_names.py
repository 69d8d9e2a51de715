"""Node-name wildcards of parameter files and namespaces, checked against rcl and rclpy themselves.

Truths: the parameters rcl hands a real rclpy node started with ``--params-file`` in a
namespace, and rclpy's own namespace validation; plus the rules as the ROS 2 docs state
them (the table below).  No DDS traffic: each case only initialises a context and a node.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import rclpy
from builtin_interfaces.msg import Time
from rclpy.exceptions import InvalidNamespaceException
from rclpy.node import Node
from rclpy.validate_namespace import validate_namespace

from pkm_control.controller import load_controller_config
from pkm_planner.setpoints import load_planner_params
from pkm_sim.errors import ConfigError
from pkm_ros.names import namespace_remaps, node_fqn, normalize_namespace, resolve_name, resolve_topic
from pkm_sim.params import load_node_parameters, node_key_matches, node_parameters
from pkm_tools.bag import default_topics
from pkm_tools.launch import node_command

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
SCENARIOS = sorted((CONFIG / "scenarios").glob("*.yaml"))

KEYS = ["/**", "/**/simulator", "/*/simulator", "simulator", "/simulator", "/r1/simulator", "r1/simulator",
        "/r1/*", "/*", "/**/planner", "/r1/**", "/*/*/simulator"]
FQNS = ["/simulator", "/r1/simulator", "/r2/simulator", "/fleet/r1/simulator", "/planner", "/r1/planner"]


def _rcl_parameters(files, fqn: str) -> dict:
    """The parameters rcl gives a real rclpy node ``fqn`` from ``files`` (rclpy's own ones left out)."""
    ns, _, name = fqn.rpartition("/")
    args = ["--ros-args", "-r", f"__node:={name}"] + (["-r", f"__ns:={ns}"] if ns else [])
    for f in files:
        args += ["--params-file", str(f)]
    ctx = rclpy.Context()
    rclpy.init(args=args, context=ctx)
    try:
        node = Node("x", context=ctx, automatically_declare_parameters_from_overrides=True,
                    start_parameter_services=False)
        assert node.get_fully_qualified_name() == fqn
        bare = Node("bare", context=ctx, start_parameter_services=False)
        own = set(bare.get_parameters_by_prefix(""))  # use_sim_time, start_type_description_service, ...
        got = {k: p.value for k, p in node.get_parameters_by_prefix("").items() if k not in own}
        bare.destroy_node()
        node.destroy_node()
        return {k: list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v for k, v in got.items()}
    finally:
        rclpy.try_shutdown(context=ctx)


def test_wildcard_rules_as_documented():
    """The ROS 2 rules (docs.ros.org, "Parameters: wildcards"): /** any node, /**/name that name in
    any namespace, /* one token, a plain name only the root-namespace node."""
    m = node_key_matches
    assert m("/**", "/simulator") and m("/**", "/fleet/r1/planner")
    assert m("/**/simulator", "/simulator") and m("/**/simulator", "/r1/simulator")
    assert m("/**/simulator", "/fleet/r1/simulator") and not m("/**/simulator", "/r1/planner")
    assert m("simulator", "/simulator") and not m("simulator", "/r1/simulator")
    assert m("/*/simulator", "/r1/simulator") and not m("/*/simulator", "/simulator")
    assert not m("/*/simulator", "/fleet/r1/simulator")
    assert m("/r1/simulator", "/r1/simulator") and not m("/r1/simulator", "/r2/simulator")


def test_wildcard_matching_equals_rcl(tmp_path):
    """One file with a section per key, each setting its own parameter: the sections rcl applies to
    a node are exactly those node_key_matches accepts, for every key and node name."""
    doc = {k: {"ros__parameters": {f"k{i}": i}} for i, k in enumerate(KEYS)}
    f = tmp_path / "wildcards.yaml"
    f.write_text(yaml.safe_dump(doc))
    for fqn in FQNS:
        got = _rcl_parameters([f], fqn)
        expect = {f"k{i}": i for i, k in enumerate(KEYS) if node_key_matches(k, fqn)}
        assert got == expect, fqn
        assert node_parameters(doc, fqn) == expect


def test_later_sections_override_earlier_as_in_rcl(tmp_path):
    doc = {"/**/simulator": {"ros__parameters": {"a": 2, "g": {"h": 1}}},
           "/**": {"ros__parameters": {"a": 1, "g": {"k": 2}}},
           "/r1/simulator": {"ros__parameters": {"a": 3}}}
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    for fqn in ("/simulator", "/r1/simulator", "/r2/simulator"):
        assert node_parameters(doc, fqn) == _rcl_parameters([f], fqn), fqn
    assert node_parameters(doc, "/r1/simulator") == {"a": 3, "g.h": 1, "g.k": 2}


@pytest.mark.parametrize("namespace", ["", "/r1", "/fleet/r1"])
def test_config_files_and_scenarios_reach_namespaced_nodes(namespace):
    """What pkm launch passes each node (config/<node>.yaml, then the scenario) gives the node,
    in any namespace, exactly the parameters the ROS-free readers take from those files."""
    for node in ("simulator", "planner", "controller"):
        fqn = node_fqn(node, namespace)
        base = load_node_parameters(CONFIG / f"{node}.yaml", fqn)
        assert base, f"{node}.yaml has no section for {fqn}"
        for scen in SCENARIOS:
            ours = {**base, **load_node_parameters(scen, fqn)}
            assert "robot" in ours and "control_period" in ours
            assert _rcl_parameters([CONFIG / f"{node}.yaml", scen], fqn) == ours, (fqn, scen.name)
    # and the cores' own loaders read the same sections
    fq = node_fqn("planner", namespace)
    assert load_planner_params(CONFIG / "planner.yaml", fq) == load_node_parameters(CONFIG / "planner.yaml", fq)
    cfg, robot = load_controller_config(CONFIG / "controller.yaml", node_fqn("controller", namespace))
    assert robot == "3prrr" and cfg.rotary.p == 113.4


CASES = ["r1", "/r1", "/fleet/r1", "r_1", "_r", "R2D2", "1r", "r-1", "r1/", "//r1", "/r1//x", "r 1", "/fleet/2r",
         "r.1", "~r", "r1/x_", "/" + "a" * 244, "/" + "a" * 245]


def test_namespace_validation_equals_rclpy():
    for ns in CASES:
        absolute = ns if ns.startswith("/") else "/" + ns
        try:
            validate_namespace(absolute)
            valid = True
        except InvalidNamespaceException:
            valid = False
        if valid:
            assert normalize_namespace(ns) == absolute, ns
        else:
            with pytest.raises(ConfigError, match="not a valid ROS namespace") as e:
                normalize_namespace(ns, "--namespace")
            assert "--namespace" in str(e.value) and repr(ns) in str(e.value) and "\n" not in str(e.value)
    assert normalize_namespace("") == normalize_namespace("/") == normalize_namespace(None) == ""


def test_sim_time_follows_the_namespace_clock_remap(ros_domain):
    """A node started with a namespace's remaps and use_sim_time takes its time from /<ns>/clock
    (rclpy's TimeSource subscribes to /clock, and the remap moves it), not from another /clock."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    args = ["--ros-args", "-r", "__ns:=/r1"] + [x for s, d in namespace_remaps("r1") for x in ("-r", f"{s}:={d}")]
    mine, other = rclpy.Context(), rclpy.Context()
    rclpy.init(context=mine, args=args, domain_id=ros_domain)
    rclpy.init(context=other, domain_id=ros_domain)
    try:
        node = Node("planner", context=mine, parameter_overrides=[Parameter("use_sim_time", value=True)])
        pub = Node("clocks", context=other)
        to_r1, to_root = pub.create_publisher(Clock, "/r1/clock", 10), pub.create_publisher(Clock, "/clock", 10)
        ex = SingleThreadedExecutor(context=mine)
        ex.add_node(node)
        t0 = time.monotonic()
        while node.get_clock().now().nanoseconds != 7 * 10**9 and time.monotonic() - t0 < 30.0:
            to_root.publish(Clock(clock=Time(sec=99)))
            to_r1.publish(Clock(clock=Time(sec=7)))
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):  # and the root /clock never gets in
            to_root.publish(Clock(clock=Time(sec=99)))
            ex.spin_once(timeout_sec=0.01)
        assert node.get_clock().now().nanoseconds == 7 * 10**9
        assert pub.count_subscribers("/r1/clock") == 1 and pub.count_subscribers("/clock") == 0
        ex.shutdown()
        node.destroy_node()
        pub.destroy_node()
    finally:
        rclpy.try_shutdown(context=mine)
        rclpy.try_shutdown(context=other)


def test_names_under_a_namespace():
    assert resolve_name("pkm/kinematic_state", "r1") == "/r1/pkm/kinematic_state"
    assert resolve_name("pkm/kinematic_state", "") == "/pkm/kinematic_state"
    assert resolve_name("/clock", "r1") == "/clock"  # the ROS rule: absolute stays
    assert resolve_topic("/clock", "r1") == "/r1/clock"  # ... and the launch remaps it
    assert resolve_topic("/clock", "") == "/clock"
    assert node_fqn("simulator", "/fleet/r1") == "/fleet/r1/simulator"
    assert dict(namespace_remaps("r1")) == {"/clock": "/r1/clock", "/tf": "/r1/tf", "/tf_static": "/r1/tf_static",
                                            "/diagnostics": "/r1/diagnostics"}
    assert namespace_remaps("") == []
    topics = default_topics(namespace="r1")
    assert all(t.startswith("/r1/") for t in topics), topics
    assert "/r1/clock" in topics and "/r1/joint_states" in topics
    cmd = node_command("planner", None, namespace="r1")
    args = cmd[cmd.index("--ros-args"):]
    for rule in ("__node:=planner", "__ns:=/r1", "/clock:=/r1/clock", "/tf:=/r1/tf", "/tf_static:=/r1/tf_static"):
        assert args[args.index(rule) - 1] == "-r", rule
    assert "__ns:=" not in " ".join(node_command("planner", None))
