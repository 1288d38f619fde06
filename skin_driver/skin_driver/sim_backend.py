"""The sim backend: the driver talks to a skin_sim plant as it would to the device."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from skin_driver.backend import Backend, DeviceError, DeviceLimits, Reading, SegmentReading
from skin_model.pressures import Pressures
from skin_sim.plant import Plant


class SimBackend:
    """Steps the plant by ``period * time_scale`` per cycle: 1.0 keeps it in step with ROS time."""

    name = 'sim'

    def __init__(self, plant: Plant, time_scale: float = 1.0) -> None:
        if not time_scale > 0.0:
            raise ValueError(f'time_scale must be > 0, got {time_scale}')
        self.plant = plant
        self.time_scale = time_scale
        self.segment_count = plant.segment_count
        self._cycles = 0
        self._silent = 0

    def open(self) -> None:
        if not self.plant.responsive:
            raise DeviceError('simulated device is not answering')

    def close(self) -> None:
        pass  # nothing to release: the plant lives as long as the backend

    def cycle(self, setpoints: Sequence[Pressures], period: float) -> Reading:
        # Time passes for the plant whether or not it answers, as it would for real hardware.
        if self.plant.responsive:
            for segment, pressures in enumerate(setpoints):
                self.plant.set_setpoints(segment, pressures)
        self.plant.step(period * self.time_scale)
        if not self.plant.responsive:
            self._silent += 1
            raise DeviceError('simulated device stopped answering')
        self._cycles += 1
        segments = tuple(
            SegmentReading(
                counts=tuple(float(c) for c in self.plant.sensor_counts(i)),
                pressures=tuple(float(p) for p in self.plant.measured_pressures(i)),
                true_curvature=self.plant.true_curvature(i),
            )
            for i in range(self.segment_count)
        )
        return Reading(stamp=self.plant.time, segments=segments)

    def vent(self) -> None:
        self.plant.vent_all()

    def limits(self) -> DeviceLimits:
        return DeviceLimits(self.plant.config.supply_pressure)

    def counters(self) -> Mapping[str, int]:
        return {'cycles': self._cycles, 'silent_cycles': self._silent}


class PlantClock:
    """
    Let simulated time pass on a plant that another backend talks to (i2c on the register model).

    The wrapped backend only reads and writes registers; this steps the plant once per cycle, so
    the register-level model sees pressures and curvatures evolve as on hardware.
    """

    def __init__(self, backend: Backend, plant: Plant, time_scale: float = 1.0) -> None:
        if not time_scale > 0.0:
            raise ValueError(f'time_scale must be > 0, got {time_scale}')
        self.backend = backend
        self.plant = plant
        self.time_scale = time_scale
        self.name = backend.name
        self.segment_count = backend.segment_count

    def open(self) -> None:
        self.backend.open()

    def close(self) -> None:
        self.backend.close()

    def cycle(self, setpoints: Sequence[Pressures], period: float) -> Reading:
        self.plant.step(period * self.time_scale)
        return self.backend.cycle(setpoints, period)

    def vent(self) -> None:
        self.backend.vent()

    def limits(self) -> DeviceLimits:
        return self.backend.limits()

    def counters(self) -> Mapping[str, int]:
        return self.backend.counters()
