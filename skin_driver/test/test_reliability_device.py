"""
Reliability, device faults: the driver in this process on the simulated plant, faults injected.

A regulator that sticks or leaks, a sensor that reads out of range, an I2C bus that fails, a
device that stops answering: each must end in the documented state (skin_driver/README.md:
diagnostics level, segment vented or held), nothing may crash, and the driver must recover when
the fault clears. Times are wall time from the injection; their bounds are the documented
mechanism's (TRACKING_TIME, reconnect back-off) with room for a loaded machine.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from skin_driver.driver import Driver
from skin_driver.safety import TRACKING_TIME
from skin_model import defaults
from skin_ros.arrays import nanoseconds_of
from skin_ros.diagnostics import Level, level_of, status_values
from skin_ros.names import DIAGNOSTICS, RobotNames, status_name
from skin_sim.faults import DeviceSilent, RegulatorLeak, RegulatorStuck, SensorStuck
from skin_sim.regulator import FILL_VALVE
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
MAX = defaults.MAX_PRESSURE
COMMAND = [0.0, 0.0, 60e3, 150e3]


class Rig:
    """The driver, a commander at 20 Hz, and what it publishes."""

    def __init__(self, ros, **params):
        self.ros = ros
        params.setdefault('seed', 3)
        self.driver = ros.make(Driver, params)
        backend = self.driver.backend
        self.plant = backend.plant
        self.command = list(COMMAND)
        helper = ros.helper
        publisher = helper.create_publisher(Float64MultiArray, SEG.pressure_command, 10)
        helper.create_timer(0.05, lambda: publisher.publish(
            Float64MultiArray(data=self.command)) if self.command is not None else None)
        self.diagnostics: list[DiagnosticArray] = []
        helper.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 100)
        self.applied: list[list[float]] = []
        self.applied_at: list[int] = []  # when the driver published each
        helper.create_subscription(Float64MultiArray, SEG.pressure_applied,
                                   self._keep(self.applied, self.applied_at), 1000)
        self.raw: list[list[float]] = []
        self.raw_at: list[int] = []
        helper.create_subscription(Float64MultiArray, SEG.sensors_raw,
                                   self._keep(self.raw, self.raw_at), 1000)

    @staticmethod
    def _keep(values, stamps):
        """A callback keeping each array and its DDS source timestamp (ns of system time)."""
        def keep(msg, info):
            values.append(list(msg.data))
            stamps.append(info['source_timestamp'])
        return keep

    @staticmethod
    def published_after(samples, stamps, since):
        """
        Return the samples the driver published after ``since`` (ns of system time), but the first.

        Judged by when the driver published each one (its DDS source timestamp), not by when this
        process took it: under load, samples published before a change are still queued here
        after it. The first one published after it may come from the device cycle under way.
        """
        return [s for s, at in zip(samples, stamps, strict=True) if at > since][1:]

    def status(self, subject):
        """Publish the driver's diagnostics now; return the subject's status from that array."""
        # By stamp, not by arrival: an array the driver's timer published just before can
        # arrive after this call and tell of the state before it.
        since = nanoseconds_of(self.driver.get_clock().now().to_msg())
        self.driver.diagnostics.publish()
        name = status_name('driver', ROBOT.label(subject))

        def ours():
            return [s for a in self.diagnostics if nanoseconds_of(a.header.stamp) >= since
                    for s in a.status if s.name == name]

        self.ros.spin_until(ours, 3.0)
        found = ours()
        return found[-1] if found else None

    def reset(self):
        client = self.ros.helper.create_client(Trigger, ROBOT.reset)
        assert self.ros.spin_until(client.service_is_ready, 5.0)
        future = client.call_async(Trigger.Request())
        assert self.ros.spin_until(future.done, 5.0)
        return future.result().message

    def wait(self, subject, condition, timeout):
        """Wait until the subject's status meets ``condition``; return it and the seconds."""
        start = time.monotonic()
        deadline = start + timeout
        while time.monotonic() < deadline:
            status = self.status(subject)
            if status is not None and condition(status):
                return status, time.monotonic() - start
            self.ros.spin_for(0.05)
        raise AssertionError(f'{subject}: never {condition.__doc__ or "met"}; last: '
                             f'{self.status(subject)}')

    def following(self):
        """Whether the regulators follow the command again (a4 pressurised as commanded)."""
        # Within a set-point step of the i2c registers (0.147 psi).
        return bool(self.applied) and abs(self.applied[-1][3] - self.command[3]) < 1100.0 \
            and abs(self.plant.true_pressures(0)[3] - self.command[3]) < 15e3


def error(status):
    """ERROR"""
    return level_of(status) is Level.ERROR


def ok(status):
    """OK"""
    return level_of(status) is Level.OK


def test_a_regulator_stuck_open_is_an_error_and_its_segment_vented(ros, reliability):
    """
    Regression: stuck while filling, a regulator reached the 30 psi supply, above max_pressure,
    while the driver reported OK; nothing compared the measured pressure with the set point.
    """
    rig = Rig(ros)
    assert ros.spin_until(rig.following, 5.0)
    rig.command = [0.0, 0.0, 60e3, MAX]
    # Frozen with its fill valve open: once the command has opened it (a fixed 50 ms lost that
    # race under load, and the regulator froze closed at the old set point).
    regulator = rig.plant.regulator(0, 3)
    assert ros.spin_until(lambda: regulator.valves & FILL_VALVE, 5.0), 'a4 never filled'
    rig.plant.inject(RegulatorStuck(0, 3))
    status, seconds = rig.wait('seg0', error, 10.0)
    assert 'a4 measured' in status.message and 'above max_pressure' in status.message, \
        status.message
    ros.spin_for(0.3)
    vented = rig.applied[-1]
    reliability.row('device', 'regulator a4 stuck with its fill valve open, commanded to '
                    'max_pressure (sim)',
                    f'ERROR on driver: skin/seg0 naming a4 above max_pressure; segment vented '
                    f'(applied {vented}); the stuck actuator reaches the supply', seconds, 's',
                    5.0, ok=seconds <= 5.0 and vented == [0.0] * 4)
    rig.plant.clear_faults()
    ros.spin_for(0.5)
    assert error(rig.status('seg0')), 'a regulator fault must latch until reset'
    assert 'regulator faults cleared' in rig.reset()
    status, recovered = rig.wait('seg0', ok, 10.0)
    assert ros.spin_until(rig.following, 5.0)
    reliability.row('device', 'the stuck regulator freed again, then /skin/reset',
                    'ERROR latched until the reset; then OK, the segment follows its commands',
                    recovered, 's', 5.0)


def test_a_regulator_stuck_closed_while_pressurised_is_an_error_after_the_tracking_time(
        ros, reliability):
    rig = Rig(ros)
    regulator = rig.plant.regulator(0, 3)
    assert ros.spin_until(lambda: rig.following() and regulator.valves == 0, 5.0)
    rig.plant.inject(RegulatorStuck(0, 3))  # valves closed, holding 150 kPa
    rig.command = [0.0, 0.0, 60e3, 0.0]
    status, seconds = rig.wait('seg0', error, TRACKING_TIME + 5.0)
    assert 'a4 does not follow its set point' in status.message, status.message
    ros.spin_for(0.3)
    reliability.row('device', 'regulator a4 stuck closed at 150 kPa, commanded to vent (sim)',
                    'ERROR on driver: skin/seg0 naming a4 and both pressures; segment vented',
                    seconds, 's', TRACKING_TIME + 3.0,
                    ok=TRACKING_TIME - 0.5 <= seconds <= TRACKING_TIME + 3.0
                    and rig.applied[-1] == [0.0] * 4)
    rig.plant.clear_faults()
    rig.command = list(COMMAND)
    ros.spin_for(0.5)
    assert error(rig.status('seg0')), 'a regulator fault must latch until reset'
    rig.reset()
    rig.wait('seg0', ok, 10.0)
    assert ros.spin_until(rig.following, 5.0)


@pytest.mark.parametrize(('rate', 'held'), [(50e3, True), (5e6, False)], ids=['slow', 'fast'])
def test_a_leaking_regulator_is_held_while_it_keeps_up_and_an_error_when_not(ros, reliability,
                                                                             rate, held):
    rig = Rig(ros)
    assert ros.spin_until(rig.following, 5.0)
    rig.plant.inject(RegulatorLeak(0, 3, rate))
    if held:
        ros.spin_for(TRACKING_TIME + 1.0)
        status = rig.status('seg0')
        pressure = float(rig.plant.true_pressures(0)[3])
        reliability.row('device', f'regulator a4 leaking {rate / 1e3:g} kPa/s at 150 kPa (sim)',
                        f'held: the regulator refills it, {pressure / 1e3:.0f} kPa; OK',
                        abs(pressure - COMMAND[3]), 'Pa', 15e3,
                        ok=ok(status) and abs(pressure - COMMAND[3]) <= 15e3)
    else:
        status, seconds = rig.wait('seg0', error, TRACKING_TIME + 5.0)
        assert 'a4 does not follow its set point' in status.message, status.message
        reliability.row('device', f'regulator a4 leaking {rate / 1e3:g} kPa/s, more than it can '
                        'fill (sim)', 'ERROR naming a4; segment vented', seconds, 's',
                        TRACKING_TIME + 3.0, ok=seconds <= TRACKING_TIME + 3.0)
    rig.plant.clear_faults()
    if not held:
        ros.spin_for(0.5)
        assert error(rig.status('seg0')), 'a regulator fault must latch until reset'
        rig.reset()
    rig.wait('seg0', ok, 10.0)
    assert ros.spin_until(rig.following, 5.0)


def test_a_sensor_reading_out_of_range_is_nan_and_the_segment_held(ros, reliability):
    rig = Rig(ros)
    assert ros.spin_until(rig.following, 5.0)
    rig.plant.inject(SensorStuck(0, 4, 70000.0))  # beyond the boards' u16 counts
    injected = time.time_ns()
    assert ros.spin_until(
        lambda: len(rig.published_after(rig.raw, rig.raw_at, injected)) > 20, 5.0)
    samples = rig.published_after(rig.raw, rig.raw_at, injected)
    published = {s[4] for s in samples if not math.isnan(s[4])}
    status = rig.status('seg0')
    reliability.row('device', 'sensor h1 reads 70000 IC, outside the u16 range (sim)',
                    'published as NaN on sensors/raw, never as a value; segment held '
                    '(commands still applied)', float(len(published)), 'values published', 0.0,
                    ok=not published and rig.following() and status is not None)
    rig.plant.clear_faults()
    mark = len(rig.raw)
    assert ros.spin_until(lambda: len(rig.raw) > mark + 5 and all(
        math.isfinite(v) for v in rig.raw[-1]), 5.0)


@pytest.mark.parametrize('backend', ['i2c', 'sim'])
def test_a_device_that_stops_answering_vents_reports_and_recovers(ros, reliability, backend):
    params = {'backend': 'i2c', 'i2c_bus': 'sim'} if backend == 'i2c' else {}
    rig = Rig(ros, reconnect_max=0.5, **params)
    assert ros.spin_until(rig.following, 5.0)
    faults = rig.driver.faults
    rig.plant.inject(DeviceSilent())  # on the register model every transfer fails (EREMOTEIO)
    status, seconds = rig.wait('device', error, 5.0)
    assert rig.driver.faults > faults and rig.driver.failure is None
    # Venting is best effort: a device that does not answer cannot be told; its own watchdog
    # (firmware) or the regulators' last set point hold until it answers again.
    setpoints = [round(rig.plant.regulator(0, a).setpoint) for a in range(4)]
    what = ('I2C bus error: every transfer fails with EREMOTEIO (i2c backend, register model)'
            if backend == 'i2c' else 'the simulated device stops answering (sim backend)')
    reliability.row('device', what, f'ERROR on driver: skin/device naming the fault; vent '
                    f'attempted (regulator set points now {setpoints} Pa); retried with back-off',
                    seconds, 's', 3.0, ok=seconds <= 3.0 and 'fault' in status.message)
    rig.plant.clear_faults()
    cleared = time.monotonic()
    assert ros.spin_until(rig.following, 10.0)
    resumed = time.monotonic() - cleared
    status = rig.wait('device', lambda s: status_values(s)['connected'] == 'true', 5.0)[0]
    reliability.row('device', f'{what.split(":")[0]} cleared', 'reconnected, commands applied '
                    'again', resumed, 's', 3.0)


def test_max_pressure_lowered_below_a_held_pressure_is_no_regulator_fault(ros, reliability):
    """The regulator vents down to the new ceiling: not a stuck valve, nothing latches."""
    rig = Rig(ros)
    assert ros.spin_until(rig.following, 5.0)
    rig.command = None  # the commander pauses: the held 150 kPa is what is lowered
    result = rig.driver.set_parameters([Parameter('max_pressure', value=80e3)])[0]
    changed = time.time_ns()
    assert result.successful, result.reason
    rig.command = [0.0, 0.0, 60e3, 75e3]  # and then commands within the new ceiling
    ros.spin_for(TRACKING_TIME + 1.0)
    # The samples of 150 kPa published before the change were still queued here after it under
    # load: a mark by count took them for the change's own (one fresh-suite run failed so).
    after = rig.published_after(rig.applied, rig.applied_at, changed)
    assert after, 'no pressure/applied published after the change'
    status = rig.status('seg0')
    pressure = float(rig.plant.true_pressures(0)[3])
    reliability.row('device', 'max_pressure lowered at run time from 172 to 80 kPa below a '
                    'held 150 kPa', f'the held command bounded at once, the regulator vented '
                    f'down and holds {pressure / 1e3:.0f} kPa as commanded; nothing latched',
                    pressure, 'Pa', 80e3 + 10.2e3,
                    ok=not error(status) and 'follow' not in status.message
                    and max(a[3] for a in after) <= 80e3)
