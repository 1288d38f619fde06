"""Tier 2: parameter tables declare, check and snapshot parameters on a real node."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from rclpy.parameter import Parameter

from skin_ros.parameter_spec import check_values, parameter, ParameterError
from skin_ros.params import ParameterTable
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')


@dataclass(frozen=True)
class Example:
    rate: float = parameter(10.0, 'control rate', unit='Hz', low=1.0, high=1000.0)
    count: int = parameter(3, 'how many', low=1, high=10)
    mode: str = parameter('ff', 'control mode', choices=('ff', 'fb', 'ff_fb'))
    enabled: bool = parameter(False, 'start enabled')
    backend: str = parameter('sim', 'device backend', read_only=True)
    topics: tuple[str, ...] = parameter(('a', 'b'), 'topics to record')
    low: float = parameter(0.0, 'lower bound', unit='Pa', low=0.0, high=1e6)
    high: float = parameter(1.0, 'upper bound', unit='Pa', low=0.0, high=1e6)

    def __post_init__(self) -> None:
        if self.low > self.high:
            raise ValueError(f'low ({self.low:g} Pa) must not exceed high ({self.high:g} Pa)')


def make(ros, **overrides):
    import rclpy

    node = rclpy.create_node(
        'params_example', context=ros.context,
        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    ros.add(node)
    return node, ParameterTable(node, Example)


def test_declared_with_descriptors_and_typed_snapshot(ros):
    node, table = make(ros)
    assert table.values == Example()
    descriptor = node.describe_parameter('rate')
    assert 'control rate' in descriptor.description and '[Hz]' in descriptor.description
    assert descriptor.floating_point_range[0].from_value == 1.0
    assert node.describe_parameter('count').integer_range[0].to_value == 10
    assert 'one of: ff, fb, ff_fb' in node.describe_parameter('mode').additional_constraints
    assert node.describe_parameter('backend').read_only
    assert table.values.topics == ('a', 'b')


def test_integer_given_for_a_float_is_converted(ros):
    _, table = make(ros, rate=100)
    assert table.values.rate == 100.0 and isinstance(table.values.rate, float)


@pytest.mark.parametrize(('name', 'value', 'expected'), [
    ('rate', 5000.0, r'rate: must lie in \[1, 1000\] Hz, got 5000'),
    ('rate', 'fast', "rate: expected a number in Hz, got 'fast'"),
    ('mode', 'pid', 'mode: expected one of ff, fb, ff_fb'),
    ('low', 2.0, r'low \(2 Pa\) must not exceed high \(1 Pa\)'),
])
def test_bad_start_up_values_name_the_parameter_and_unit(ros, name, value, expected):
    with pytest.raises(ParameterError, match=expected):
        make(ros, **{name: value})


def test_set_at_run_time_is_checked_and_snapshot_replaced(ros):
    node, table = make(ros)
    changes = []
    table._on_change = changes.append
    before = table.values
    result = node.set_parameters([Parameter('mode', value='pid')])[0]
    assert not result.successful and 'mode: expected one of' in result.reason
    result = node.set_parameters([Parameter('low', value=5.0)])[0]
    assert not result.successful and 'must not exceed high' in result.reason
    assert table.values is before and changes == []
    assert node.set_parameters([Parameter('rate', value=20)])[0].successful
    assert table.values.rate == 20.0 and before.rate == 10.0
    assert changes == [table.values]
    assert not node.set_parameters([Parameter('backend', value='serial')])[0].successful
    assert table.values.backend == 'sim'
    result = node.set_parameters_atomically(
        [Parameter('high', value=10.0), Parameter('low', value=5.0)])
    assert result.successful and (table.values.low, table.values.high) == (5.0, 10.0)


def test_a_field_without_a_declaration_is_a_defect(ros):
    import rclpy

    @dataclass(frozen=True)
    class Undeclared:
        rate: float = 1.0

    node = ros.add(rclpy.create_node('undeclared', context=ros.context))
    with pytest.raises(TypeError, match='rate is not declared with parameter'):
        ParameterTable(node, Undeclared)


def test_values_are_checked_without_a_node_as_a_node_checks_them():
    assert check_values(Example, {'rate': 100, 'topics': ['x']}) == Example(rate=100.0,
                                                                              topics=('x',))
    with pytest.raises(ValueError, match=r'rate: must lie in \[1, 1000\] Hz, got 5000'):
        check_values(Example, {'rate': 5000.0})
    with pytest.raises(ValueError, match='must not exceed high'):
        check_values(Example, {'low': 2.0})
    with pytest.raises(ValueError, match=r'raet: unknown parameter \(known: backend, count'):
        check_values(Example, {'raet': 1.0})
    with pytest.raises(ValueError, match='mode: expected one of ff, fb, ff_fb'):
        check_values(Example, {'mode': 'pid'})
