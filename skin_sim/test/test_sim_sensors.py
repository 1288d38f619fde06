"""The sensors: installed lengths at rest, the fabric's slack, buckling, saturation, Eq 4."""

from __future__ import annotations

import numpy as np
import pytest

from skin_model import defaults
from skin_model.geometry import horizontal_length, radius_from_horizontal, SkinStretch
from skin_model.kinematics import (
    apply_curvature_offset,
    estimate_curvature,
    slack_curvature_offset,
)
from skin_model.units import PSI
from skin_sim.sensors import fabric_length, sensor_lengths, SkinReader, vertical_lengths
from skin_sim.testing import plant as build
from skin_sim.testing import segment as truth
from skin_sim.testing import settle

NOMINAL = defaults.paper_skin()


def nominal_lengths(counts: np.ndarray) -> np.ndarray:
    """Turn readings into lengths as the estimator would, with the nominal (paper) skin."""
    return np.array([c.length(v) for c, v in zip(NOMINAL.sensors, counts, strict=True)])


def mean_reading(plant, segment=0, n=400):
    return np.mean([plant.sensor_counts(segment) for _ in range(n)], axis=0)


def test_readings_are_integer_instruction_cycles():
    counts = build().sensor_counts(0)
    assert counts.shape == (6,) and counts.dtype == np.float64
    assert (counts == np.rint(counts)).all()
    assert 20000 < counts.min() and counts.max() < 30000


def test_at_rest_the_sensors_read_their_installed_lengths():
    plant = build()
    lengths = nominal_lengths(mean_reading(plant))
    installed = horizontal_length(0.0175, NOMINAL.tab_length, NOMINAL.stretch)
    # Vertical: the segment's rest length; horizontal: 2019 Eq 4 with Delta_skin. Noise of 3 IC
    # is 25 um a reading, 1.2 um on the mean of 400.
    assert lengths[:4] == pytest.approx([0.100] * 4, abs=1e-5)
    assert lengths[4:] == pytest.approx([installed] * 2, abs=1e-5)


def test_noise_is_a_few_ic():
    plant = build()
    readings = np.array([plant.sensor_counts(0) for _ in range(2000)])
    assert readings.std(axis=0) == pytest.approx([3.0] * 6, rel=0.1)


@pytest.mark.parametrize('radius', [0.0175, 0.020, 0.0225])
def test_radius_changes_horizontal_readings_as_eq4_predicts(radius):
    plant = build([truth(radius=radius)])
    counts = mean_reading(plant, n=200)
    skin = plant.config.segments[0].skin.spec
    true_lengths = [c.length(v) for c, v in zip(skin.horizontal, counts[4:], strict=True)]
    expected = horizontal_length(radius, 0.0275, SkinStretch())
    assert true_lengths == pytest.approx([expected, expected], abs=2e-5)
    # Through the nominal skin, Eq 4 gives the radius back to within the skin's slope errors.
    estimate = radius_from_horizontal(nominal_lengths(counts)[4:], 0.0275, SkinStretch())
    assert estimate == pytest.approx(radius, abs=2e-4)


def test_horizontal_change_between_radii_is_the_delta_skin_spring():
    small = mean_reading(build([truth(radius=0.020)]), n=200)
    large = mean_reading(build([truth(radius=0.0225)]), n=200)
    change = nominal_lengths(large)[4:].mean() - nominal_lengths(small)[4:].mean()
    # 2 pi dr of circumference, of which the skin takes ratio (0.51) unobserved.
    predicted = 2 * np.pi * 0.0025 * (1 - SkinStretch().ratio)
    assert change == pytest.approx(predicted, rel=0.03)


def test_slack_is_the_skins_curvature_offset():
    plant = build()
    settle(plant, 0, [0.0, 0.0, 0.0, 22.0 * PSI])
    kappa_x, kappa_y = plant.true_curvature(0)
    lengths = nominal_lengths(mean_reading(plant))
    estimate = estimate_curvature(lengths[:4], [0.1] * 4, 0.0175)
    assert estimate.method_x == 'sensor 2'  # only the stretched sensor is used
    # The raw estimate under-reads by slack / (l r) = 0.4 1/m, the offset the estimator derives
    # from the skin's slack; adding it corrects the estimate.
    offset = slack_curvature_offset(plant.config.segments[0].skin.spec.slack, 0.1, 0.0175)
    assert offset == pytest.approx(0.4)
    assert kappa_x - estimate.kappa_x == pytest.approx(offset, abs=0.1)
    corrected = apply_curvature_offset(estimate.kappa_x, estimate.kappa_y, offset)
    assert corrected[0] == pytest.approx(kappa_x, abs=0.1)
    assert kappa_y == pytest.approx(0.0, abs=1e-12)


def test_fabric_length_model():
    # Inside the dead band the sensor is not pulled; past it, it follows one for one.
    assert fabric_length(0.1015, 0.1, 0.002625, 0.05) == 0.1
    assert fabric_length(0.1050, 0.1, 0.002625, 0.05) == pytest.approx(0.102375)
    # Compressed, it buckles: it keeps about its installed length.
    assert fabric_length(0.0950, 0.1, 0.002625, 0.05) == pytest.approx(0.09975)


def test_vertical_sensors_under_a_bend():
    skin = truth().skin
    lengths = vertical_lengths(4.0, 0.0, 0.1, 0.0175, skin)
    stretch = 4.0 * 0.0175 * 0.1
    assert lengths[1] == pytest.approx(0.1 + stretch - skin.spec.slack)  # sensor 2 stretched
    assert lengths[3] == pytest.approx(0.1 - 0.05 * stretch)  # sensor 4 buckled
    assert lengths[0] == lengths[2] == pytest.approx(0.1)  # on the neutral axis


def test_saturation_at_full_stretch():
    skin = truth().skin
    lengths = vertical_lengths(40.0, 0.0, 0.1, 0.0175, skin)
    assert lengths[1] == skin.spec.vertical[1].linear_max


def test_standoff_moves_the_sensor_line_out():
    import dataclasses

    base = truth()
    skin = dataclasses.replace(
        base.skin, spec=dataclasses.replace(base.skin.spec, sensor_standoff=0.002)
    )
    lengths = vertical_lengths(4.0, 0.0, 0.1, 0.0175, skin)
    assert lengths[1] == pytest.approx(0.1 + 4.0 * 0.0195 * 0.1 - skin.spec.slack)


def test_reader_equals_the_reference_model():
    segment = truth(radius=0.019)
    reader = SkinReader(segment.length, segment.radius, segment.skin)
    for kappa in [(0.0, 0.0), (3.0, -1.0), (-2.5, 4.0), (0.5, 0.2), (30.0, 0.0)]:
        assert reader.lengths(*kappa) == pytest.approx(
            sensor_lengths(*kappa, segment.length, segment.radius, segment.skin), abs=1e-15
        )
