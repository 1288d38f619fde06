"""The sim backend: the driver talks to a skin_sim plant as it would to the device."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
import math

from skin_driver.backend import (
    Backend,
    Condition,
    DeviceError,
    DeviceLimits,
    Reading,
    SegmentReading,
)
from skin_model.pressures import Pressures
from skin_sim.plant import Plant


class SimBackend:
    """
    Steps the plant by the time each cycle gives it (``period``) times ``time_scale``.

    The driver gives the wall time since the last cycle, or one period when the plant is the
    clock (publish_clock).

    It reports what a device could tell: SENSOR_FAULT for a NaN count, REGULATOR_FAULT for a
    pressure that is not a number; ground truth only in ``true_curvature``. The plant has no
    watchdog and cannot deliver more than its supply pressure, which ``limits()`` says.
    """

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
        if len(setpoints) != self.segment_count:
            raise ValueError(
                f'expected set points for {self.segment_count} segments, got {len(setpoints)}'
            )
        # Time passes for the plant whether or not it answers, as it would for real hardware.
        if self.plant.responsive:
            for segment, pressures in enumerate(setpoints):
                self.plant.set_setpoints(segment, pressures)
        self.plant.step(period * self.time_scale)
        if not self.plant.responsive:
            self._silent += 1
            raise DeviceError('simulated device stopped answering')
        self._cycles += 1
        conditions: set[Condition] = set()
        segments = []
        for i, given in enumerate(setpoints):
            counts = tuple(float(c) for c in self.plant.sensor_counts(i))
            measured = tuple(float(p) for p in self.plant.measured_pressures(i))
            if any(math.isnan(c) for c in counts):
                conditions.add(Condition.SENSOR_FAULT)
            if not all(math.isfinite(p) for p in measured):
                conditions.add(Condition.REGULATOR_FAULT)
            a1, a2, a3, a4 = (float(p) for p in given)
            segments.append(
                SegmentReading(
                    counts=counts,
                    pressures=measured,
                    applied=(a1, a2, a3, a4),  # what set_setpoints gave the plant's regulators
                    true_curvature=self.plant.true_curvature(i),
                )
            )
        return Reading(
            stamp=self.plant.time, segments=tuple(segments), conditions=frozenset(conditions)
        )

    def vent(self) -> None:
        self.plant.vent_all()

    def limits(self) -> DeviceLimits:
        return DeviceLimits(max_pressure=self.plant.config.supply_pressure)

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
        """Return the wrapped backend's limits, lowered to the plant's supply pressure."""
        limits = self.backend.limits()
        supply = self.plant.config.supply_pressure
        return replace(limits, max_pressure=min(limits.max_pressure, supply))

    def counters(self) -> Mapping[str, int]:
        return self.backend.counters()
