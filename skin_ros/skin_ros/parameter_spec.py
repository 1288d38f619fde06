"""
Parameter declarations without rclpy: one declaration per parameter, its checks, a typed snapshot.

In the spirit of generate_parameter_library, a node's parameters are a frozen dataclass whose
fields are declared with ``parameter(...)``: default, description, unit, range or choices and
read-only. ``check_values`` turns values into the checked snapshot exactly as the node will, so
the session and the bag replay build a node's settings from the node's own declaration, with no
default written twice. ``skin_ros.params.ParameterTable`` declares the same fields on a node.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import dataclasses
import math
import re
import typing
from typing import Any, TypeVar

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
class Field:
    """One declared parameter: its name, Python type, default and specification."""

    name: str
    kind: type
    default: Any
    spec: Spec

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


def fields(schema: type[Any]) -> dict[str, Field]:
    """Every declared field of a parameter dataclass, by name (TypeError: one is undeclared)."""
    hints = typing.get_type_hints(schema)
    out = {}
    for item in dataclasses.fields(schema):
        spec = item.metadata.get(_SPEC)
        if spec is None:
            raise TypeError(f'{schema.__name__}.{item.name} is not declared with parameter()')
        hint = hints[item.name]
        kind = hint if hint in (float, int, bool, str) else tuple
        out[item.name] = Field(item.name, kind, item.default, spec)
    return out


def check_values(schema: type[P], values: Mapping[str, Any]) -> P:
    """
    Return ``schema``'s snapshot with ``values`` over its defaults, checked as a node checks them.

    For callers that must refuse a bad value before any node starts (the session command): the
    same checks as ``ParameterTable`` at start-up, without a node. A ValueError names the
    parameter and its unit; a name the schema does not declare is refused too.
    """
    declared = fields(schema)
    checked = {}
    for name, value in values.items():
        item = declared.get(name)
        if item is None:
            raise ValueError(f'{name}: unknown parameter (known: {", ".join(sorted(declared))})')
        checked[name] = item.check(value)
    return schema(**checked)


def defaults(schema: type[P]) -> P:
    """``schema``'s snapshot with every parameter at its declared default."""
    return check_values(schema, {})


def compile_pattern(name: str, pattern: str) -> re.Pattern[str] | None:
    """Compile a parameter's regular expression ('' = none); ValueError names the parameter."""
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as error:
        raise ValueError(f'{name}: {pattern!r} is not a regular expression ({error})') from None

