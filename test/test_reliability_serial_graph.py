"""
Reliability, serial garbage: the driver process on a bridge twin whose line picks up noise.

A short burst (garbage between frames, every fourth answer corrupted) must cost only the frames it
hits: dropped, counted on /diagnostics, resent, no device fault, actuation held. A long one (no
answer for a second) must be the documented device fault: ERROR, vented, reconnection, and
recovery once the line is clean (docs/protocol.md §2 and §6, skin_driver/README.md).
"""

import math
import re
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from std_msgs.msg import Float64MultiArray
from test_reliability_soak import read_mcap

from skin_ros.names import DEVICE_SUBJECT, DIAGNOSTICS, RobotNames, status_name

ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
DEVICE_STATUS = status_name('driver', ROBOT.label(DEVICE_SUBJECT))
SEED = 7
TARGET = 20.0 * 6894.757  # Pa


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


@pytest.mark.graph
def test_garbage_on_the_serial_line_costs_frames_then_is_a_device_fault_and_recovers(
        graph, tmp_path, reliability):
    link = tmp_path / 'noisy_tty'
    device = graph.start_python('noisy_device', '-m', 'skin_testing.devices.noisy',
                                str(link), str(SEED))
    device.wait_for_output('/dev/pts/')
    bag = tmp_path / 'bag'
    recorder = graph.start('skin_bag', 'record', '-o', str(bag), name='record')
    graph.start('skin_driver', 'driver', params={'backend': 'serial', 'port': str(link),
                                                 'reconnect_max': 0.5}, name='driver')
    probe = graph.probe
    applied = probe.collect(Float64MultiArray, SEG.pressure_applied)
    measured = probe.collect(Float64MultiArray, SEG.pressure_measured)
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS)
    command = probe.node.create_publisher(Float64MultiArray, SEG.pressure_command, 10)
    probe.node.create_timer(0.1, lambda: command.publish(
        Float64MultiArray(data=[0.0, 0.0, 0.0, TARGET])))

    def device_statuses(since=0):
        return [s for a in diagnostics[since:] for s in a.status
                if s.name.endswith(ROBOT.label(DEVICE_SUBJECT))]

    def at_target():
        return bool(measured) and abs(measured[-1].data[3] - TARGET) < 1.6 * 6894.757

    assert probe.spin_until(at_target, 20.0), 'the actuator never reached its command'
    assert probe.spin_until(lambda: device_statuses(), 5.0)
    # The recorder has found the driver's topics (it reports what it records once a second).
    assert probe.spin_until(lambda: any(
        s.name.startswith('recorder') and int(values_of(s).get('messages', '0') or 0) > 100
        for a in diagnostics for s in a.status), 10.0), 'the recorder never started recording'
    before = values_of(device_statuses()[-1])

    # --- a short burst: frames lost and resent, nothing else -------------------------------
    mark = len(diagnostics)
    device.send_signal(signal.SIGUSR1)
    device.wait_for_output('BURST_START')
    applied_mark = len(applied)
    probe.spin_until(lambda: 'BURST_END' in device.stdout(), 5.0)
    assert probe.spin_until(lambda: len(device_statuses(mark)) >= 2, 5.0)
    after = values_of(device_statuses()[-1])
    lost = int(after['crc_errors']) + int(after['dropped']) - int(before['crc_errors']) \
        - int(before['dropped'])
    errors = [s.message for s in device_statuses(mark) if s.level == DiagnosticStatus.ERROR]
    # Each lost answer costs a reply_timeout: the cycle rate may fall below half the target
    # while the noise lasts, which is the documented ERROR of a slow device, not a fault.
    faults = [m for m in errors if 'below half the target' not in m]
    held = all(abs(a.data[3] - TARGET) < 1.0 for a in applied[applied_mark:])
    assert lost > 0, (before, after)
    rate = f'; the cycle rate fell below half the target ({errors[0]})' if errors else ''
    reliability.row('device', '1 s of seeded random garbage between frames on the serial line, '
                    'every fourth answer corrupted (twin)',
                    f'{lost} frames dropped and counted on /diagnostics, resent; no device fault; '
                    f'actuation held{rate}', float(int(after['faults']) - int(before['faults'])),
                    'device faults', 0.0, ok=not faults and held and at_target(), seed=SEED)
    assert probe.spin_until(lambda: device_statuses()[-1].level == DiagnosticStatus.OK, 5.0)

    # --- a long burst: the line has gone bad ---------------------------------------------------
    mark = len(diagnostics)
    vents = device.stdout().count('VENT_ALL')
    device.send_signal(signal.SIGUSR2)
    assert probe.spin_until(lambda: device.stdout().count('BURST_START') == 2, 5.0)
    started = time.monotonic()
    assert probe.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR
                                        for s in device_statuses(mark)), 5.0)
    reported = time.monotonic() - started
    vented = probe.spin_until(lambda: device.stdout().count('VENT_ALL') > vents, 5.0)
    reliability.row('device', '1 s of garbage and no answer on the serial line (twin)',
                    'ERROR on driver: skin/device (device lost), VENT_ALL sent, reconnecting',
                    reported, 's', 3.0, ok=reported <= 3.0 and vented, seed=SEED)
    assert probe.spin_until(lambda: device.stdout().count('BURST_END') == 2, 5.0)
    clean = time.monotonic()
    assert probe.spin_until(lambda: values_of(device_statuses()[-1])['connected'] == 'true'
                            and at_target(), 10.0)
    reliability.row('device', 'the serial line clean again', 'reconnected; the actuator back at '
                    'its command', time.monotonic() - clean, 's', 3.0)
    assert probe.spin_until(lambda: device_statuses()[-1].level == DiagnosticStatus.OK, 5.0)
    # The recorder takes /diagnostics beside the probe and may lag it under load: one more
    # report after the OK (the driver's next, a second later) gives it the OK's time to arrive.
    since = len(diagnostics)
    assert probe.spin_until(lambda: bool(device_statuses(since)), 5.0)

    # --- the fault is in the bag -----------------------------------------------------------------
    assert recorder.stop() == 0, recorder.stderr()[-2000:]
    recorded = [status for status in bag_statuses(bag) if status.name == DEVICE_STATUS]
    # Decoded from the bag, a level is an int (rclpy's messages hold it as bytes).
    faults = [s for s in recorded if s.level == 2 and 'device fault' in s.message]
    reliability.row('device', 'the serial device fault above, as recorded by skin_bag record',
                    f'in the bag: {len(faults)} ERROR reports of driver: skin/device, e.g. '
                    f'{re.sub(r"/[^ :]+", "<port>", faults[0].message)[:90]!r}' if faults
                    else 'not in the bag',
                    float(len(faults)), 'ERROR reports', math.nan, ok=bool(faults)
                    and any(s.level == 0 for s in recorded[-3:]))


def bag_statuses(bag):
    """Every DiagnosticStatus on /diagnostics in the bag, in order."""
    for _, _, _, _, array in read_mcap(bag, [DIAGNOSTICS]):
        yield from array.status
