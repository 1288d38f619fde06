"""A segment's model as nodes pass it on: geometry, offset and K_b (docs/design.md §4)."""

# The values of skin_interfaces' SegmentGeometry and SegmentModel without the message types:
# the estimator, learner, controller, reference and tip nodes, the viz node and the bag tools
# convert those messages to these (skin_ros.messages) and work on these.

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import enum
import math

from skin_model.actuator import ForceSurface
from skin_model.control import ControlModel
from skin_model.geometry import RestGeometry


class StiffnessSource(enum.IntEnum):
    """Where a bending stiffness comes from: SegmentModel's ``stiffness_source`` constants."""

    CONFIGURED = 0  # the experiment file
    LEARNED = 1  # the learn_stiffness action
    ADAPTED = 2  # a controller's online estimate (adapt: true)


@dataclass(frozen=True)
class Geometry:
    """A segment's geometry as the estimator learned it (SegmentGeometry's fields)."""

    radius: float  # m
    length: float  # m
    rest_lengths: tuple[float, ...]  # m, vertical sensors 1..4 (2019 numbering)
    curvature_offset: float  # 1/m

    @classmethod
    def of(cls, rest: RestGeometry, curvature_offset: float) -> Geometry:
        """Return a measured rest geometry with the curvature offset the estimator uses."""
        return cls(rest.radius, rest.length, tuple(float(x) for x in rest.rest_lengths),
                   curvature_offset)

    def problem(self) -> str:
        """Say what makes this geometry unusable, naming the field and unit ('' = nothing)."""
        for name, value in (('radius', self.radius), ('length', self.length)):
            if not (math.isfinite(value) and value > 0.0):
                return f'{name} must be a finite number > 0 m, got {value}'
        if not math.isfinite(self.curvature_offset):
            return f'curvature_offset must be finite (1/m), got {self.curvature_offset}'
        if not all(math.isfinite(v) for v in self.rest_lengths):
            return f'rest_lengths must be finite (m), got {list(self.rest_lengths)[:8]}'
        return ''


@dataclass(frozen=True)
class Stiffness:
    """A segment's bending stiffness K_b and where it comes from (SegmentModel's fields)."""

    value: float  # N m^2
    std: float = 0.0  # N m^2, sample standard deviation (0 when configured)
    samples: int = 0  # samples averaged into value (0 when configured)
    #: A StiffnessSource; an int, so that a message's unknown source passes through as it came.
    source: int = StiffnessSource.CONFIGURED


@dataclass(frozen=True)
class Model:
    """A segment's control model: its geometry and bending stiffness (2019 Eqs 2, 5-7)."""

    geometry: Geometry
    stiffness: Stiffness

    def control_model(self, surfaces: Sequence[ForceSurface],
                      bending_stiffness: float | None = None) -> ControlModel:
        """
        Return what feedforward needs of the segment, with its actuators' force ``surfaces``.

        ``bending_stiffness`` (N m^2) replaces the model's K_b (a controller's fixed one).
        ValueError, naming the field, where the geometry or K_b is not positive.
        """
        return ControlModel(
            self.geometry.radius, self.geometry.length,
            self.stiffness.value if bending_stiffness is None else bending_stiffness,
            tuple(surfaces))
