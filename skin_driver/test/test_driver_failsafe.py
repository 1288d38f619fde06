"""Tier 2: the driver survives every fault in its device loop, vents at once and reports it."""

from __future__ import annotations

from dataclasses import replace
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, String
import yaml

from skin_driver.backend import Condition, DeviceLimits, Reading
from skin_driver.driver import Driver, make_backend
from skin_interfaces.srv import ClaimActuation
from skin_model.config import ConfigError, ExperimentConfig
from skin_ros.declarations.driver_parameters import DriverParameters
from skin_ros.diagnostics import Level, level_of, status_values
from skin_ros.names import (
    DEVICE_SUBJECT,
    DIAGNOSTICS,
    RobotNames,
    SegmentNames,
    status_name,
)
from skin_ros.qos import LATCHED_QOS
from skin_ros.runner import CONFIGURATION_ERRORS
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
SEG = SegmentNames('skin', 'seg0')
ROBOT = RobotNames('skin')
LEARNER = SEG.node('learner')
CONTROLLER = SEG.node('controller')
COMMAND = [0.0, 0.0, 0.0, 80e3]


class Faulty:
    """A real sim backend with faults to inject: one exception, limits, conditions, readings."""

    def __init__(self, params: DriverParameters, experiment: ExperimentConfig) -> None:
        self.inner = make_backend(params, experiment)
        self.name = self.inner.name
        self.segment_count = self.inner.segment_count
        self.calls: list[str] = []
        self.raise_next: BaseException | None = None
        self.device_limits = self.inner.limits()
        #: What the device reports once opened (as in a PONG); None = the same as before.
        self.opened_limits: DeviceLimits | None = None
        self.opened = False
        self.conditions: frozenset[Condition] = frozenset()
        self.pressure_override: float | None = None
        self.delay = 0.0

    @property
    def plant(self):
        return self.inner.plant

    def open(self) -> None:
        self.calls.append('open')
        self.inner.open()
        self.opened = True

    def close(self) -> None:
        self.calls.append('close')
        self.inner.close()

    def cycle(self, setpoints, period) -> Reading:
        self.calls.append('cycle')
        if self.raise_next is not None:
            error, self.raise_next = self.raise_next, None
            raise error
        if self.delay:
            time.sleep(self.delay)  # a device that answers slowly: the delay is the fault itself
        reading = self.inner.cycle(setpoints, period)
        if self.pressure_override is not None:
            segment = reading.segments[0]
            pressures = (self.pressure_override, *segment.pressures[1:])
            reading = replace(reading, segments=(replace(segment, pressures=pressures),))
        return replace(reading, conditions=self.conditions)

    def vent(self) -> None:
        self.calls.append('vent')
        self.inner.vent()

    def limits(self) -> DeviceLimits:
        if self.opened and self.opened_limits is not None:
            return self.opened_limits
        return self.device_limits

    def counters(self):
        return self.inner.counters()


class Rig:
    """The driver with a Faulty backend, and a helper node commanding and listening to it."""

    def __init__(self, ros, **params) -> None:
        self.ros = ros
        self.backend: Faulty | None = None

        def factory(p, experiment):
            self.backend = Faulty(p, experiment)
            return self.backend

        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.driver = ros.add(Driver(context=ros.context, parameter_overrides=overrides,
                                     backend_factory=factory))
        node = ros.helper
        self.diagnostics: list[DiagnosticArray] = []
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)
        self.owners: list[str] = []
        node.create_subscription(String, SEG.owner,
                                 lambda m: self.owners.append(m.data), LATCHED_QOS)
        self.command_pub = node.create_publisher(Float64MultiArray, SEG.pressure_command, 10)
        self.claim_client = node.create_client(ClaimActuation, SEG.claim)

    @property
    def plant(self):
        return self.backend.plant

    def setpoint(self, actuator: int = 3) -> float:
        return self.plant.regulator(0, actuator).setpoint

    def command_until(self, values, condition, timeout=5.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.command_pub.publish(Float64MultiArray(data=list(values)))
            if self.ros.spin_until(condition, 0.05):
                return True
        return False

    def device_status(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name('driver', ROBOT.label(DEVICE_SUBJECT)):
                    return status
        return None

    def segment_status(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name('driver', SEG.label):
                    return status
        return None

    def wait_device(self, predicate, timeout=5.0):
        assert self.ros.spin_until(
            lambda: (s := self.device_status()) is not None and predicate(s), timeout), (
            f'device status never matched; last: {self.device_status()}')
        return self.device_status()

    def claim(self, claimant: str, claim: bool = True):
        assert self.ros.spin_until(self.claim_client.service_is_ready, 5.0)
        future = self.claim_client.call_async(ClaimActuation.Request(claimant=claimant,
                                                                     claim=claim))
        assert self.ros.spin_until(future.done, 5.0)
        return future.result()


@pytest.mark.parametrize('error', [RuntimeError('boom'), ValueError('bad set point'),
                                   ZeroDivisionError('division by zero')],
                         ids=lambda e: type(e).__name__)
def test_any_exception_in_the_device_loop_vents_at_once_and_reports_error(ros, error):
    rig = Rig(ros)
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    rig.backend.calls.clear()
    rig.backend.raise_next = error
    status = rig.wait_device(lambda s: level_of(s) is Level.ERROR)
    # The cycle that raised is followed directly by the vent: nothing else reached the device.
    calls = rig.backend.calls
    assert calls[calls.index('cycle') + 1] == 'vent', calls
    assert rig.setpoint() == 0.0
    assert type(error).__name__ in status.message and str(error) in status.message
    assert status_values(status)['faults'] == '1'
    # The loop lives on: it reconnects and actuates again once commands resume.
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    assert rig.driver._loop.is_alive()


def test_a_publish_failure_vents_and_the_loop_goes_on(ros):
    rig = Rig(ros)
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    publisher = rig.driver.raw_pubs[0]
    original = publisher.publish
    failures = []

    def broken(msg):
        if not failures:
            failures.append(msg)
            raise RuntimeError('publisher gone')
        original(msg)

    publisher.publish = broken
    status = rig.wait_device(lambda s: 'publisher gone' in s.message)
    assert level_of(status) is Level.ERROR and rig.setpoint() == 0.0
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)


def test_max_pressure_above_what_the_sim_can_deliver_is_refused_at_load(ros, tmp_path):
    config = tmp_path / 'high.yaml'
    config.write_text(yaml.safe_dump({'max_pressure': 250e3, 'segments': [
        {'name': 'seg0', 'skin': 'paper_2019', 'material': 'dragon_skin_10_slow'}]}))
    with pytest.raises(ConfigError, match=r'max_pressure: 250000 Pa is more than the sim backend '
                                          r'can deliver and measure \(206843 Pa\)') as caught:
        Driver(context=ros.context, parameter_overrides=[Parameter('config', value=str(config))])
    assert isinstance(caught.value, CONFIGURATION_ERRORS)


def test_a_device_limit_lower_than_the_experiment_is_adopted(ros):
    def strict(params, experiment):
        backend = Faulty(params, experiment)
        backend.opened_limits = DeviceLimits(100e3, 0.5)
        return backend

    driver = ros.add(Driver(context=ros.context, backend_factory=strict))
    assert ros.spin_until(lambda: driver.connected, 5.0)
    assert driver.gate.max_pressure == 100e3
    assert driver.gate.check([0.0, 0.0, 0.0, 120e3]) is not None


def test_a_device_watchdog_shorter_than_the_cycle_is_refused(ros):
    def hasty(params, experiment):
        backend = Faulty(params, experiment)
        backend.opened_limits = DeviceLimits(backend.device_limits.max_pressure, 0.005)
        return backend

    driver = ros.add(Driver(context=ros.context, backend_factory=hasty,
                            parameter_overrides=[Parameter('rate', value=50.0)]))
    assert ros.spin_until(lambda: driver.faults > 0, 5.0)
    assert not driver.connected
    assert 'watchdog (5 ms) is shorter than the driver' in driver.last_fault


def test_watchdog_vents_on_time_at_a_low_cycle_rate(ros):
    # At 1 Hz a check once per cycle would vent up to a second late; the loop wakes for it.
    rig = Rig(ros, rate=1.0)
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0, timeout=5.0)
    last = time.monotonic()
    assert ros.spin_until(lambda: rig.setpoint() == 0.0, 3.0)
    vented_after = time.monotonic() - last
    # command_timeout 0.5 s; margin for the executor and the 0.05 s spin granularity on a busy CI.
    assert vented_after < 0.5 + 0.2, vented_after


def test_implausible_measured_pressure_vents_the_segment_until_it_clears(ros, reliability):
    rig = Rig(ros)
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    rig.backend.pressure_override = -2147483648.0
    injected = time.monotonic()
    assert rig.command_until(COMMAND, lambda: (s := rig.segment_status()) is not None
                             and level_of(s) is Level.ERROR)
    seconds = time.monotonic() - injected
    status = rig.segment_status()
    assert 'implausible measured pressure on a1: -2.14748e+09 Pa' in status.message
    assert rig.setpoint() == 0.0
    measured = []
    ros.helper.create_subscription(Float64MultiArray, SEG.pressure_measured,
                                   lambda m: measured.append(list(m.data)), 10)
    assert ros.spin_until(lambda: len(measured) > 2, 2.0)
    assert all(m[0] != m[0] for m in measured[1:])  # published as NaN, never as a value
    reliability.row('device', "a regulator's pressure sensor reads -2.1e9 Pa, out of range",
                    'ERROR on driver: skin/seg0 naming a1 and the value; segment vented; '
                    'published as NaN', seconds, 's', 3.0)
    rig.backend.pressure_override = None
    cleared = time.monotonic()
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    reliability.row('device', 'the pressure sensor reads in range again',
                    'inhibit lifted, commands applied again', time.monotonic() - cleared, 's', 3.0)


def test_regulator_fault_vents_and_sensor_fault_warns(ros, reliability):
    rig = Rig(ros)
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    rig.backend.conditions = frozenset({Condition.SENSOR_FAULT})
    status = rig.wait_device(lambda s: 'sensor fault' in s.message)
    assert level_of(status) is Level.WARN
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    reliability.row('device', 'the device reports SENSOR_FAULT (a board did not answer)',
                    'WARN on driver: skin/device; the segment held (commands applied)', ok=True)
    rig.backend.conditions = frozenset({Condition.REGULATOR_FAULT})
    injected = time.monotonic()
    assert rig.command_until(COMMAND, lambda: rig.setpoint() == 0.0)
    vented = time.monotonic() - injected
    assert rig.command_until(COMMAND, lambda: 'regulator fault' in rig.segment_status().message)
    assert level_of(rig.segment_status()) is Level.ERROR
    reliability.row('device', 'the device reports REGULATOR_FAULT (a regulator did not answer)',
                    'ERROR on driver: skin/seg0; segment vented', vented, 's', 3.0)
    rig.backend.conditions = frozenset()
    cleared = time.monotonic()
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    reliability.row('device', 'REGULATOR_FAULT cleared', 'commands applied again',
                    time.monotonic() - cleared, 's', 3.0)


def test_a_slow_device_is_an_error_on_diagnostics(ros, reliability):
    rig = Rig(ros, rate=50.0)
    rig.wait_device(lambda s: level_of(s) is Level.OK)
    rig.backend.delay = 0.06  # each exchange takes three periods: about a third of the rate
    slowed = time.monotonic()
    status = rig.wait_device(lambda s: 'below half the target' in s.message, timeout=6.0)
    assert level_of(status) is Level.ERROR
    reliability.row('device', 'a device that answers in 60 ms at a 50 Hz cycle (slow device)',
                    'ERROR on driver: skin/device, cycle rate below half the target; held',
                    time.monotonic() - slowed, 's', 6.0)
    rig.backend.delay = 0.0
    fast = time.monotonic()
    rig.wait_device(lambda s: level_of(s) is Level.OK, timeout=6.0)
    reliability.row('device', 'the slow device answers promptly again', 'OK on driver: '
                    'skin/device', time.monotonic() - fast, 's', 6.0)


def test_a_late_cycle_does_not_slow_the_simulated_plant(ros):
    # A busy host runs the cycle late; a real device's physics go on meanwhile, and so must the
    # plant's: one period per late cycle ran it at 75 % of wall time on a loaded machine.
    rig = Rig(ros, rate=50.0)
    rig.wait_device(lambda s: level_of(s) is Level.OK)
    rig.backend.delay = 0.03  # every cycle starts 10 ms after its period is over
    plant, wall = rig.plant.time, time.monotonic()
    ros.spin_for(2.0)  # the window measured
    plant, wall = rig.plant.time - plant, time.monotonic() - wall
    # A period per cycle would give 0.67 of the wall time, less under load; the slack is a cycle
    # or two at either end of the window.
    assert plant >= 0.9 * wall, f'the plant got {plant:.2f} s in {wall:.2f} s of wall time'


def test_claims_are_granted_refused_released_and_lapse(ros):
    rig = Rig(ros)
    first = rig.claim(LEARNER)
    assert first.success and first.owner == LEARNER
    assert rig.claim(LEARNER).success  # the holder may claim again
    refused = rig.claim(CONTROLLER)
    assert not refused.success and f'held by {LEARNER}' in refused.message
    assert not rig.claim(CONTROLLER, claim=False).success
    assert ros.spin_until(lambda: rig.owners and rig.owners[-1] == LEARNER, 2.0)
    assert rig.claim(LEARNER, claim=False).success
    assert ros.spin_until(lambda: rig.owners[-1] == '', 2.0)
    bad = rig.claim('controller')
    assert not bad.success and 'fully qualified node name' in bad.message
    # A holder that never commands (it died) loses the claim after command_timeout.
    assert rig.claim(CONTROLLER).success
    assert ros.spin_until(lambda: rig.owners[-1] == CONTROLLER, 2.0)
    assert ros.spin_until(lambda: rig.owners[-1] == '', 3.0)
    assert rig.driver.gate.segments[0].lapses == 1


def test_estop_revokes_every_claim(ros):
    from std_srvs.srv import Trigger

    rig = Rig(ros)
    assert rig.claim(CONTROLLER).success
    assert rig.command_until(COMMAND, lambda: rig.setpoint() > 0.0)
    estop = ros.helper.create_client(Trigger, ROBOT.estop)
    assert ros.spin_until(estop.service_is_ready, 5.0)
    future = estop.call_async(Trigger.Request())
    assert ros.spin_until(future.done, 5.0)
    assert ros.spin_until(lambda: rig.owners[-1] == '' and rig.setpoint() == 0.0, 2.0)
    refused = rig.claim(CONTROLLER)
    assert not refused.success and 'estop latched' in refused.message
