"""The bridge firmware's cycle in simulated CPU cycles, in simavr against the serial backend.

Protocol §6: one segment fits a 100 Hz cycle at 115200 bit/s, four need 1,000,000 bit/s. The
figure is the harness's count of simulated cycles from a request's delimiter entering the
chip's UART to its answer's delimiter leaving it: the request's line time, the bus poll of every
board and regulator, the float conversions and the answer's line time. The budget is one period
at 16 MHz (160,000 cycles at 100 Hz). The host cycles as the driver does, at 100 Hz.

simavr 1.6 clocks a TWI byte in a fixed 9 us whatever the bit rate; on the chip at 400 kHz a byte
takes 22.5 us. The detail gives the bus bytes per cycle and the cycle those would take at 400 kHz
(measured cycles plus 13.5 us a byte): an estimate, not a measurement.
"""

from pathlib import Path
import re
import sys
import tempfile
import time

from figures import exit_status, report
import yaml

from skin_driver.serial_backend import SerialBackend
from skin_model import defaults
from skin_model.config import skin_to_dict
from skin_testing.firmware import DeviceProcess, firmware_missing

F_CPU = 16e6
RATE = 100.0  # Hz
BUDGET = F_CPU / RATE  # simulated cycles per period
WINDOW = 5.0  # s of cycling
HARDWARE_EXTRA = 22.5e-6 - 9e-6  # s a bus byte takes longer at 400 kHz than in simavr
#: Addresses of segment k's boards and regulators: distinct across a stack of up to four.
BASES = ((0x10, 0x20), (0x30, 0x40), (0x50, 0x60), (0x18, 0x28))


def stack(directory: Path, count: int) -> Path:
    """An experiment of ``count`` default segments, each skin on addresses of its own."""
    segments = []
    for index in range(count):
        skin = skin_to_dict(defaults.SKINS['paper_2019']())
        sensors, regulators = BASES[index]
        skin['i2c'] = {'sensors': [sensors + i for i in range(6)],
                       'regulators': [regulators + i for i in range(4)]}
        skin['name'] = f'paper_2019_{index}'
        path = directory / f'skin_{index}.yaml'
        path.write_text(yaml.safe_dump(skin))
        segments.append({'name': f'seg{index}', 'skin': str(path),
                         'material': 'dragon_skin_10_slow', 'radius': 0.0175, 'length': 0.100})
    experiment = directory / f'stack_{count}.yaml'
    experiment.write_text(yaml.safe_dump({'robot': 'skin', 'segments': segments}))
    return experiment


def measure(directory: Path, mcu: str, segments: int, baud: int) -> dict[str, float]:
    config = stack(directory, segments)
    device = DeviceProcess('firmware', directory, directory / f'bridge_{mcu}_{segments}',
                           '--config', str(config), '--mcu', mcu, '--baud', str(baud))
    try:
        host = SerialBackend(str(device.link), segments, baudrate=baud)
        host.open()
        setpoints = [(50000.0, 0.0, 0.0, 0.0)] * segments
        cycles, late = 0, 0
        start = time.monotonic()
        due = start
        while time.monotonic() - start < WINDOW:
            host.cycle(setpoints, 1.0 / RATE)
            cycles += 1
            due += 1.0 / RATE
            now = time.monotonic()
            if now > due:
                late += 1
                due = now
            else:
                time.sleep(due - now)  # the driver's own period, not a stand-in for an event
        host.close()
        assert device.stop() == 0
    finally:
        device.close()
    line = device.wait_for_log('busy cycles', 1.0)
    found = re.search(r'(\d+) requests, busy cycles mean (\d+) max (\d+); \d+ bus events, '
                      r'(\d+) bus bytes', line)
    if found is None:
        raise RuntimeError(f'no cycle figures in {line!r}')
    requests, mean, peak, bus_bytes = (float(x) for x in found.groups())
    return {'mean': mean, 'max': peak, 'requests': requests, 'rate': cycles / WINDOW,
            'late': late, 'bytes': bus_bytes / requests}


def main() -> int:
    reason = firmware_missing()
    if reason:
        print(f'firmware benchmark skipped: {reason}')
        return 1
    with tempfile.TemporaryDirectory() as scratch:
        for mcu, segments, baud in (('atmega328p', 1, 115200), ('atmega2560', 4, 1000000)):
            figures = measure(Path(scratch), mcu, segments, baud)
            label = f'firmware.{mcu}.{segments}seg.{baud}'
            at_400k = figures['mean'] + figures['bytes'] * HARDWARE_EXTRA * F_CPU
            report(f'{label}.cycles_per_cycle.max', figures['max'], 'simulated cycles', BUDGET,
                   detail=(f'mean {figures["mean"]:.0f} ({figures["mean"] / F_CPU * 1e3:.2f} ms) '
                           f'over {figures["requests"]:.0f} requests; {figures["bytes"]:.0f} bus '
                           f'bytes a cycle, about {at_400k / F_CPU * 1e3:.1f} ms at 400 kHz; '
                           f'host cycled at {figures["rate"]:.1f} Hz, {figures["late"]} late'))
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
