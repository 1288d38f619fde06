"""Driver graph tests: the driver as a process on a private domain, one per backend."""

import math
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
import pytest
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from skin_driver.i2c_backend import SETPOINT_UNIT
from skin_ros.arrays import nanoseconds_of
from skin_ros.names import DEVICE_SUBJECT, DIAGNOSTICS, RobotNames

PSI = 6894.757
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
COMMANDER = """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import Float64MultiArray
from skin_ros.names import SegmentNames
rclpy.init()
node = rclpy.create_node('commander')
pub = node.create_publisher(Float64MultiArray, SegmentNames('skin', 'seg0').pressure_command, 10)
values = [float(v) for v in sys.argv[1:]]
node.create_timer(0.1, lambda: pub.publish(Float64MultiArray(data=values)))
print('commanding', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass  # the graph's close: a test that failed before the kill leaves it running
"""


def _values(msg: Float64MultiArray) -> list[float]:
    return list(msg.data)


class Streams:
    """The driver's outputs for seg0, collected by the probe."""

    def __init__(self, probe, truth=False):
        self.probe = probe
        #: sensors/raw (messages) and pressure/applied (values) with the driver's stamp of each:
        #: what the driver sent after an event is told by its stamps, not by when the probe got it.
        self.raw = probe.collect_stamped(Float64MultiArray, SEG.sensors_raw)
        self.measured = probe.collect(Float64MultiArray, SEG.pressure_measured)
        self.applied = probe.collect_stamped(Float64MultiArray, SEG.pressure_applied, 10,
                                             _values)
        self.truth = probe.collect(Vector3Stamped, SEG.ground_truth_curvature) if truth else []
        self.diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)
        self.command_pub = probe.node.create_publisher(
            Float64MultiArray, SEG.pressure_command, 10)

    def raw_after(self, wall: float) -> int:
        """How many readings the driver sent after ``wall`` (s)."""
        return sum(t > wall for t, _ in self.raw)

    def device_report(self):
        """The newest device status and the driver's stamp of its array (wall s)."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith(ROBOT.label(DEVICE_SUBJECT)):
                    return status, nanoseconds_of(array.header.stamp) * 1e-9
        return None, math.nan

    def command_for(self, values, duration):
        """Publish ``values`` at 10 Hz for ``duration`` s, as a controller would."""
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.command_pub.publish(Float64MultiArray(data=list(values)))
            self.probe.spin_for(0.1)

    def command_until(self, values, condition, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.command_pub.publish(Float64MultiArray(data=list(values)))
            if self.probe.spin_until(condition, 0.1):
                return True
        return False

    def device_status(self):
        return self.device_report()[0]


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def start_driver(graph, **params):
    params.setdefault('seed', 3)
    driver = graph.start('skin_driver', 'driver', params=params, name='driver')
    return driver


def assert_readings_and_actuation(streams, tolerance, resolution=0.0):
    """
    Commands reach the plant and readings come back with the right values and units.

    ``pressure/applied`` is what the device took: the command, to within the set-point
    ``resolution`` (Pa) of the backend.
    """
    assert streams.probe.spin_until(lambda: len(streams.raw) > 5, 20.0), 'no sensors/raw'
    raw = streams.raw[-1][1]
    assert raw.layout.dim[0].label == 'sensor' and raw.layout.dim[0].size == 6
    assert len(raw.data) == 6
    # Instruction cycles of the paper's sensors at their installed lengths: about 2e4.
    assert all(15000.0 < c < 40000.0 for c in raw.data), raw.data
    rest_v2 = raw.data[1]
    target = 20.0 * PSI
    reached = streams.command_until(
        [0.0, 0.0, 0.0, target],
        lambda: bool(streams.measured) and abs(streams.measured[-1].data[3] - target) < tolerance,
        timeout=10.0)
    assert reached, f'measured pressure never reached {target:.0f} Pa: {streams.measured[-1:]}'
    measured = streams.measured[-1]
    assert measured.layout.dim[0].label == 'actuator' and len(measured.data) == 4
    assert all(abs(p) < tolerance for p in measured.data[:3])
    streams.command_for([0.0, 0.0, 0.0, target], 0.8)
    applied = streams.applied[-1][1]
    assert applied[:3] == [0.0, 0.0, 0.0] and abs(applied[3] - target) <= resolution, applied
    # Actuator 4 bends to +kappa_x (2019 Eq 7b), which stretches sensor 2 (2019 Eq 1a).
    assert streams.raw[-1][1].data[1] > rest_v2 + 50.0, (rest_v2, streams.raw[-1][1].data)
    return rest_v2


@pytest.mark.graph
def test_sim_backend_serves_sensors_actuators_truth_and_safety(graph):
    start_driver(graph, backend='sim')
    streams = Streams(graph.probe, truth=True)
    assert_readings_and_actuation(streams, tolerance=1.6 * PSI)
    assert streams.truth and streams.truth[-1].vector.x > 1.0, 'ground truth did not bend'
    assert abs(streams.truth[-1].vector.y) < 0.2

    # Malformed commands are refused whole and counted; the last valid command stays.
    held = [0.0, 0.0, 0.0, 20.0 * PSI]
    for bad in ([1.0, 2.0], [math.nan, 0.0, 0.0, 0.0], [0.0, math.inf, 0.0, 0.0],
                [0.0, 0.0, -5.0, 0.0], [0.0, 0.0, 0.0, 1e6]):
        streams.command_pub.publish(Float64MultiArray(data=bad))
        streams.command_for(held, 0.1)
    streams.command_for(held, 0.3)
    assert streams.applied[-1][1] == held
    assert all(0.0 <= p <= 25.0 * PSI for _, values in streams.applied for p in values)
    assert graph.probe.spin_until(
        lambda: any(values_of(s).get('rejected_commands') == '5'
                    for a in streams.diagnostics[-1:] for s in a.status), 3.0)

    # Estop vents at once and latches while commands keep coming; reset needs a fresh command.
    estop = graph.probe.wait_for_service(Trigger, ROBOT.estop)
    assert graph.probe.call(estop, Trigger.Request(), idempotent=True).success
    streams.command_for(held, 0.5)
    assert streams.applied[-1][1] == [0.0] * 4
    assert streams.measured[-1].data[3] < 2.0 * PSI, 'estop did not vent'
    assert graph.probe.spin_until(
        lambda: streams.device_status().level == DiagnosticStatus.WARN, 2.5)
    reset = graph.probe.wait_for_service(Trigger, ROBOT.reset)
    assert graph.probe.call(reset, Trigger.Request()).success
    streams.command_for(held, 0.3)
    assert streams.applied[-1][1] == held


@pytest.mark.graph
def test_watchdog_vents_when_the_commanding_process_dies(graph):
    start_driver(graph, backend='sim', rate=100.0)
    streams = Streams(graph.probe)
    target = 18.0 * PSI
    commander = graph.start_python('commander', '-c', COMMANDER, '0', str(target), '0', '0')
    commander.wait_for_output('commanding')
    assert graph.probe.spin_until(
        lambda: bool(streams.applied) and streams.applied[-1][1][1] == target, 15.0)
    # The measured stream matches the probe on its own: applied can be there before it.
    assert graph.probe.spin_until(
        lambda: bool(streams.measured)
        and abs(streams.measured[-1].data[1] - target) < 1.6 * PSI, 5.0)
    killed_at = time.time()
    commander.kill()
    assert graph.probe.spin_until(lambda: streams.applied[-1][1][1] == 0.0, 2.0)
    # By the driver's stamp of its first vented pressure, not when the probe took it.
    vented_after = next(t for t, values in streams.applied
                        if t > killed_at and values[1] == 0.0) - killed_at
    # command_timeout 0.5 s plus one 10 ms period, plus a stated margin of 0.1 s for the
    # scheduling of three processes on a loaded 2-core machine.
    assert vented_after <= 0.5 + 0.01 + 0.1, f'vented {vented_after:.3f} s after the kill'
    assert graph.probe.spin_until(lambda: streams.measured[-1].data[1] < 0.5 * PSI, 2.0)
    assert graph.probe.spin_until(
        lambda: any(values_of(s).get('watchdog_timeouts') == '1'
                    for a in streams.diagnostics[-1:] for s in a.status), 3.0)


@pytest.mark.graph
def test_i2c_backend_through_the_register_model(graph):
    start_driver(graph, backend='i2c', i2c_bus='sim')
    streams = Streams(graph.probe)
    # One 8-bit set point unit is 0.147 psi and the regulator holds within its 1.47 psi band.
    assert_readings_and_actuation(streams, tolerance=1.8 * PSI, resolution=SETPOINT_UNIT / 2)
    status = streams.device_status()
    assert status is not None and status.hardware_id == 'i2c'
    assert int(values_of(status)['transfers']) > 0


def test_bad_configuration_is_refused_naming_the_field(graph, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('robot: skin\nsegments:\n  - name: seg0\n    skin: paper_2019\n'
                    '    material: smooth_sil_935\n    radius: -0.01\n')
    driver = start_driver(graph, backend='sim', config=str(path))
    assert driver.popen.wait(20) == 2
    stderr = driver.stderr()
    assert 'bad.yaml: segments[0].radius' in stderr and ' m' in stderr
    assert 'Traceback' not in stderr
    graph.processes.remove(driver)  # exited with its error code on purpose


def start_device(graph, link, name):
    device = graph.start('skin_driver', 'device', '--link', str(link), '--seed', '5', name=name)
    device.wait_for_output('/dev/pts/')
    return device


@pytest.mark.graph
def test_serial_backend_through_the_device_twin_survives_unplugging(graph, tmp_path,
                                                                   reliability):
    link = tmp_path / 'skin_tty'
    first = start_device(graph, link, 'device_a')
    start_driver(graph, backend='serial', port=str(link), reconnect_max=0.5)
    streams = Streams(graph.probe)
    # The serial line carries whole Pa, rounded down.
    assert_readings_and_actuation(streams, tolerance=1.6 * PSI, resolution=1.0)
    status = streams.device_status()
    assert status is not None and status.hardware_id == 'serial'
    assert int(values_of(status)['frames_ok']) > 0

    # Unplug: the device vanishes. Diagnostics go to ERROR and the driver stays alive.
    first.stop()
    unplugged = time.time()
    assert graph.probe.spin_until(
        lambda: (s := streams.device_status()) is not None and s.level == DiagnosticStatus.ERROR,
        5.0), 'diagnostics never reported the lost device'
    _, reported = streams.device_report()  # the driver's stamp of the ERROR
    reported_after = reported - unplugged
    driver = next(p for p in graph.processes if p.name == 'driver')
    assert driver.alive()
    graph.probe.spin_for(0.5)
    # Judged by the driver's stamps: a probe behind a loaded machine takes readings sent before
    # the loss after the ERROR (measured: one, beside a starved probe).
    assert streams.raw_after(reported) == 0, 'readings kept coming from an unplugged device'
    assert streams.raw_after(unplugged) < 10
    stalled = len(streams.raw)
    reliability.row('device', 'the serial device twin unplugged (the device stops answering)',
                    'ERROR on driver: skin/device; driver alive; no readings from it',
                    reported_after, 's', 5.0)

    # Replug at the same path: readings resume within 2 s.
    start_device(graph, link, 'device_b')
    replugged_at = time.monotonic()
    assert graph.probe.spin_until(lambda: len(streams.raw) > stalled + 5, 5.0)
    resumed_after = time.monotonic() - replugged_at
    assert resumed_after <= 2.0, f'readings resumed {resumed_after:.2f} s after the replug'
    assert graph.probe.spin_until(
        lambda: streams.device_status().level == DiagnosticStatus.OK, 3.0)
    reliability.row('device', 'the serial device twin plugged in again at the same path',
                    'readings resume, then OK', resumed_after, 's', 2.0)


@pytest.mark.graph
@pytest.mark.parametrize('signals', [(signal.SIGINT, signal.SIGINT),
                                     (signal.SIGTERM, signal.SIGINT)], ids=['int-int', 'term-int'])
def test_a_second_signal_during_shutdown_still_vents(graph, tmp_path, signals):
    link = tmp_path / 'slow_tty'
    device = graph.start_python('slow_device', '-m', 'skin_testing.devices.slow', str(link),
                                '0.25')
    device.wait_for_output('/dev/pts/')
    # Every answer comes 0.25 s late: each cycle waits out reply_timeout and a repeat, so
    # shutdown finds the device loop in the middle of an exchange.
    driver = start_driver(graph, backend='serial', port=str(link), reply_timeout=0.2)
    streams = Streams(graph.probe)
    assert streams.probe.spin_until(lambda: len(streams.raw) > 2, 20.0), 'no readings'
    first, second = signals
    driver.send_signal(first)
    graph.probe.spin_until(lambda: not driver.alive(), 0.05)  # the second comes while closing
    driver.send_signal(second)
    assert driver.stop(timeout=10.0) == 0
    assert 'Traceback' not in driver.stderr()
    device.wait_for_output('VENT_ALL', timeout=5.0)


@pytest.mark.graph
def test_a_bridge_with_a_lower_limit_lowers_max_pressure(graph, tmp_path):
    link = tmp_path / 'strict_tty'
    device = graph.start('skin_driver', 'device', '--link', str(link), '--max-pressure', '100000',
                         name='device_strict')
    device.wait_for_output('/dev/pts/')
    start_driver(graph, backend='serial', port=str(link))
    streams = Streams(graph.probe)
    assert graph.probe.spin_until(
        lambda: (s := streams.device_status()) is not None
        and values_of(s).get('max_pressure_pa') == '100000', 15.0), 'PONG limit not adopted'
    # Above the bridge's limit: refused by the driver, never sent for the bridge to clamp.
    streams.command_for([0.0, 0.0, 0.0, 120e3], 0.5)
    assert all(values[3] == 0.0 for _, values in streams.applied)
    assert streams.command_until([0.0, 0.0, 0.0, 90e3],
                                 lambda: streams.applied and streams.applied[-1][1][3] == 90e3,
                                 5.0)
    assert graph.probe.spin_until(
        lambda: any(values_of(s).get('rejected_commands', '0') != '0'
                    for a in streams.diagnostics[-1:] for s in a.status), 3.0)
