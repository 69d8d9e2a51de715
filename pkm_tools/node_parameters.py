"""The parameter tables of the three nodes by node name (their ParamSpec lists): what
``pkm launch --set`` is checked against and what docs/ros.md lists (:mod:`pkm_tools.ros_doc`)."""
from __future__ import annotations

from typing import Any

__all__ = ["node_parameter_specs"]


def node_parameter_specs(node: str) -> dict[str, Any]:
    """name -> ParamSpec of the parameters node ``node`` (simulator, planner, controller) declares."""
    if node == "simulator":
        from pkm_sim.ros.parameters import SIMULATOR_PARAMETERS as specs
    elif node == "planner":
        from pkm_planner.ros.parameters import planner_parameters

        specs = planner_parameters()
    elif node == "controller":
        from pkm_control.ros.parameters import CONTROLLER_PARAMETERS as specs
    else:
        raise KeyError(node)
    return {s.name: s for s in specs}
