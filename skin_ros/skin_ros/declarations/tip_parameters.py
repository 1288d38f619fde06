"""The tip node's parameters."""

from __future__ import annotations

from dataclasses import dataclass

from skin_ros.declarations.experiment_parameters import ExperimentParameters
from skin_ros.parameter_spec import parameter


@dataclass(frozen=True)
class TipParameters(ExperimentParameters):
    rate: float = parameter(10.0, 'publish rate of the references, the tip position and its '
                            'distance to the target', unit='Hz', low=1.0, high=200.0)
    stale_after: float = parameter(
        0.3, "a segment's curvature older than this (ROS time) is not where its tip is: no tip "
        'position or distance is published until it is fresh again', unit='s', low=0.02,
        high=5.0)
