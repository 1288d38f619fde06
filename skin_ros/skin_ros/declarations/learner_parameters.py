"""The learner node's parameters: when a learning step has settled, vented, gone stale."""

from __future__ import annotations

from dataclasses import dataclass

from skin_model.learning import (
    DEFAULT_SETTLE_TIMEOUT,
    DEFAULT_STALE_TIMEOUT,
    DEFAULT_VENT_PRESSURE,
    MAX_SETTLE_TIMEOUT,
    SequenceSettings,
    SettleCriteria,
)
from skin_ros.declarations.experiment_parameters import SegmentParameters
from skin_ros.parameter_spec import parameter

_SETTLE = SettleCriteria()


@dataclass(frozen=True)
class LearnerParameters(SegmentParameters):
    settle_timeout: float = parameter(
        DEFAULT_SETTLE_TIMEOUT, 'longest wait for one step to settle when the goal asks for 0',
        unit='s', low=0.1, high=MAX_SETTLE_TIMEOUT,
    )
    settle_window: float = parameter(
        _SETTLE.window, 'window of the fit that judges whether a step has converged',
        unit='s', low=0.05, high=5.0,
    )
    creep_time: float = parameter(
        _SETTLE.creep_time, "time constant of the first-order creep by which a held bend's "
        "final value is extrapolated from the window's fit, kappa_final = kappa + creep_time "
        'd kappa/dt', unit='s', low=0.01, high=60.0,
    )
    settle_tolerance: float = parameter(
        _SETTLE.tolerance, 'settled: the bend within this fraction of its extrapolated final '
        'value', unit='unitless', low=0.001, high=0.5,
    )
    settle_floor: float = parameter(
        _SETTLE.floor, 'settled: the bend within this of its extrapolated final value whatever '
        'the bend (a segment at rest)', unit='1/m', low=0.001, high=1.0,
    )
    settle_band: float = parameter(
        _SETTLE.band, "settled: every curvature sample within this of the window's fitted line",
        unit='1/m', low=0.005, high=5.0,
    )
    pressure_tolerance: float = parameter(
        _SETTLE.pressure_tolerance,
        'settled: every measured pressure within this of its command (default 2 psi: the '
        'regulator holds within its 1.47 psi half band)',
        unit='Pa', low=100.0, high=50e3,
    )
    pressure_rate: float = parameter(
        _SETTLE.pressure_rate, 'settled: every measured pressure changing slower than this',
        unit='Pa/s', low=10.0, high=200e3,
    )
    vent_pressure: float = parameter(
        DEFAULT_VENT_PRESSURE, 'vented: every measured pressure below this',
        unit='Pa', low=50.0, high=20e3,
    )
    rest_timeout: float = parameter(
        DEFAULT_SETTLE_TIMEOUT,
        'longest wait for the segment to vent and come to rest between actuators',
        unit='s', low=0.1, high=MAX_SETTLE_TIMEOUT,
    )
    stale_timeout: float = parameter(
        DEFAULT_STALE_TIMEOUT,
        'no pressure/measured (or curvature) for this long and readings are stale: a goal is '
        'refused, a running goal aborts and vents',
        unit='s', low=0.05, high=10.0,
    )
    check_rate: float = parameter(
        10.0, 'rate at which a running goal checks its settle timeout and stale readings',
        unit='Hz', low=4.0, high=100.0,
    )

    @property
    def settings(self) -> SequenceSettings:
        criteria = SettleCriteria(
            window=self.settle_window,
            creep_time=self.creep_time,
            tolerance=self.settle_tolerance,
            floor=self.settle_floor,
            band=self.settle_band,
            pressure_tolerance=self.pressure_tolerance,
            pressure_rate=self.pressure_rate,
        )
        return SequenceSettings(criteria, self.vent_pressure, self.rest_timeout,
                                self.stale_timeout)
