"""``pkm param list | get | set``: a node's parameters over its rcl_interfaces services (like
``ros2 param``); a value is converted to the declared type where that is exact (100 -> 100.0)."""
from __future__ import annotations

import argparse
import sys
from typing import Any

from .ros_session import call_service, namespace_of, ros_context

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    s = sub.add_parser("param", help="get, set or list a node's parameters")
    pv = s.add_subparsers(dest="verb", required=True)
    t = pv.add_parser("list")
    t.add_argument("node")
    t = pv.add_parser("get")
    t.add_argument("node")
    t.add_argument("name")
    t = pv.add_parser("set")
    t.add_argument("node")
    t.add_argument("name")
    t.add_argument("value", help="YAML value, e.g. 100.0, true, [1, 2, 3], -.inf (converted to the parameter's "
                   "declared type where that is exact: 100 -> 100.0)")
    t.add_argument("more", nargs="*", metavar="NAME VALUE",
                   help="more parameters, set with the first in one atomic request (path.poses with path.durations "
                        "and path.holds)")


def _parameter_names(ctx: Any, node: str) -> list[str]:
    from rcl_interfaces.srv import ListParameters

    return list(call_service(ctx, ListParameters, f"{node}/list_parameters", ListParameters.Request(),
                             repeatable=True).result.names)


def get_parameter(ctx: Any, node: str, name: str) -> int:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import Parameter

    r = call_service(ctx, GetParameters, f"{node}/get_parameters", GetParameters.Request(names=[name]), repeatable=True)
    if not r.values:
        print(f"parameter {name!r} not found on {node}", file=sys.stderr)
        return 1
    print(Parameter.from_parameter_msg(ParameterMsg(name=name, value=r.values[0])).value)
    return 0


def set_parameters(ctx: Any, node: str, pairs: list[tuple[str, str]]) -> int:
    """Set each (name, YAML text) of ``pairs``, several in one atomic request; status 2 for a name
    the node lacks or a value of another type, 1 if the node refuses."""
    import yaml
    from rcl_interfaces.srv import DescribeParameters, SetParameters, SetParametersAtomically
    from rclpy.parameter import Parameter

    from pkm_ros.parameters import coerce_parameter_value, nearest_name

    params = []
    for name, text in pairs:
        value = yaml.safe_load(text)
        d = call_service(ctx, DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=[name]),
                         repeatable=True)
        ptype = d.descriptors[0].type if d.descriptors else 0
        if ptype == 0:  # PARAMETER_NOT_SET: the node has no such parameter
            print(f"pkm param set: node {node} has no parameter {name!r}{nearest_name(name, _parameter_names(ctx, node))}",
                  file=sys.stderr)
            return 2
        try:  # the declared type where the conversion is exact (100 -> 100.0), else the type in words
            value = coerce_parameter_value(name, value, ptype)
        except ValueError as exc:
            print(f"pkm param set: {exc}", file=sys.stderr)
            return 2
        params.append(Parameter(name, value=value).to_parameter_msg())
    if len(params) > 1:  # one request, checked and applied together (path.poses with path.durations ...)
        res = call_service(ctx, SetParametersAtomically, f"{node}/set_parameters_atomically",
                           SetParametersAtomically.Request(parameters=params), repeatable=True).result
    else:
        res = call_service(ctx, SetParameters, f"{node}/set_parameters", SetParameters.Request(parameters=params),
                           repeatable=True).results[0]
    print("Set parameter successful" if res.successful else f"Setting parameter failed: {res.reason}")
    return 0 if res.successful else 1


def run(args: argparse.Namespace) -> int:
    from pkm_ros.names import node_fqn

    node = args.node if args.node.startswith("/") else node_fqn(args.node, namespace_of(args))
    if args.verb == "set" and len(args.more) % 2:
        print(f"pkm param set: {args.more[-1]!r} has no value: valid: NAME VALUE pairs", file=sys.stderr)
        return 2
    with ros_context(args.domain_id) as ctx:
        if args.verb == "list":
            print("\n".join(sorted(_parameter_names(ctx, node))))
            return 0
        if args.verb == "get":
            return get_parameter(ctx, node, args.name)
        return set_parameters(ctx, node, [(args.name, args.value), *zip(args.more[0::2], args.more[1::2])])
