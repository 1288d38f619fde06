"""
Parameter tables: one declaration per parameter gives its descriptor, its checks and a typed value.

In the spirit of generate_parameter_library, a node's parameters are a frozen dataclass whose
fields are declared with ``parameter(...)``: default, description, unit, range or choices and
read-only. ``ParameterTable`` declares each field on the node with a full descriptor, checks the
start-up values (a ParameterError names the parameter and its unit), refuses a bad value set at run
time with the same reason, and keeps a typed snapshot (the dataclass) that the node reads. A
dataclass ``__post_init__`` that raises ValueError adds checks across fields, ``add_check`` checks
against what only the node knows; ``on_change`` is called with the new snapshot after every
accepted change.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import dataclasses
import math
import typing
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

P = TypeVar('P')
_SPEC = 'skin_ros.parameter'


class ParameterError(ValueError):
    """A parameter value refused at start-up; the message names the parameter and its unit."""


@dataclasses.dataclass(frozen=True)
class Spec:
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


def parameter(
    default: Any,
    description: str,
    *,
    unit: str = '',
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[str] = (),
    read_only: bool = False,
) -> Any:
    """Declare one field of a parameter dataclass (see the module docstring)."""
    spec = Spec(description, unit, low, high, tuple(choices), read_only)
    return dataclasses.field(default=default, metadata={_SPEC: spec})


@dataclasses.dataclass(frozen=True)
class _Field:
    name: str
    kind: type
    default: Any
    spec: Spec

    def descriptor(self, kind: Parameter.Type) -> ParameterDescriptor:
        spec = self.spec
        unit = f' [{spec.unit}]' if spec.unit else ''
        descriptor = ParameterDescriptor(
            description=f'{spec.description}{unit}', read_only=spec.read_only
        )
        constraints = []
        if spec.choices:
            constraints.append(f'one of: {", ".join(spec.choices)}')
        if spec.low is not None or spec.high is not None:
            low = '-inf' if spec.low is None else f'{spec.low:g}'
            high = 'inf' if spec.high is None else f'{spec.high:g}'
            constraints.append(f'in [{low}, {high}]{unit}')
        descriptor.additional_constraints = '; '.join(constraints)
        if self.kind in (bool, int, str):
            descriptor.type = kind.value
        else:
            # An integer on the command line (rate:=10) is a fine double, and an empty list has
            # no type of its own: this table's check converts and refuses instead.
            descriptor.dynamic_typing = True
        if self.kind is float:
            if spec.low is not None and spec.high is not None:
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))
                ]
        elif self.kind is int and spec.low is not None and spec.high is not None:
            descriptor.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high))
            ]
        return descriptor

    def check(self, value: Any) -> Any:
        """Return ``value`` as this field's type, or raise ValueError naming field and unit."""
        spec = self.spec
        unit = f' {spec.unit}' if spec.unit else ''
        if self.kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f'{self.name}: expected a number{unit and " in" + unit}, '
                                 f'got {value!r}')
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f'{self.name}: expected a finite number{unit and " in" + unit},'
                                 f' got {value}')
        elif self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f'{self.name}: expected an integer{unit}, got {value!r}')
        elif self.kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f'{self.name}: expected true or false, got {value!r}')
        elif self.kind is str:
            if not isinstance(value, str):
                raise ValueError(f'{self.name}: expected a string, got {value!r}')
        else:
            # tuple[str, ...] or tuple[float, ...]: arrays arrive as lists.
            if not isinstance(value, list | tuple):
                raise ValueError(f'{self.name}: expected a list, got {value!r}')
            value = tuple(value)
        if spec.choices and value not in spec.choices:
            raise ValueError(
                f'{self.name}: expected one of {", ".join(spec.choices)}, got {value!r}'
            )
        if isinstance(value, int | float) and not isinstance(value, bool):
            low, high = spec.low, spec.high
            if (low is not None and value < low) or (high is not None and value > high):
                text_low = '-inf' if low is None else f'{low:g}'
                text_high = 'inf' if high is None else f'{high:g}'
                raise ValueError(
                    f'{self.name}: must lie in [{text_low}, {text_high}]{unit}, got {value:g}'
                )
        return value


def _fields(schema: type[Any]) -> dict[str, _Field]:
    hints = typing.get_type_hints(schema)
    out = {}
    for item in dataclasses.fields(schema):
        spec = item.metadata.get(_SPEC)
        if spec is None:
            raise TypeError(f'{schema.__name__}.{item.name} is not declared with parameter()')
        hint = hints[item.name]
        kind = hint if hint in (float, int, bool, str) else tuple
        out[item.name] = _Field(item.name, kind, item.default, spec)
    return out


def check_values(schema: type[P], values: Mapping[str, Any]) -> P:
    """
    Return ``schema``'s snapshot with ``values`` over its defaults, checked as a node checks them.

    For callers that must refuse a bad value before any node starts (the session command): the
    same checks as ``ParameterTable`` at start-up, without a node. A ValueError names the
    parameter and its unit; a name the schema does not declare is refused too.
    """
    fields = _fields(schema)
    checked = {}
    for name, value in values.items():
        item = fields.get(name)
        if item is None:
            raise ValueError(f'{name}: unknown parameter (known: {", ".join(sorted(fields))})')
        checked[name] = item.check(value)
    return schema(**checked)


class ParameterTable(Generic[P]):
    """The declared parameters of one node and their current typed snapshot."""

    def __init__(
        self,
        node: Node,
        schema: type[P],
        on_change: Callable[[P], None] | None = None,
    ) -> None:
        self._node = node
        self._schema = schema
        self._fields = _fields(schema)
        self._on_change = on_change
        values = {}
        for name, item in self._fields.items():
            default = list(item.default) if isinstance(item.default, tuple) else item.default
            # Declared loosely first so that a bad start-up value meets this table's check, whose
            # reason names the parameter and its unit; the full descriptor follows.
            provisional = ParameterDescriptor(description=item.spec.description,
                                              dynamic_typing=True)
            try:
                declared = node.declare_parameter(name, default, provisional)
                values[name] = item.check(declared.value)
                node.set_descriptor(name, item.descriptor(declared.type_))
            except (ParameterException, ValueError) as error:
                raise ParameterError(f'parameter {error}') from None
        try:
            self._values = schema(**values)
        except ValueError as error:
            raise ParameterError(f'parameter {error}') from None
        self._checks: list[Callable[[P], None]] = []
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._commit)

    @property
    def values(self) -> P:
        """The current values: a frozen snapshot, replaced whole on every accepted change."""
        return self._values

    def add_check(self, check: Callable[[P], None]) -> None:
        """
        Add a check that needs more than the values (the experiment file, the device).

        ``check`` raises ValueError naming the parameter and unit; it runs at once on the current
        values (a failure is a ParameterError) and then on every change before it is accepted.
        """
        try:
            check(self._values)
        except ValueError as error:
            raise ParameterError(f'parameter {error}') from None
        self._checks.append(check)

    def _candidate(self, params: Sequence[Parameter]) -> P:
        values = dataclasses.asdict(self._values)  # type: ignore[call-overload]
        for param in params:
            item = self._fields.get(param.name)
            if item is not None:
                values[param.name] = item.check(param.value)
        candidate = self._schema(**values)
        for check in self._checks:
            check(candidate)
        return candidate

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._candidate(params)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _commit(self, params: list[Parameter]) -> None:
        if not any(param.name in self._fields for param in params):
            return
        self._values = self._candidate(params)
        if self._on_change is not None:
            self._on_change(self._values)
