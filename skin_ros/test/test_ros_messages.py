"""Plain tests of the labelled arrays and the diagnostics builder."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from rclpy.time import Time as RclpyTime
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from skin_ros.arrays import array_message, array_values, nanoseconds_of
from skin_ros.diagnostics import (
    format_value,
    Level,
    level_of,
    parse_bool,
    printable,
    Readiness,
    Refusals,
    Status,
    status_values,
)
from skin_ros.names import CURVATURE, CURVATURE_REFERENCE, MODEL, SegmentNames, status_name


def test_array_round_trip_and_non_finite_as_nan():
    msg = array_message([1.0, math.inf, -math.inf, 2], 'actuator')
    assert msg.layout.dim[0].label == 'actuator' and msg.layout.dim[0].size == 4
    values = array_values(msg, 'actuator', 4, 'Pa')
    assert values[0] == 1.0 and values[3] == 2.0
    assert math.isnan(values[1]) and math.isnan(values[2])


def test_array_refusals_name_layout_size_and_unit():
    with pytest.raises(ValueError, match=r"layout label must be 'sensor', got 'actuator'"):
        array_values(array_message([0.0] * 6, 'actuator'), 'sensor', 6, 'IC')
    with pytest.raises(ValueError, match='expected 4 values in Pa, got 100000'):
        array_values(Float64MultiArray(data=[0.0] * 100000), 'actuator', 4, 'Pa')
    unlabelled = Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0])
    assert array_values(unlabelled, 'actuator', 4, 'Pa') == [1.0, 2.0, 3.0, 4.0]
    long_label = Float64MultiArray()
    long_label.layout.dim.append(MultiArrayDimension(label='x' * 1000))
    with pytest.raises(ValueError) as error:
        array_values(long_label, 'actuator', 4, 'Pa')
    assert len(str(error.value)) < 100


def test_values_are_typed_and_formatted_one_way():
    assert format_value(True) == 'true' and format_value(False) == 'false'
    assert format_value(3) == '3' and format_value(0.1 + 0.2) == '0.3'
    assert format_value(math.nan) == 'nan' and format_value(None) == ''
    assert parse_bool('true') and not parse_bool('false')
    with pytest.raises(ValueError, match="expected 'true' or 'false'"):
        parse_bool('yes')


def test_printable_escapes_what_could_forge_log_lines():
    text = printable('ok\n[FATAL] forged\x1b[31m\r\u2603')
    assert '\n' not in text and '\r' not in text and '\x1b' not in text
    assert text == 'ok\\n[FATAL] forged\\x1b[31m\\r\\u2603'
    assert len(printable('x' * 10000)) == 256


def test_status_worst_level_leads_and_readiness_is_typed():
    segment = SegmentNames('skin', 'seg0')
    status = Status(status_name('learner', segment.label), segment.label)
    status.report(Level.WARN, 'slow')
    status.report(Level.ERROR, 'stale')
    status.report(Level.WARN, 'noisy')
    status.readiness(Readiness.blocked('no geometry'))
    status.set(samples=12, stiffness=0.065)
    msg = status.to_msg()
    assert isinstance(msg, DiagnosticStatus)
    assert level_of(msg) is Level.ERROR and msg.message == 'stale; slow; noisy'
    values = status_values(msg)
    assert values == {'ready': 'false', 'not_ready': 'no geometry', 'samples': '12',
                      'stiffness': '0.065'}
    ready = Status('x')
    ready.readiness(Readiness.now())
    assert status_values(ready.to_msg())['ready'] == 'true' and ready.to_msg().message == 'ok'


@pytest.mark.parametrize('sec, nanosec', [(0, 0), (12, 250_000_000), (1_766_000_000, 999_999_999),
                                          (2**31 - 1, 1)])
def test_a_stamp_in_nanoseconds_is_rclpy_time_exactly(sec, nanosec):
    stamp = Time(sec=sec, nanosec=nanosec)
    assert nanoseconds_of(stamp) == RclpyTime.from_msg(stamp).nanoseconds
    assert isinstance(nanoseconds_of(stamp), int)


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(text)


class _Node:
    def __init__(self):
        self.logger = _Logger()

    def get_logger(self):
        return self.logger


def test_refusals_log_each_input_at_once_then_once_a_second_and_report_every_input():
    node = _Node()
    refusals = Refusals(node)
    for _ in range(5):
        refusals.refuse(CURVATURE, '(nan, 0) is not finite (1/m)')
    refusals.refuse(MODEL, 'radius must be > 0 m\n[FATAL] forged')
    # The second input is logged at once, not hidden behind the first one's throttle.
    assert node.logger.lines == [f'{CURVATURE} refused: (nan, 0) is not finite (1/m)',
                                 f'{MODEL} refused: radius must be > 0 m\\n[FATAL] forged']
    status = Status(status_name('controller', SegmentNames('skin', 'seg0').label))
    refusals.report(status)
    assert status.level == Level.WARN
    assert status.message.startswith(f'{MODEL} refused (and 1 other inputs): radius must be > 0 m')
    assert status.values['inputs_refused'] == 6
    assert status.values[f'refused {CURVATURE}'] == '(nan, 0) is not finite (1/m)'
    assert refusals.last.startswith(f'{MODEL} refused: ')
    # Each input's own count: a wait for one input's refusal is not met by another's.
    assert (refusals.count(CURVATURE), refusals.count(MODEL),
            refusals.count(CURVATURE_REFERENCE)) == (5, 1, 0)
