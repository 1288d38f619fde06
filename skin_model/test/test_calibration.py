import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.calibration import fit_sensor_calibration, SensorCalibration

# 2018 Table I, typed from the paper: sensor -> (a0 IC per % strain, a1 IC), 2018 numbering.
PAPER_TABLE_I = {1: (101.0, 20400.0), 2: (100.0, 20900.0), 3: (65.0, 21300.0), 4: (97.0, 21600.0)}


def test_table_i_matches_the_paper():
    assert defaults.TABLE_I == PAPER_TABLE_I


def test_from_strain_percent_by_hand():
    # Sensor 1 on the 2019 80 mm gauge: at 100 mm the strain is 25 %, IC = 101 * 25 + 20400.
    cal = SensorCalibration.from_strain_percent(101.0, 20400.0, 0.080)
    assert cal.counts(0.100) == pytest.approx(101.0 * 25.0 + 20400.0, abs=1e-9)
    # At the unstretched gauge length the strain is 0 and IC = a1.
    assert cal.counts(0.080) == pytest.approx(20400.0, abs=1e-9)
    # IC per metre: 101 IC per % and 1 % is 0.8 mm.
    assert cal.a0 == pytest.approx(101.0 / 0.0008, rel=1e-12)
    # The 2018 90 mm gauge: 100 mm is 11.11 % strain.
    cal_2018 = SensorCalibration.from_strain_percent(101.0, 20400.0, 0.090)
    assert cal_2018.counts(0.100) == pytest.approx(101.0 * 100.0 / 9.0 + 20400.0, abs=1e-9)


def test_linear_region_starts_at_ten_percent_strain():
    # 2018 §IV-C: data only used with strain greater than 10 %.
    cal = SensorCalibration.from_strain_percent(97.0, 21600.0, 0.080)
    assert cal.linear_min == pytest.approx(0.088, abs=1e-12)
    assert not cal.in_range(0.0875)
    assert cal.in_range(0.0885)
    assert cal.in_range(0.100)
    assert not cal.in_range(math.nan)
    low, high = cal.counts_range
    assert low == pytest.approx(97.0 * 10.0 + 21600.0, abs=1e-9)
    assert high == pytest.approx(cal.counts(cal.linear_max), abs=1e-9)


@pytest.mark.parametrize('sensor_2019, sensor_2018', [(1, 1), (2, 4), (3, 3), (4, 2)])
def test_paper_skin_vertical_sensors_at_100_mm(sensor_2019, sensor_2018):
    # The default skin puts 2018 Table I sensors where the 2019 numbering expects them (2018 sensor
    # 4 lengthens for kappa_x > 0, as 2019 sensor 2 does). At the 100 mm rest length (80 mm gauge
    # pre-strained by 20 mm) the strain is 25 %.
    a0, a1 = PAPER_TABLE_I[sensor_2018]
    cal = defaults.paper_skin().sensors[sensor_2019 - 1]
    assert cal.gauge_length == pytest.approx(0.080)
    assert cal.counts(0.100) == pytest.approx(a0 * 25.0 + a1, abs=1e-6)
    assert cal.length(a0 * 25.0 + a1) == pytest.approx(0.100, abs=1e-12)


def test_paper_skin_horizontal_sensors_are_in_range_on_the_design_segments():
    skin = defaults.paper_skin()
    for diameter in (0.035, 0.040, 0.045):
        radius = diameter / 2.0
        # 2019 Eq 4 solved for the sensor length, with Delta_skin = 0, 8, 16 mm.
        delta = {0.035: 0.0, 0.040: 0.008, 0.045: 0.016}[diameter]
        horizontal = 2.0 * math.pi * radius - 0.0275 - delta
        for cal in skin.horizontal:
            assert cal.in_range(horizontal), (diameter, horizontal, cal)


@pytest.mark.parametrize('length', [0.085, 0.095, 0.1, 0.1125, 0.125])
def test_forward_and_inverse(length):
    cal = SensorCalibration(
        a0=121250.0, a1=11900.0, gauge_length=0.08, linear_min=0.088, linear_max=0.128
    )
    assert cal.counts(length) == pytest.approx(121250.0 * length + 11900.0, rel=1e-15)
    assert cal.length(cal.counts(length)) == pytest.approx(length, abs=1e-15)


def _characterisation(a0, a1, sigma, seed):
    # 2019 §IV-A: 95 to 120 mm in 2.5 mm steps, three readings at each step, ten repeats.
    rng = np.random.default_rng(seed)
    steps = np.arange(0.095, 0.12 + 1e-9, 0.0025)
    lengths = np.repeat(steps, 30)
    counts = a0 * lengths + a1 + rng.normal(0.0, sigma, lengths.size)
    return lengths, counts


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_fit_recovers_a0_a1_from_noisy_samples(seed):
    a0, a1, sigma = 121250.0, 11900.0, 25.0
    lengths, counts = _characterisation(a0, a1, sigma, seed)
    fit = fit_sensor_calibration(lengths, counts, gauge_length=0.080)
    # Standard errors of an ordinary least-squares line, by hand.
    sxx = float(np.sum((lengths - lengths.mean()) ** 2))
    se_a0 = sigma / math.sqrt(sxx)
    se_a1 = sigma * math.sqrt(1.0 / lengths.size + lengths.mean() ** 2 / sxx)
    assert abs(fit.calibration.a0 - a0) < 5.0 * se_a0
    assert abs(fit.calibration.a1 - a1) < 5.0 * se_a1
    # Residuals are counts minus the fitted line, and their rms is about the noise.
    predicted = fit.calibration.a0 * lengths + fit.calibration.a1
    np.testing.assert_allclose(fit.residuals, counts - predicted, atol=1e-6)
    assert 0.8 * sigma < fit.rms < 1.2 * sigma
    # R^2 = 1 - SS_res / SS_tot, by hand.
    ss_res = float(np.sum((counts - predicted) ** 2))
    ss_tot = float(np.sum((counts - counts.mean()) ** 2))
    assert fit.r_squared == pytest.approx(1.0 - ss_res / ss_tot, rel=1e-12)
    assert 0.99 < fit.r_squared < 1.0
    # The trusted range is the sampled span.
    assert fit.calibration.linear_min == pytest.approx(0.095)
    assert fit.calibration.linear_max == pytest.approx(0.120)
    # The largest residual by hand, and the residuals as lengths: counts over the slope.
    assert fit.max_residual == pytest.approx(float(np.max(np.abs(counts - predicted))), abs=1e-6)
    assert fit.max_residual >= fit.rms
    np.testing.assert_allclose(fit.length_residuals, (counts - predicted) / fit.calibration.a0,
                               atol=1e-12)
    # 25 IC of noise on a slope of 121250 IC/m is about 0.2 mm.
    assert 0.8 * sigma / a0 < float(np.sqrt(np.mean(fit.length_residuals**2))) < 1.2 * sigma / a0


def test_fit_of_exact_samples_is_exact():
    lengths = np.linspace(0.09, 0.12, 7)
    counts = 126250.0 * lengths + 10300.0
    fit = fit_sensor_calibration(lengths, counts, gauge_length=0.080)
    assert fit.calibration.a0 == pytest.approx(126250.0, rel=1e-9)
    assert fit.calibration.a1 == pytest.approx(10300.0, rel=1e-9)
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    assert fit.rms < 1e-6


def test_fit_rejects_bad_samples():
    with pytest.raises(ValueError, match='same size'):
        fit_sensor_calibration([0.09, 0.1, 0.11], [1.0, 2.0], gauge_length=0.08)
    with pytest.raises(ValueError, match='lengths must span'):
        fit_sensor_calibration([0.1, 0.1, 0.1], [1.0, 2.0, 3.0], gauge_length=0.08)
    with pytest.raises(ValueError, match='counts'):
        fit_sensor_calibration([0.09, 0.1], [1.0, math.nan], gauge_length=0.08)
    with pytest.raises(ValueError, match='lengths needs at least 2'):
        fit_sensor_calibration([0.09], [1.0], gauge_length=0.08)
    with pytest.raises(ValueError, match='gauge_length'):
        fit_sensor_calibration([0.09, 0.1], [1.0, 2.0], gauge_length=-0.08)


def test_calibration_rejects_bad_parameters():
    with pytest.raises(ValueError, match='a0'):
        SensorCalibration(a0=-1.0, a1=0.0, gauge_length=0.08, linear_min=0.088, linear_max=0.1)
    with pytest.raises(ValueError, match='linear_max'):
        SensorCalibration(a0=1.0, a1=0.0, gauge_length=0.08, linear_min=0.1, linear_max=0.09)
    with pytest.raises(ValueError, match='gauge_length'):
        SensorCalibration.from_strain_percent(101.0, 20400.0, 0.0)
