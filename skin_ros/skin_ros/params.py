"""
Parameter tables: one declaration per parameter gives its descriptor, its checks and a typed value.

The declarations themselves (``parameter``, ``check_values``) are pure and live in
``skin_ros.parameter_spec``. ``ParameterTable`` declares each field on the node with a full
descriptor, checks the start-up values (a ParameterError names the parameter and its unit),
refuses a bad value set at run time with the same reason, and keeps a typed snapshot (the
dataclass) that the node reads. A dataclass ``__post_init__`` that raises ValueError adds checks
across fields, ``add_check`` checks against what only the node knows; ``on_change`` is called with
the new snapshot after every accepted change.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from typing import Generic

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from skin_ros.parameter_spec import Field, fields, P, ParameterError


def descriptor(item: Field, kind: Parameter.Type) -> ParameterDescriptor:
    """Return the full ROS descriptor of a declared parameter, of the type it was declared as."""
    spec = item.spec
    unit = f' [{spec.unit}]' if spec.unit else ''
    out = ParameterDescriptor(
        description=f'{spec.description}{unit}', read_only=spec.read_only
    )
    constraints = []
    if spec.choices:
        constraints.append(f'one of: {", ".join(spec.choices)}')
    if spec.low is not None or spec.high is not None:
        low = '-inf' if spec.low is None else f'{spec.low:g}'
        high = 'inf' if spec.high is None else f'{spec.high:g}'
        constraints.append(f'in [{low}, {high}]{unit}')
    out.additional_constraints = '; '.join(constraints)
    if item.kind in (bool, int, str):
        out.type = kind.value
    else:
        # An integer on the command line (rate:=10) is a fine double, and an empty list has
        # no type of its own: this table's check converts and refuses instead.
        out.dynamic_typing = True
    if item.kind is float:
        if spec.low is not None and spec.high is not None:
            out.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high))
            ]
    elif item.kind is int and spec.low is not None and spec.high is not None:
        out.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high))
        ]
    return out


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
        self._fields = fields(schema)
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
                node.set_descriptor(name, descriptor(item, declared.type_))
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
