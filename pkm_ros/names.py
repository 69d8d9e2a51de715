"""ROS names without rclpy: namespaces, node names, and the remaps of a namespaced node set.

Used by ``pkm launch``, the launch file, the ``pkm`` tools and the parameter-file readers
(:mod:`pkm_sim.params`), so that all of them resolve a name the same way.

Under a namespace ``/r1`` every relative name of the nodes (``joint_states``,
``pkm/kinematic_state``, the services) becomes ``/r1/...`` by the ROS rules, and the
absolute topics of :data:`NAMESPACED_GLOBALS` are remapped to ``/r1/clock`` etc.: two
simulators in one domain would otherwise publish one ``/clock`` (rclpy's TimeSource of
a node with ``use_sim_time`` subscribes to ``/clock``), one ``/tf`` and one
``/diagnostics``, and their messages would cross.
"""
from __future__ import annotations

import re

from pkm_sim.errors import ConfigError

__all__ = ["NAMESPACED_GLOBALS", "normalize_namespace", "node_fqn", "resolve_name", "namespace_remaps",
           "resolve_topic"]

#: Absolute topics remapped to ``<namespace>/<topic>`` under a namespace (the multi-robot convention).
NAMESPACED_GLOBALS = ("/clock", "/tf", "/tf_static", "/diagnostics")

_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z", re.ASCII)
_MAX_NAMESPACE = 245  # characters, rmw's limit (what rclpy.validate_namespace accepts)


def normalize_namespace(namespace: str | None, what: str = "namespace") -> str:
    """``"r1"``, ``"/r1"`` or ``"/fleet/r1"`` -> ``"/r1"`` ...; ``None``, ``""`` or ``"/"`` -> ``""`` (root).

    Raises :class:`~pkm_sim.errors.ConfigError` (one line) for a name the ROS rules refuse.
    """
    if namespace is None:
        return ""
    ns = str(namespace).strip()
    if ns in ("", "/"):
        return ""
    body = ns[1:] if ns.startswith("/") else ns
    tokens = body.split("/")
    if len(ns) > _MAX_NAMESPACE or not all(_TOKEN.match(t) for t in tokens):
        raise ConfigError(
            f"{what} {namespace!r} is not a valid ROS namespace; valid: tokens of letters, digits and '_' "
            f"separated by '/', none empty or starting with a digit, at most {_MAX_NAMESPACE} characters, "
            f"e.g. r1 or /fleet/r1")
    return "/" + "/".join(tokens)


def node_fqn(name: str, namespace: str | None = "") -> str:
    """Fully qualified node name: ``("simulator", "/r1") -> "/r1/simulator"``."""
    return f"{normalize_namespace(namespace)}/{name.lstrip('/')}"


def resolve_name(name: str, namespace: str | None = "") -> str:
    """A topic or service name as a node in ``namespace`` resolves it (no remaps): relative
    names go under the namespace, absolute ones stay."""
    if name.startswith("/"):
        return name
    return f"{normalize_namespace(namespace)}/{name}"


def namespace_remaps(namespace: str | None) -> list[tuple[str, str]]:
    """The remaps (from, to) of a node set in ``namespace``: ``/clock -> /r1/clock`` etc.; none at the root."""
    ns = normalize_namespace(namespace)
    return [(g, ns + g) for g in NAMESPACED_GLOBALS] if ns else []


def resolve_topic(name: str, namespace: str | None = "") -> str:
    """A topic name as the nodes of a set launched in ``namespace`` (with :func:`namespace_remaps`) use it."""
    full = resolve_name(name, namespace)
    return dict(namespace_remaps(namespace)).get(full, full)
