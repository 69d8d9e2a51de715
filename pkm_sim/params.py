"""Parameter dictionaries in the ROS 2 parameter-file style, shared by the cores' loaders.

A ROS 2 parameter file maps node names to ``{ros__parameters: {...}}``.  The node-name
keys may hold wildcards; :func:`node_key_matches` decides which sections apply to a node
exactly as rcl does (rclcpp's and rclpy's ``parameter_map_from``: the key gets a leading
``/``, each ``/*`` becomes the regular expression ``(/\\w+)``, so ``/**`` becomes
``(/\\w+)*``, and the result must match the whole fully qualified node name).  Hence:

=====================  ============================================================
key                    applies to
=====================  ============================================================
``/**``                every node
``/**/simulator``      a node named simulator in any namespace (``/simulator``, ``/r1/simulator``)
``/*/simulator``       a node named simulator one namespace level down (``/r1/simulator``)
``simulator``          ``/simulator`` only: not a namespaced node
``/r1/simulator``      that node only
=====================  ============================================================

Every matching section applies, in file order (a later one overrides an earlier one).
Every reader of these files outside ROS goes through :func:`node_parameters`.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping

__all__ = ["flatten_params", "node_key_matches", "node_parameters", "load_node_parameters"]


def flatten_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted names, as ROS 2 flattens a parameter file: ``{"a": {"b": 1}} -> {"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in params.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_params(v, key + "."))
        else:
            out[key] = v
    return out


def node_key_matches(key: str, fqn: str) -> bool:
    """Whether the node-name key ``key`` of a parameter file applies to the node ``fqn``
    (fully qualified, e.g. ``/r1/simulator``), by rcl's rule (module docstring)."""
    k = str(key)
    if not k.startswith("/"):
        k = "/" + k
    pattern = k.replace("/*", r"(/\w+)")  # left to right, like rcpputils::find_and_replace
    try:
        return re.fullmatch(pattern, fqn if fqn.startswith("/") else "/" + fqn, flags=re.ASCII) is not None
    except re.error:
        return False


def node_parameters(doc: Any, fqn: str, source: str = "parameters") -> dict[str, Any]:
    """The flattened parameters a node ``fqn`` (``/simulator``, ``/r1/planner``) takes from a
    parsed parameter file: every matching section merged in file order.

    A mapping without any ``ros__parameters`` section is taken as the parameters themselves.
    """
    from pkm_sim.errors import ConfigError

    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{source}: expected a mapping of node names to {{ros__parameters: ...}}, got {type(doc).__name__}")
    sections = [(k, v) for k, v in doc.items() if isinstance(v, Mapping) and "ros__parameters" in v]
    if not sections:
        return flatten_params(doc)
    out: dict[str, Any] = {}
    for key, v in sections:
        if node_key_matches(key, fqn):
            params = v["ros__parameters"] or {}
            if not isinstance(params, Mapping):
                raise ConfigError(f"{source}: section {key!r}: ros__parameters must be a mapping")
            out.update(flatten_params(params))
    return out


def load_node_parameters(path: str | Path, fqn: str, what: str = "parameter file") -> dict[str, Any]:
    """:func:`node_parameters` of the YAML file ``path``, read through the one safe reader
    (:func:`pkm_sim.config_files.load_config_yaml`: regular files of at most 1 MiB)."""
    from .config_files import load_config_yaml

    p = Path(path)
    return node_parameters(load_config_yaml(p, what), fqn, str(p))
