import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from skin_driver.backend import Reading, SegmentReading
from skin_driver.safety import CommandGate, SetpointTracking
from skin_model.pressures import VENTED
from skin_ros.names import PRESSURE_COMMAND

MAX = 172368.925


def gate(timeout=0.5):
    return CommandGate(2, MAX, timeout)


def test_valid_command_passes_until_the_watchdog_vents():
    g = gate()
    assert g.submit(0, [1000.0, 0.0, 2000.0, 0.0], now=10.0) is None
    assert g.setpoints(10.4)[0] == (1000.0, 0.0, 2000.0, 0.0)
    assert g.setpoints(10.4)[1] == VENTED  # never commanded
    assert g.setpoints(10.51)[0] == VENTED
    assert g.segments[0].timeouts == 1
    assert g.setpoints(11.0)[0] == VENTED
    assert g.segments[0].timeouts == 1  # one timeout, not one per cycle


@pytest.mark.parametrize(('values', 'fragment'), [
    ([1.0, 2.0, 3.0], 'must have 4 values'),
    ([1.0, 2.0, 3.0, 4.0, 5.0], 'must have 4 values'),
    ([math.nan, 0.0, 0.0, 0.0], f'{PRESSURE_COMMAND}[0] must be finite'),
    ([0.0, math.inf, 0.0, 0.0], f'{PRESSURE_COMMAND}[1] must be finite'),
    ([0.0, 0.0, -1.0, 0.0], f'{PRESSURE_COMMAND}[2] = -1 Pa is negative'),
    ([0.0, 0.0, 0.0, 2e5], 'exceeds max_pressure'),
])
def test_bad_command_is_refused_whole_and_the_last_valid_one_stays(values, fragment):
    g = gate()
    assert g.submit(0, [500.0, 0.0, 0.0, 0.0], now=0.0) is None
    reason = g.submit(0, values, now=0.1)
    assert reason is not None and fragment in reason and 'Pa' in reason
    assert g.segments[0].rejected == 1
    assert g.setpoints(0.2)[0] == (500.0, 0.0, 0.0, 0.0)
    # The refused command did not feed the watchdog: timeout counts from the valid one.
    assert g.setpoints(0.51)[0] == VENTED


def test_estop_latches_until_reset_and_reset_needs_a_fresh_command():
    g = gate()
    g.submit(0, [500.0] * 4, now=0.0)
    g.estop()
    assert g.setpoints(0.1) == [VENTED, VENTED]
    g.submit(0, [600.0] * 4, now=0.2)  # accepted but not actuated while latched
    assert g.setpoints(0.25) == [VENTED, VENTED]
    g.reset()
    assert g.setpoints(0.3) == [VENTED, VENTED]
    g.submit(0, [700.0] * 4, now=0.35)
    assert g.setpoints(0.4)[0] == (700.0,) * 4


def test_lowering_max_pressure_bounds_the_held_command_at_once():
    g = gate()
    g.submit(1, [150e3, 0.0, 0.0, 0.0], now=0.0)
    g.max_pressure = 100e3
    assert g.setpoints(0.1)[1] == (100e3, 0.0, 0.0, 0.0)
    assert g.submit(1, [120e3, 0.0, 0.0, 0.0], now=0.2) is not None


def test_construction_refuses_nonsense():
    with pytest.raises(ValueError, match='max_pressure'):
        CommandGate(1, -1.0, 0.5)
    with pytest.raises(ValueError, match='command_timeout'):
        CommandGate(1, MAX, 0.0)


values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(MAX),
                   st.just(-0.0), st.floats(min_value=0.0, max_value=MAX))
commands = st.lists(values, min_size=0, max_size=6)
events = st.lists(st.tuples(st.sampled_from(['cmd', 'cmd', 'cmd', 'estop', 'reset', 'lower']),
                            st.integers(0, 1), commands,
                            st.floats(min_value=0.0, max_value=1.0)), max_size=60)


@settings(max_examples=300, deadline=None)
@given(events)
def test_no_sequence_of_commands_reaches_the_device_out_of_bounds(sequence):
    g = gate()
    now = 0.0
    ceiling = MAX
    for kind, segment, values_, dt in sequence:
        now += dt
        if kind == 'cmd':
            g.submit(segment, values_, now)
        elif kind == 'estop':
            g.estop()
        elif kind == 'reset':
            g.reset()
        else:
            ceiling = max(1.0, ceiling / 2.0)
            g.max_pressure = ceiling
        for pressures in g.setpoints(now):
            assert len(pressures) == 4
            for p in pressures:
                assert math.isfinite(p) and 0.0 <= p <= ceiling
            if g.estopped:
                assert pressures == VENTED


def test_check_reading_turns_implausible_values_into_nan_and_names_them():
    from skin_driver.backend import Reading, SegmentReading
    from skin_driver.safety import check_reading

    limit = 206843.0
    good = SegmentReading((20000.0, 0.0, 21000.0, 21000.0, 25000.0, 25000.0),
                          (1000.0, -2000.0, 0.0, limit))
    bad = SegmentReading((65535.0, -1.0, math.inf, 21000.0, 25000.0, 25000.0),
                         (-2147483648.0, 0.0, 1e6, math.nan))
    reading, problems = check_reading(Reading(1.0, (good, bad)), limit)
    assert reading.segments[0] == good and problems[0] == ''
    counts = reading.segments[1].counts
    assert all(math.isnan(c) for c in counts[:3]) and counts[3] == 21000.0
    pressures = reading.segments[1].pressures
    assert math.isnan(pressures[0]) and pressures[1] == 0.0 and math.isnan(pressures[2])
    assert problems[1] == ('implausible measured pressure on a1: -2.14748e+09 Pa '
                           '(plausible -20684 to 227527 Pa)')


def _reading(measured, applied, stamp=0.0):
    return Reading(stamp, (SegmentReading((2e4,) * 6, tuple(measured), tuple(applied), None),),
                   frozenset())


def test_a_regulator_off_its_set_point_is_a_problem_after_the_hold_and_latches_until_reset():
    tracking = SetpointTracking(20e3, hold=2.0)
    off = _reading([0.0, 0.0, 0.0, 100e3], [0.0, 0.0, 0.0, 150e3])
    assert tracking.check(off, 172e3, 10.0) == ['']
    assert tracking.check(off, 172e3, 11.9) == ['']  # filling: not yet a fault
    problem = tracking.check(off, 172e3, 12.0)[0]
    assert problem.startswith('a4 does not follow its set point: measured 100000 Pa, set 150000')
    assert problem.endswith('latched until reset')
    # Vented, it reads its set point again, and the fault stays until the reset.
    vented = _reading([0.0] * 4, [0.0] * 4)
    assert tracking.check(vented, 172e3, 13.0) == [problem]
    tracking.reset()
    assert tracking.check(vented, 172e3, 14.0) == ['']
    assert tracking.faults == 1


def test_a_regulator_above_max_pressure_is_a_problem_sooner_and_nan_is_skipped():
    tracking = SetpointTracking(20e3, hold=2.0, overpressure=0.5)
    assert tracking.check(_reading([math.nan, 0.0, 0.0, 160e3], [50e3, 0.0, 0.0, 172e3]),
                          172e3, 0.0) == ['']
    over = _reading([0.0, 0.0, 0.0, 193e3], [0.0, 0.0, 0.0, 172e3])
    assert tracking.check(over, 172e3, 0.0) == ['']
    problem = tracking.check(over, 172e3, 0.5)[0]
    assert problem.startswith('a4 measured 193000 Pa, above max_pressure 172000 Pa')
    # max_pressure lowered below a held pressure: the regulator vents down within the time.
    tracking = SetpointTracking(20e3, hold=2.0, overpressure=0.5)
    assert tracking.check(_reading([0.0, 0.0, 0.0, 170e3], [0.0, 0.0, 0.0, 100e3]), 100e3,
                          0.0) == ['']
    assert tracking.check(_reading([0.0, 0.0, 0.0, 105e3], [0.0, 0.0, 0.0, 100e3]), 100e3,
                          0.2) == ['']
    assert tracking.check(_reading([0.0, 0.0, 0.0, 200e3], [0.0, 0.0, 0.0, 100e3]), 100e3,
                          0.6) == ['']
    # Within the tolerance it is the regulator's band, not a fault, however long.
    tracking = SetpointTracking(20e3, hold=2.0)
    band = _reading([0.0, 0.0, 0.0, 140e3], [0.0, 0.0, 0.0, 150e3])
    assert tracking.check(band, 172e3, 0.0) == tracking.check(band, 172e3, 100.0) == ['']
    with pytest.raises(ValueError, match='tolerance must be > 0 Pa'):
        SetpointTracking(math.nan)
