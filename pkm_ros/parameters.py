"""Node parameters: declaration from :class:`~pkm_ros.param_spec.ParamSpec` tables with descriptors,
the checks and the exact type conversions of every value, and the one set-parameters callback of
the nodes (:class:`CheckedParameters`)."""
from __future__ import annotations

import array
import math
import re
from typing import Any, Iterable

import numpy as np

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from .param_spec import ParamSpec

__all__ = [
    "CheckedParameters", "declare_parameters", "check_parameter", "parameter_changes", "parameter_type",
    "coerce_parameter_value", "PARAMETER_TYPE_WORDS", "nearest_name", "unknown_parameter_overrides",
]


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    extra = []
    if spec.choices:
        extra.append("one of " + ", ".join(spec.choices))
    if spec.length is not None:
        extra.append(f"{spec.length} entries")
    d = ParameterDescriptor(
        name=spec.name, description=spec.description, read_only=not spec.dynamic,
        additional_constraints="; ".join(extra),
    )
    if spec.ptype is not None:
        d.type = spec.ptype
    if spec.lo is not None and spec.hi is not None:
        is_int = isinstance(spec.default, int) and not isinstance(spec.default, bool) or (
            isinstance(spec.default, (list, tuple)) and spec.default and isinstance(spec.default[0], int))
        if is_int and float(spec.lo).is_integer() and float(spec.hi).is_integer():
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
        elif not isinstance(spec.default, (list, tuple)):
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    return d


#: What each rcl_interfaces/ParameterType holds, in words (for errors: "expected '3' got '2'" says nothing).
PARAMETER_TYPE_WORDS: dict[int, str] = {
    ParameterType.PARAMETER_BOOL: "a boolean (true or false)",
    ParameterType.PARAMETER_INTEGER: "an integer",
    ParameterType.PARAMETER_DOUBLE: "a floating-point number (double)",
    ParameterType.PARAMETER_STRING: "a string",
    ParameterType.PARAMETER_BYTE_ARRAY: "a byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "a list of booleans",
    ParameterType.PARAMETER_INTEGER_ARRAY: "a list of integers",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "a list of floating-point numbers",
    ParameterType.PARAMETER_STRING_ARRAY: "a list of strings",
}


def parameter_type(spec: ParamSpec) -> int:
    """The rcl_interfaces/ParameterType a spec is declared with (its ``ptype``, else its default's type)."""
    if spec.ptype is not None:
        return spec.ptype
    return int(Parameter.Type.from_parameter_value(list(spec.default) if isinstance(spec.default, tuple)
                                                   else spec.default))


def _exact_float(v: Any) -> float | None:
    if isinstance(v, float):
        return v
    if isinstance(v, str):
        # PyYAML (YAML 1.1) reads 1e-3 and -1e3 as text; rcl's parser, as YAML 1.2, as numbers
        t = v.strip()
        if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+", t):
            return float(t)
        return None
    if isinstance(v, int) and not isinstance(v, bool) and float(v) == v:
        return float(v)
    return None


def _exact_int(v: Any) -> int | None:
    if isinstance(v, int) and not isinstance(v, bool):
        return v
    if isinstance(v, float) and math.isfinite(v) and v.is_integer():
        return int(v)
    return None


def coerce_parameter_value(name: str, value: Any, ptype: int) -> Any:
    """``value`` as the parameter type ``ptype`` where the conversion is exact (100 -> 100.0 for a
    double, 2.0 -> 2 for an integer, [1, 2] -> [1.0, 2.0]); ValueError saying in words which
    type is wanted otherwise.  The one conversion of ``pkm param set``, ``pkm launch --set`` and
    the nodes' start-up overrides (``-p rotary.p:=100``)."""
    T = ParameterType
    if ptype == T.PARAMETER_NOT_SET or value is None:
        return value
    scalar = {T.PARAMETER_DOUBLE: _exact_float, T.PARAMETER_INTEGER: _exact_int,
              T.PARAMETER_BOOL: lambda v: v if isinstance(v, bool) else None,
              T.PARAMETER_STRING: lambda v: v if isinstance(v, str) else None}
    element = {T.PARAMETER_DOUBLE_ARRAY: scalar[T.PARAMETER_DOUBLE], T.PARAMETER_INTEGER_ARRAY: scalar[T.PARAMETER_INTEGER],
               T.PARAMETER_BOOL_ARRAY: scalar[T.PARAMETER_BOOL], T.PARAMETER_STRING_ARRAY: scalar[T.PARAMETER_STRING]}
    out: Any = None
    if ptype in scalar:
        out = scalar[ptype](value)
    elif ptype in element and isinstance(value, (list, tuple, array.array)):
        conv = [element[ptype](v) for v in value]
        out = None if any(v is None for v in conv) else conv
    elif ptype == T.PARAMETER_BYTE_ARRAY and isinstance(value, (bytes, list)):
        out = value
    if out is None:
        hint = {T.PARAMETER_STRING: " (quote it to pass text that looks like a number)",
                T.PARAMETER_DOUBLE: ", e.g. 100.0", T.PARAMETER_INTEGER: ", e.g. 100"}.get(ptype, "")
        raise ValueError(f"parameter {name!r} has value {value!r} ({_type_words_of(value)}); "
                         f"valid: {PARAMETER_TYPE_WORDS.get(ptype, f'type {ptype}')}{hint}")
    return out


def _type_words_of(value: Any) -> str:
    try:
        return PARAMETER_TYPE_WORDS[int(Parameter.Type.from_parameter_value(value))]
    except Exception:  # noqa: BLE001 - a value no parameter can hold
        return type(value).__name__


def nearest_name(name: str, names: Iterable[str]) -> str:
    """ "; did you mean 'x'?" for the closest of ``names`` to ``name`` (difflib), or ""."""
    import difflib

    close = difflib.get_close_matches(name, list(names), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown_parameter_overrides(node: Node) -> list[str]:
    """Overrides the node received (parameter files, ``-p``) for names it never declared.

    rclpy keeps them silently (a typo is a default used without a word).  ``qos_overrides.*``
    are rclpy's own, declared only for publishers that opt in: they are left out.
    """
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    return sorted(n for n in overrides if not node.has_parameter(n) and not n.startswith("qos_overrides."))


def check_parameter(spec: ParamSpec, value: Any) -> str | None:
    """Why ``value`` is not valid for ``spec`` (None if it is): type, finiteness, range, choices, length."""
    def bad(valid: str) -> str:
        return f"parameter {spec.name!r} has value {value!r}; valid: {valid}"

    if value is None:
        return None if spec.default is None or spec.ptype is not None else bad("a value")
    if spec.choices is not None:
        return None if value in spec.choices else bad("one of " + ", ".join(spec.choices))
    vals = list(value) if isinstance(value, (list, tuple, array.array, np.ndarray)) else [value]
    if spec.length is not None and isinstance(value, (list, tuple, array.array, np.ndarray)) and len(vals) != spec.length:
        return bad(f"{spec.length} entries")
    for v in vals:
        if isinstance(v, (bool, str)):
            continue
        if isinstance(v, (int, float)):
            if spec.finite and not math.isfinite(v):
                return bad("finite numbers")
            if spec.lo is not None and v < spec.lo or spec.hi is not None and v > spec.hi:
                return bad(f"numbers in [{spec.lo}, {spec.hi}]")
    return None


def declare_parameters(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` (overrides from parameter files apply) and check the values.

    Returns name -> value.  Raises ValueError naming the first invalid parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    out: dict[str, Any] = {}
    overrides = getattr(node, "_parameter_overrides", None)
    for s in specs:
        default = s.default
        given = overrides.get(s.name) if overrides is not None else None
        if given is not None and given.value is not None:
            # -p rotary.p:=100 is an integer: as a double it is exact (rclpy alone refuses it)
            v = coerce_parameter_value(s.name, given.value, parameter_type(s))
            why = check_parameter(s, v)  # ours names the valid range (rclpy's range check raises)
            if why:
                raise ValueError(why)
            if v is not given.value:
                overrides[s.name] = Parameter(s.name, value=v)
        try:
            if default is None or (isinstance(default, (list, tuple)) and len(default) == 0):
                if s.ptype is None:
                    raise AssertionError(f"ParamSpec {s.name}: an empty default needs ptype")
                p = node.declare_parameter(s.name, Parameter.Type(s.ptype), _descriptor(s))
            else:
                p = node.declare_parameter(s.name, list(default) if isinstance(default, tuple) else default,
                                           _descriptor(s))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ValueError(f"parameter {s.name!r}: {exc}") from None
        v = p.value
        if isinstance(v, array.array):
            v = v.tolist()
        why = check_parameter(s, v)
        if why:
            raise ValueError(why)
        out[s.name] = v
    return out


def own_parameters(specs: dict[str, ParamSpec], params: Iterable[Parameter]) -> list[tuple[ParamSpec, Parameter]]:
    """The parameters of a set request that the node declared from its specs, each with its spec.

    The others are rclpy's own (``use_sim_time``, ``start_type_description_service``,
    ``qos_overrides.*``): rclpy checks them (type, read-only) and acts on them itself, so a
    node's callback passes them over instead of refusing them.  Undeclared names never get
    this far: rclpy refuses them before any callback runs.
    """
    return [(specs[p.name], p) for p in params if p.name in specs]



def parameters_result(reason: str | None) -> SetParametersResult:
    """The answer to a set request: successful unless there is a ``reason`` (which rclpy reports)."""
    return SetParametersResult(successful=reason is None, reason=reason or "")


def parameter_changes(specs: dict[str, ParamSpec], params: Iterable[Parameter]) -> tuple[dict[str, Any], str | None]:
    """The node's own parameters of a set request as name -> value, checked against their specs.

    Returns (changes, None), or ({}, the reason) for the first parameter that cannot change
    at run time or whose value :func:`check_parameter` refuses.  Values are plain Python (an
    array parameter as a list, an integer for a double as a float); rclpy's own parameters
    are passed over (:func:`own_parameters`).
    """
    changes: dict[str, Any] = {}
    for spec, prm in own_parameters(specs, params):
        if not spec.dynamic:
            return {}, f"parameter {prm.name!r} cannot change at run time"
        v = prm.value
        if hasattr(v, "tolist"):  # array.array, numpy
            v = v.tolist()
        elif isinstance(v, tuple):
            v = list(v)
        elif prm.type_ == Parameter.Type.INTEGER and isinstance(spec.default, float):
            v = float(v)
        why = check_parameter(spec, v)
        if why:
            return {}, why
        changes[prm.name] = v
    return changes, None


#: A numeric parameter type -> the other one a value of it converts to where exact (integer <-> double, and arrays).
_NUMERIC_TWINS = {Parameter.Type.INTEGER: Parameter.Type.DOUBLE, Parameter.Type.DOUBLE: Parameter.Type.INTEGER,
                  Parameter.Type.INTEGER_ARRAY: Parameter.Type.DOUBLE_ARRAY,
                  Parameter.Type.DOUBLE_ARRAY: Parameter.Type.INTEGER_ARRAY}


class CheckedParameters:
    """The set-parameters callbacks of a node (mixed into an rclpy Node): numbers of the other numeric
    type converted where exact, then every change checked against the node's specs."""

    def convert_numeric_parameter_types(self) -> None:
        """Register :meth:`_as_declared_types` as rclpy's pre-set callback (rclpy >= Iron)."""
        before_set = getattr(self, "add_pre_set_parameters_callback", None)
        if before_set is not None:
            before_set(self._as_declared_types)

    def _as_declared_types(self, params: list[Parameter]) -> list[Parameter]:
        """rclpy's pre-set callback: a number given as the other numeric type than the one declared is
        converted where that is exact (``ros2 param set /controller rotary.p 120`` sends the integer
        120 for a double: 120.0; 2.0 for an integer: 2), before rclpy's type check refuses it."""
        out = []
        for prm in params:
            declared = _NUMERIC_TWINS.get(prm.type_)
            if declared is not None and self.has_parameter(prm.name):
                have = self.describe_parameter(prm.name).type or self.get_parameter(prm.name).type_
                if int(have) == int(declared):
                    try:
                        prm = Parameter(prm.name, declared, coerce_parameter_value(prm.name, prm.value, int(declared)))
                    except ValueError:  # not exact (an integer beyond 2^53): rclpy says which type it wants
                        pass
            out.append(prm)
        return out

    def watch_parameters(self, specs: Iterable[ParamSpec]) -> None:
        """Take run-time changes of the parameters of ``specs`` (declared with :func:`declare_parameters`).

        One set-parameters callback for every node: the request's own parameters are checked
        (:func:`parameter_changes`: dynamic, type, range, choices, length) and, if all pass and
        any is there, handed to :meth:`apply_parameters`; a refusal names the parameter and why.
        """
        self._specs = {s.name: s for s in specs}
        self.add_on_set_parameters_callback(self._on_parameters)

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes, why = parameter_changes(self._specs, params)
        if why is None and changes:
            why = self.apply_parameters(changes)
        return parameters_result(why)

    def apply_parameters(self, changes: dict[str, Any]) -> str | None:
        """The node's hook for checked run-time changes (name -> value): apply them, or return why
        they are refused (the reason the set request reports; nothing is changed then)."""
        return "this node takes no parameter changes at run time"
