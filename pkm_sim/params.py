"""Parameter dictionaries in the ROS 2 parameter-file style, shared by the cores' loaders."""
from __future__ import annotations

from typing import Any, Mapping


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
