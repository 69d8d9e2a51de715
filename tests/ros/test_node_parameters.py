"""The one set-parameters callback of the nodes (``pkm_ros.wait_set_node.WaitSetNode.watch_parameters``):
a request's own parameters are checked against the node's ParamSpecs, refused with the
parameter, its value and the valid range, or handed to the node's apply hook; rclpy's own
parameters are passed over.

Truths: the specs written here, and what rclpy's parameter API (``set_parameters``, real
rclpy) reports and stores.
"""
from __future__ import annotations

import array

from rclpy.parameter import Parameter

from pkm_ros.param_spec import ParamSpec
from pkm_ros.parameters import declare_parameters, parameter_changes
from pkm_ros.wait_set_node import WaitSetNode

SPECS = (
    ParamSpec("gain", 2.0, "N m/rad, a gain", lo=0.0, hi=10.0, dynamic=True),
    ParamSpec("mode", "a", "a choice", choices=("a", "b"), dynamic=True),
    ParamSpec("zeta", [0.0, 0.0, 0.0], "m, three positions", length=3, dynamic=True),
    ParamSpec("depth", 10, "a start-up setting", lo=1, hi=100),
)
BY_NAME = {s.name: s for s in SPECS}


def test_changes_are_checked_against_the_specs():
    assert parameter_changes(BY_NAME, [Parameter("gain", value=3.5), Parameter("mode", value="b")]) == (
        {"gain": 3.5, "mode": "b"}, None)
    changes, why = parameter_changes(BY_NAME, [Parameter("zeta", value=array.array("d", [0.1, 0.2, 0.3]))])
    assert why is None and changes == {"zeta": [0.1, 0.2, 0.3]} and type(changes["zeta"]) is list
    assert parameter_changes(BY_NAME, [Parameter("use_sim_time", value=True)]) == ({}, None)  # rclpy's own
    assert parameter_changes(BY_NAME, [Parameter("gain", value=1.0), Parameter("depth", value=5)]) == (
        {}, "parameter 'depth' cannot change at run time")
    assert parameter_changes(BY_NAME, [Parameter("gain", value=11.0)]) == (
        {}, "parameter 'gain' has value 11.0; valid: numbers in [0.0, 10.0]")
    assert parameter_changes(BY_NAME, [Parameter("mode", value="c")]) == (
        {}, "parameter 'mode' has value 'c'; valid: one of a, b")
    assert parameter_changes(BY_NAME, [Parameter("zeta", value=[0.1, 0.2])])[1] == (
        "parameter 'zeta' has value [0.1, 0.2]; valid: 3 entries")


class _Node(WaitSetNode):
    """A node with the shared callback and an apply hook that records and may refuse."""

    def __init__(self, **kwargs):
        super().__init__("param_probe", **kwargs)
        self.p = declare_parameters(self, SPECS)
        self.applied: list[dict] = []
        self.watch_parameters(SPECS)

    def apply_parameters(self, changes):
        if changes.get("mode") == "b" and self.p["gain"] == 0.0:
            return "mode 'b' needs a gain"
        self.applied.append(changes)
        self.p.update(changes)
        return None


def test_the_node_applies_checked_changes_and_reports_refusals(ros_context):
    node = _Node(context=ros_context)
    try:
        res = node.set_parameters_atomically([Parameter("gain", value=0.0), Parameter("zeta", value=[1.0, 2.0, 3.0])])
        assert res.successful and node.applied == [{"gain": 0.0, "zeta": [1.0, 2.0, 3.0]}]
        res = node.set_parameters([Parameter("mode", value="b")])[0]  # the hook refuses: nothing changes
        assert not res.successful and res.reason == "mode 'b' needs a gain"
        assert node.get_parameter("mode").value == "a" and len(node.applied) == 1
        res = node.set_parameters([Parameter("use_sim_time", value=True)])[0]  # rclpy's: no hook call
        assert res.successful and len(node.applied) == 1
        res = node._on_parameters([Parameter("depth", value=5)])  # (rclpy refuses a read-only one itself first)
        assert not res.successful and res.reason == "parameter 'depth' cannot change at run time"
        res = node.set_parameters_atomically([Parameter("gain", value=1.0), Parameter("zeta", value=[1.0])])
        assert not res.successful and "zeta" in res.reason and len(node.applied) == 1  # all or nothing
        assert node.get_parameter("gain").value == 0.0
    finally:
        node.destroy_node()
