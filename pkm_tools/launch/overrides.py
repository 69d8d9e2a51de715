"""Checks of ``pkm launch``'s own inputs before any process starts: ``--set NODE.PARAM=VALUE``
against the nodes' declared parameters (:mod:`pkm_tools.node_parameters`), and ``--until``.

A ``--set`` for an unknown node or parameter is an error naming it and the nearest valid
name; a value is converted to the declared type where that is exact (``100`` -> ``100.0``
for a double) by :func:`pkm_ros.parameters.coerce_parameter_value`, the one conversion the
nodes also apply to their start-up overrides, and range-checked by the same
:func:`pkm_ros.parameters.check_parameter` as the nodes.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from pkm_sim.errors import ConfigError

__all__ = ["checked_overrides", "check_until", "MAX_UNTIL"]

#: s, the largest --until (the simulator's end_time range)
MAX_UNTIL = 1e9

#: Parameters rclpy declares on every node itself (name -> rcl_interfaces/ParameterType).
_RCLPY_PARAMETERS = {"use_sim_time": 1, "start_type_description_service": 1}


def checked_overrides(overrides: Mapping[str, Mapping[str, Any]], nodes: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """``overrides`` ({node: {parameter: value}}) checked and converted; ConfigError naming the
    first unknown node or parameter (with the nearest valid name) or invalid value."""
    from pkm_ros.parameters import check_parameter, coerce_parameter_value, nearest_name, parameter_type

    from ..node_parameters import node_parameter_specs

    out: dict[str, dict[str, Any]] = {}
    for node, params in overrides.items():
        if node not in nodes:
            raise ConfigError(f"--set {node}.…: no node {node!r}{nearest_name(node, nodes)} "
                              f"(nodes: {', '.join(nodes)})")
        specs = node_parameter_specs(node)
        for name, value in params.items():
            where = f"--set {node}.{name}"
            if name in _RCLPY_PARAMETERS:
                v = coerce_parameter_value(name, value, _RCLPY_PARAMETERS[name])
            elif name not in specs:
                raise ConfigError(f"{where}: node {node!r} has no parameter {name!r}"
                                  f"{nearest_name(name, list(specs) + list(_RCLPY_PARAMETERS))}")
            else:
                try:
                    v = coerce_parameter_value(name, value, parameter_type(specs[name]))
                except ValueError as exc:
                    raise ConfigError(f"{where}: {exc}") from None
                why = check_parameter(specs[name], v)
                if why:
                    raise ConfigError(f"{where}: {why}")
            out.setdefault(node, {})[name] = v
    return out


def check_until(until: Any) -> float | None:
    """``--until`` as float s (None: not given); ConfigError unless it is in (0, MAX_UNTIL].

    It sets the simulator's ``end_time``, replacing the scenario's (earlier or later);
    ``end_time: 0`` in a scenario means "never", which ``--until`` cannot ask for (leave it out).
    """
    if until is None:
        return None
    if isinstance(until, bool) or not isinstance(until, (int, float)) or not math.isfinite(until) \
            or not 0.0 < until <= MAX_UNTIL:
        raise ConfigError(f"--until {until!r}: valid: a sim time in (0, {MAX_UNTIL:g}] s "
                          "(it replaces the scenario's end_time; leave it out to use that)")
    return float(until)
