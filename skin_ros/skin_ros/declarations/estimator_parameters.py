"""The estimator node's parameters: its filter, offset, staleness and geometry measurement."""

from __future__ import annotations

from dataclasses import dataclass

from skin_model.estimation import (
    DEFAULT_GEOMETRY_DURATION,
    DEFAULT_MIN_GEOMETRY_SAMPLES,
    DEFAULT_REST_PRESSURE,
    DEFAULT_STALE_TIMEOUT,
    OFFSET_MODES,
)
from skin_model.filters import DEFAULT_ALPHA, ExponentialFilter
from skin_model.kinematics import STRETCH_THRESHOLD
from skin_ros.declarations.experiment_parameters import SegmentParameters
from skin_ros.parameter_spec import parameter

#: Longest geometry window a learn_geometry request may ask for (s).
MAX_GEOMETRY_DURATION = 60.0


@dataclass(frozen=True)
class EstimatorParameters(SegmentParameters):
    alpha: float = parameter(
        DEFAULT_ALPHA, 'exponential filter decay rate in (0, 1], s_f = alpha s_r + (1 - alpha) '
        's_f,prev (2019 §III-B)', unit='unitless', low=0.0, high=1.0)
    offset_mode: str = parameter(
        'per_axis', 'where the curvature offset e goes: per_axis (each axis measured by one '
        'stretched sensor) or magnitude (2018 Eq 5 on |kappa|)', choices=OFFSET_MODES)
    stretch_threshold: float = parameter(
        STRETCH_THRESHOLD, 'strain over its rest length a vertical sensor must exceed to count '
        'as stretched', unit='unitless', low=0.0, high=0.1)
    stale_timeout: float = parameter(
        DEFAULT_STALE_TIMEOUT, 'no sensors/raw for this long and the readings are stale',
        unit='s', low=0.01, high=10.0)
    geometry_duration: float = parameter(
        DEFAULT_GEOMETRY_DURATION, 'averaging window of a geometry measurement when '
        'learn_geometry asks for 0 and at start-up', unit='s', low=0.05,
        high=MAX_GEOMETRY_DURATION)
    min_geometry_samples: int = parameter(
        DEFAULT_MIN_GEOMETRY_SAMPLES, 'fewest samples with all six sensors sane a geometry '
        'measurement averages', unit='samples', low=1, high=100000)
    rest_pressure: float = parameter(
        DEFAULT_REST_PRESSURE, 'highest measured gauge pressure that still counts as '
        'unactuated while measuring the geometry', unit='Pa', low=0.0, high=100e3)

    def __post_init__(self) -> None:
        ExponentialFilter(self.alpha)  # the filter's own check: 0 would never take a sample
