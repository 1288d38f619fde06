"""The driver node's parameters (docs/design.md §3): its backend, rate, limits and device."""

from __future__ import annotations

from dataclasses import dataclass

from skin_ros.declarations.experiment_parameters import ExperimentParameters
from skin_ros.parameter_spec import parameter

BACKENDS = ('sim', 'serial', 'i2c')


@dataclass(frozen=True)
class DriverParameters(ExperimentParameters):
    backend: str = parameter('sim', 'device backend', choices=BACKENDS, read_only=True)
    rate: float = parameter(100.0, 'device cycle and sensors/raw publish rate', unit='Hz',
                            low=1.0, high=1000.0)
    max_pressure: float = parameter(
        0.0, "highest gauge pressure ever sent; 0 = the experiment file's (default 25 psi = "
        '172369 Pa); may only be lowered below it', unit='Pa', low=0.0, high=700e3)
    command_timeout: float = parameter(
        0.0, 'vent a segment whose pressure/command stops for this long; 0 = the experiment '
        "file's (default 0.5 s)", unit='s', low=0.0, high=10.0)
    seed: int = parameter(-1, "random seed of the simulated plant (sim backend, i2c_bus sim); "
                          "-1 = the experiment's sim.seed (default 0)",
                          low=-1, high=2**31 - 1, read_only=True)
    time_scale: float = parameter(
        1.0, 'simulated seconds per second of wall time (sim; with publish_clock, per period '
        'of the cycle): 1 = in step with wall time',
        low=0.01, high=100.0, read_only=True)
    publish_clock: bool = parameter(
        False, "sim backend: publish the plant's time on /clock, for nodes on use_sim_time",
        read_only=True)
    port: str = parameter('/dev/ttyACM0', 'serial port of the Arduino bridge (serial backend)',
                          read_only=True)
    baudrate: int = parameter(115200, 'serial baud rate (serial backend)', unit='bit/s',
                              low=9600, high=4000000, read_only=True)
    reply_timeout: float = parameter(
        0.1, 'serial backend: longest wait for the answer to one request', unit='s',
        low=0.001, high=5.0, read_only=True)
    max_missed: int = parameter(
        3, 'serial backend: consecutive unanswered requests after which the device is lost',
        low=1, high=100, read_only=True)
    i2c_bus: str = parameter('/dev/i2c-1', 'I2C bus device (i2c backend), or "sim" for the '
                             'register-level model', read_only=True)
    reconnect_max: float = parameter(2.0, 'longest wait between reconnection attempts (the '
                                     'back-off doubles up to it)', unit='s', low=0.05, high=60.0)

    @property
    def plant_seed(self) -> int | None:
        """Return the simulated plant's seed: the parameter's, or None for the experiment's."""
        return None if self.seed < 0 else self.seed

    def __post_init__(self) -> None:
        if self.publish_clock and self.backend != 'sim':
            raise ValueError(
                f'publish_clock: only the sim backend has a clock of its own, not {self.backend}')
