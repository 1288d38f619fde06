"""Each step's K_b sample (2019 Eqs 2, 3, 6) and the learned result of a sequence's samples."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import math

from skin_model.actuator import ForceSurface
from skin_model.kinematics import line_lengths, SENSOR_DIRECTIONS
from skin_model.learning.plan import Step
from skin_model.learning.settle import Settled
from skin_model.skin import MaterialSpec
from skin_model.stiffness import (
    bending_stiffness,
    elastic_modulus,
    MIN_CURVATURE,
    sample_statistics,
    SampleStatistics,
)
from skin_model.validation import positive

#: The curvature of a single-actuator bend must point within 45 degrees of the direction that
#: actuator bends the segment (2019 Eq 7); otherwise actuator or sensor numbering is wrong.
MIN_ALIGNMENT = math.cos(math.radians(45.0))


@dataclass(frozen=True)
class StepSample:
    """One step of the sequence and what it measured; ``accepted`` False means excluded."""

    step: Step
    kappa_x: float  # 1/m, settled (offset-corrected) estimate
    kappa_y: float  # 1/m
    pressure: float  # Pa, measured on the driven actuator
    actuator_length: float  # m, 2019 Eq 6 at the measured curvature
    force: float  # N, 2019 Eq 3 at (pressure, actuator_length)
    stiffness: float  # N m^2; NaN when excluded
    accepted: bool
    note: str  # why excluded; '' when accepted

    @property
    def curvature(self) -> float:
        """Kappa = sqrt(kappa_x^2 + kappa_y^2), 2019 Eq 2."""
        return math.hypot(self.kappa_x, self.kappa_y)


def bend_direction(actuator: int) -> tuple[float, float]:
    """
    Return the unit (kappa_x, kappa_y) a contracting actuator ``actuator`` bends the segment to.

    Contraction shortens the line at the actuator, whose strain is kappa_x y - kappa_y x, so the
    bend is along (-y, x) of its position (2019 Eqs 6-7: actuator 3 gives kappa_y > 0).
    """
    x, y = SENSOR_DIRECTIONS[actuator - 1]
    return -y, x


def step_sample(
    step: Step,
    settled: Settled,
    radius: float,
    length: float,
    surface: ForceSurface,
    min_curvature: float = MIN_CURVATURE,
) -> StepSample:
    """
    K_b of one settled step: kappa (2019 Eq 2), l_a (2019 Eq 6), F (2019 Eq 3), K_b = r F / kappa.

    The step is excluded, with a note, when its curvature is too small to divide by, points away
    from the bend the driven actuator makes, or its pressure was not measured.
    """
    radius = positive('radius', radius, 'm')
    length = positive('length', length, 'm')
    kx, ky = settled.kappa_x, settled.kappa_y
    pressure = settled.pressures[step.actuator - 1]
    kappa = math.hypot(kx, ky)

    def excluded(
        note: str, actuator_length: float = math.nan, force: float = math.nan
    ) -> StepSample:
        return StepSample(step, kx, ky, pressure, actuator_length, force, math.nan, False, note)

    if not math.isfinite(pressure):
        return excluded(f'no measured pressure on actuator {step.actuator}')
    if kappa < min_curvature:
        return excluded(
            f'curvature {kappa:.3f} 1/m is below {min_curvature:g} 1/m: too small to divide by'
        )
    actuator_length = line_lengths(kx, ky, length, radius)[step.actuator - 1]
    force = surface.force(pressure, actuator_length)
    dx, dy = bend_direction(step.actuator)
    alignment = (kx * dx + ky * dy) / kappa
    if alignment < MIN_ALIGNMENT:
        return excluded(
            f'curvature ({kx:.2f}, {ky:.2f}) 1/m does not point the way actuator {step.actuator} '
            f'bends ({dx:+.0f}, {dy:+.0f}): check actuator and sensor numbering',
            actuator_length,
            force,
        )
    stiffness = bending_stiffness(radius, force, kappa, min_curvature)
    return StepSample(step, kx, ky, pressure, actuator_length, force, stiffness, True, '')


def unsettled_sample(step: Step, settled: Settled | None, timeout: float, why: str) -> StepSample:
    """Report a step that never settled within ``timeout`` s: it is never averaged in."""
    kx = settled.kappa_x if settled else math.nan
    ky = settled.kappa_y if settled else math.nan
    pressure = settled.pressures[step.actuator - 1] if settled else math.nan
    return StepSample(
        step,
        kx,
        ky,
        pressure,
        math.nan,
        math.nan,
        math.nan,
        False,
        f'did not settle within {timeout:g} s: {why}',
    )


@dataclass(frozen=True)
class LearningResult:
    success: bool
    message: str
    statistics: SampleStatistics | None
    samples: tuple[float, ...]  # accepted K_b, N m^2
    elastic_modulus: float  # Pa; 0 when I is unknown


def summarize(
    samples: Iterable[StepSample], material: MaterialSpec | None, radius: float
) -> LearningResult:
    """Mean, std and 95 % CI of the accepted samples (2019 §V-B), E = K_b / I (2018 Eq 4)."""
    steps = list(samples)
    accepted = tuple(s.stiffness for s in steps if s.accepted)
    if not accepted:
        return LearningResult(
            False,
            f'no valid sample in {len(steps)} steps: every step was excluded',
            None,
            (),
            0.0,
        )
    stats = sample_statistics(accepted)
    modulus = 0.0
    if material is not None:
        try:
            modulus = elastic_modulus(stats.mean, material.second_moment(radius))
        except ValueError:
            modulus = 0.0  # the section's I is unknown at this radius (e.g. a tube wider than r)
    excluded = len(steps) - len(accepted)
    message = (
        f'K_b = {stats.mean * 1e3:.1f} +/- {stats.std * 1e3:.1f} kN mm^2 from {len(accepted)} of '
        f'{len(steps)} steps'
    )
    if excluded:
        message += f' ({excluded} excluded)'
    return LearningResult(True, message, stats, accepted, modulus)


def same_segment(
    old_radius: float,
    old_length: float,
    new_radius: float,
    new_length: float,
    radius_tolerance: float = 1.0e-3,
    length_tolerance: float = 2.0e-3,
) -> bool:
    """
    Tell whether a new geometry is a re-measurement of the same segment.

    A learned K_b belongs to the segment it was learned on: when the skin is moved to another
    segment (the radius or length changes by more than a measurement's spread) it no longer holds.
    """
    return (
        abs(new_radius - old_radius) <= radius_tolerance
        and abs(new_length - old_length) <= length_tolerance
    )
