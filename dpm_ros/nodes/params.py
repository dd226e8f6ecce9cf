"""The parameter framework of every node: typed specs with ranges, descriptors, validated changes.

A :class:`ParamSpec` says what one parameter may hold; :class:`NodeParams` declares a node's specs
and refuses any value outside them, at start (params files, ``-p``) and at run time alike.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from dpm_ros.nodes.errors import ParameterError

FLOAT, INT, BOOL, STR, FLOAT_ARRAY, STR_ARRAY = "float", "int", "bool", "str", "float[]", "str[]"
_KINDS = (FLOAT, INT, BOOL, STR, FLOAT_ARRAY, STR_ARRAY)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: type, default, range and whether it may change at run time.

    ``lo``/``hi`` bound numbers (and each element of a float array); ``lo_open``/``hi_open`` make a
    bound exclusive.  ``allow_nan`` admits NaN as a "not set" value.  ``choices`` restricts strings
    (and each element of a string array).  ``dynamic=False`` declares the parameter read-only, so a
    change after start-up is refused with rclpy's reason.  Float parameters accept integers
    (``rate_hz:=10``, ``ros2 param set ... kp 1``) and store them as doubles (ROS has no implicit
    int -> double conversion; without it ``ros2 param get`` would show an integer).
    """

    name: str
    default: Any
    description: str
    kind: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    allow_nan: bool = False
    choices: tuple[str, ...] | None = None
    allow_empty: bool = True
    dynamic: bool = True
    unit: str = ""

    def __post_init__(self) -> None:
        if not self.kind:
            object.__setattr__(self, "kind", _infer_kind(self.default))
        if self.kind not in _KINDS:
            raise ValueError(f"parameter {self.name}: unknown kind {self.kind!r}")
        _, reason = self.check(self.default)
        if reason:
            raise ValueError(f"parameter {self.name}: default {self.default!r} invalid: {reason}")

    # -- validation ----------------------------------------------------------------------------
    def _check_number(self, v: float) -> str | None:
        if math.isnan(v):
            return None if self.allow_nan else "must be a number, got NaN"
        if math.isinf(v):
            return f"must be finite, got {v}"
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return f"must be {'>' if self.lo_open else '>='} {self.lo}, got {v}"
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            return f"must be {'<' if self.hi_open else '<='} {self.hi}, got {v}"
        return None

    def check(self, value: Any) -> tuple[Any, str | None]:
        """(normalized value, None) or (None, reason)."""
        k = self.kind
        if k in (FLOAT, INT):
            if not _is_number(value):
                return None, f"expected a {'number' if k == FLOAT else 'integer'}, got {value!r}"
            if k == INT and isinstance(value, float):
                if not value.is_integer():
                    return None, f"expected an integer, got {value!r}"
            v = float(value) if k == FLOAT else int(value)
            reason = self._check_number(float(v))
            return (None, reason) if reason else (v, None)
        if k == BOOL:
            if not isinstance(value, bool):
                return None, f"expected true or false, got {value!r}"
            return value, None
        if k == STR:
            if not isinstance(value, str):
                return None, f"expected a string, got {value!r}"
            if self.choices is not None and value not in self.choices:
                return None, f"must be one of {', '.join(self.choices)}; got {value!r}"
            return value, None
        # arrays
        items = [] if value is None or isinstance(value, (bytes, bytearray)) and not value else value
        if isinstance(items, (str, bytes, bytearray)) or not isinstance(items, Iterable):
            return None, f"expected a list, got {value!r}"
        items = list(items)
        if not items and not self.allow_empty:
            return None, "must not be empty"
        out: list[Any] = []
        for i, item in enumerate(items):
            if k == FLOAT_ARRAY:
                if not _is_number(item):
                    return None, f"element {i}: expected a number, got {item!r}"
                reason = self._check_number(float(item))
                if reason:
                    return None, f"element {i} {reason}"
                out.append(float(item))
            else:
                if not isinstance(item, str):
                    return None, f"element {i}: expected a string, got {item!r}"
                if self.choices is not None and item not in self.choices:
                    return None, f"element {i} must be one of {', '.join(self.choices)}; got {item!r}"
                out.append(item)
        return out, None

    # -- declaration ---------------------------------------------------------------------------
    def range_text(self) -> str:
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else repr(self.lo)
            hi = "inf" if self.hi is None else repr(self.hi)
            parts.append(f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}")
        if self.allow_nan:
            parts.append("or NaN")
        if self.choices is not None:
            parts.append("one of: " + ", ".join(self.choices))
        if not self.dynamic:
            parts.append("read-only after start")
        return "; ".join(parts)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        d = ParameterDescriptor(
            name=self.name,
            description=text,
            additional_constraints=self.range_text(),
            read_only=not self.dynamic,
            dynamic_typing=self.kind in (FLOAT, INT, FLOAT_ARRAY, STR_ARRAY),
        )
        if self.kind == FLOAT and not self.allow_nan and self.lo is not None and self.hi is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo), to_value=float(self.hi), step=0.0)]
        if self.kind == INT and self.lo is not None and self.hi is not None:
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=1)]
        return d


def _infer_kind(default: Any) -> str:
    if isinstance(default, bool):
        return BOOL
    if isinstance(default, int):
        return INT
    if isinstance(default, float):
        return FLOAT
    if isinstance(default, str):
        return STR
    if isinstance(default, (list, tuple)):
        if default and all(isinstance(v, str) for v in default):
            return STR_ARRAY
        return FLOAT_ARRAY
    raise ValueError(f"cannot infer a parameter kind from {default!r}")


def _overrides(node: Any) -> dict[str, Any]:
    """Name -> rclpy Parameter of the values given at start (-p, params files, constructor overrides).

    rclpy keeps them in ``Node._parameter_overrides`` and has no public getter.
    """
    return dict(getattr(node, "_parameter_overrides", None) or {})


def _as_double(spec: ParamSpec, param: Any) -> Any:
    """``param`` in the declared type: integers of a float (array) as DOUBLE (DOUBLE_ARRAY), a whole
    double of an integer parameter (``samples:=1024.0``) as INTEGER; anything else is returned as is
    (and judged by :meth:`ParamSpec.check`)."""
    from rclpy.parameter import Parameter

    if spec.kind == FLOAT and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if spec.kind == FLOAT_ARRAY and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in param.value])
    if (spec.kind == INT and param.type_ == Parameter.Type.DOUBLE and math.isfinite(param.value)
            and float(param.value).is_integer()):
        return Parameter(param.name, Parameter.Type.INTEGER, int(param.value))
    return param


#: The command line the running node was started with (set by :func:`dpm_ros.nodes.lifecycle.run_node`
#: through :func:`set_ros_argv`; None: ``sys.argv``).
_ARGV: list[str] | None = None


def set_ros_argv(argv: list[str] | None) -> None:
    """The command line the parameters of the next node were set on (None: ``sys.argv`` again)."""
    global _ARGV
    _ARGV = argv


def _ros_argv() -> list[str]:
    return list(sys.argv if _ARGV is None else _ARGV)


@dataclass
class NodeParams:
    """Declares ``specs`` on ``node`` with descriptors and guards every change with a reason.

    The validation callback is registered before the parameters are declared, so values from
    ``--params-file`` and ``-p`` are validated exactly like run-time changes: a bad value makes the
    declaration raise (the node refuses to start) and a bad ``set_parameters`` is refused with the
    reason.  ``check_all(values) -> reason | None`` validates combinations (e.g. PI gains);
    ``on_change(names)`` runs after a successful change.
    """

    node: Any
    specs: Sequence[ParamSpec]
    check_all: Callable[[dict[str, Any]], str | None] | None = None
    on_change: Callable[[set[str]], None] | None = None
    extra_check: Callable[[str, Any], str | None] | None = None
    _by_name: dict[str, ParamSpec] = field(default_factory=dict, init=False)
    _declared: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        self._by_name = {s.name: s for s in self.specs}
        self.node.add_pre_set_parameters_callback(self._as_declared_type)
        self.node.add_on_set_parameters_callback(self._on_set)
        overrides = _overrides(self.node)
        for spec in self.specs:
            # empty arrays declare as BYTE_ARRAY; dynamic typing lets a later value be a double array
            override = overrides.get(spec.name)
            if override is not None and _as_double(spec, override) is not override:
                # `-p kp:=1` arrives as an integer: declare it as the double it means
                self.node.declare_parameter(spec.name, _as_double(spec, override).value, spec.descriptor(),
                                            ignore_override=True)
            else:
                self.node.declare_parameter(spec.name, spec.default, spec.descriptor())
        self._declared = True
        self._refuse_unknown(overrides)
        if self.check_all is not None:
            reason = self.check_all(self.values())
            if reason:
                raise ParameterError(reason)
        if self.on_change is not None:
            self.node.add_post_set_parameters_callback(self._post_set)

    def get(self, name: str) -> Any:
        spec = self._by_name[name]
        value, reason = spec.check(self.node.get_parameter(name).value)
        if reason:  # cannot happen: every accepted value passed the same check
            raise ParameterError(f"{name}: {reason}")
        return value

    def __getitem__(self, name: str) -> Any:
        return self.get(name)

    def values(self) -> dict[str, Any]:
        return {name: self.get(name) for name in self._by_name}

    def _refuse_unknown(self, overrides: dict[str, Any]) -> None:
        """Unknown names set for this node are refused with the known ones; shared-section ones warned about.

        ``-p`` and the params-file section naming the node are meant for it: an undeclared name
        there is a typo and the node does not start.  A wildcard section (``/**:``) is shared by
        every node started with the file, so a name this node lacks is only reported (one line).
        """
        unknown = sorted(n for n in overrides if not self.node.has_parameter(n))
        if not unknown:
            return
        from dpm_ros.param_sources import shared_only

        shared = shared_only(unknown, _ros_argv(), self.node.get_fully_qualified_name())
        refused = [n for n in unknown if n not in shared]
        if refused:
            known = sorted(self.node.get_parameters_by_prefix("").keys())
            raise ParameterError(f"unknown parameter{'s' if len(refused) > 1 else ''} {', '.join(refused)}; "
                                 f"{self.node.get_name()} knows: {', '.join(known)}")
        self.node.get_logger().warning(f"ignoring {', '.join(sorted(shared))} from a shared (wildcard) "
                                       "params-file section: not parameters of this node")

    def _as_declared_type(self, params: list[Any]) -> list[Any]:
        """Run-time sets (``ros2 param set kp 1``): an integer for a float parameter becomes a double."""
        return [_as_double(self._by_name[p.name], p) if p.name in self._by_name else p for p in params]

    def _on_set(self, params: list[Any]) -> SetParametersResult:
        candidate: dict[str, Any] = {}
        for p in params:
            if self.extra_check is not None:
                reason = self.extra_check(p.name, p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            spec = self._by_name.get(p.name)
            if spec is None:
                continue
            value, reason = spec.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
            candidate[p.name] = value
        if self._declared and self.check_all is not None and candidate:
            reason = self.check_all({**self.values(), **candidate})
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, params: list[Any]) -> None:
        names = {p.name for p in params if p.name in self._by_name}
        if names and self.on_change is not None:
            self.on_change(names)
