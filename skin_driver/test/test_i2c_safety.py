"""Property: no sequence of set points makes the i2c backend write a code above max_pressure's."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from skin_driver.i2c_backend import (
    I2cBackend,
    max_setpoint_code,
    SETPOINT_HIGH,
    setpoint_to_pa,
)
from skin_model.config import ExperimentConfig
from skin_sim.i2c_devices import SimulatedI2cBus
from skin_sim.plant import Plant

EXPERIMENT = ExperimentConfig()
REGULATORS = set(EXPERIMENT.segments[0].skin.i2c.regulators)
# One plant for every example: each example's bus powers its regulators up afresh.
PLANT = Plant.from_experiment(EXPERIMENT)


class RecordingBus(SimulatedI2cBus):
    """The register model, keeping every set point byte written to a regulator."""

    def __init__(self) -> None:
        super().__init__(PLANT, [EXPERIMENT.segments[0].skin.i2c])
        self.setpoint_writes: list[int] = []

    def write_byte_data(self, i2c_addr, register, value, force=None):
        if i2c_addr in REGULATORS and register == SETPOINT_HIGH:
            self.setpoint_writes.append(value)
        super().write_byte_data(i2c_addr, register, value, force)


pressure = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 300e3),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, math.nan, math.inf, -math.inf]),
)


@settings(max_examples=300, deadline=None)
@given(
    max_pressure=st.floats(1.0, 400e3),
    commands=st.lists(st.tuples(pressure, pressure, pressure, pressure), max_size=40),
    edge=st.booleans(),
)
def test_no_command_sequence_writes_above_the_limit_code(max_pressure, commands, edge):
    bus = RecordingBus()
    backend = I2cBackend(EXPERIMENT, lambda: bus, max_pressure)
    backend.open()
    ceiling = max_setpoint_code(max_pressure)
    if edge:
        commands = [
            (max_pressure, 0.0, max_pressure, math.nextafter(max_pressure, 0.0))
        ] + commands
    accepted = 0
    for command in commands:
        valid = all(math.isfinite(p) and 0.0 <= p <= max_pressure for p in command)
        written = len(bus.setpoint_writes)
        try:
            backend.cycle([command], 0.01)
        except ValueError:
            assert not valid
            assert len(bus.setpoint_writes) == written, 'a refused command reached a register'
            continue
        assert valid, f'{command} accepted with max_pressure {max_pressure}'
        accepted += 1
        # What the plant's regulators were told to hold stays inside the limit too.
        assert all(PLANT.regulator(0, a).setpoint <= max_pressure for a in range(4))
    backend.vent()
    assert len(bus.setpoint_writes) == 4 * (accepted + 2)  # open, cycles, vent
    for code in bus.setpoint_writes:
        assert 0 <= code <= ceiling
        assert setpoint_to_pa(code) <= max_pressure
