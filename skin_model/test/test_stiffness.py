import math
import statistics

import numpy as np
import pytest
from scipy import optimize, stats

from skin_model import defaults
from skin_model.stiffness import (
    bending_stiffness,
    elastic_modulus,
    sample_statistics,
    second_moment_hollow,
    second_moment_solid,
)
from skin_model.units import PSI


def test_bending_stiffness_is_r_f_over_kappa():
    # 2019 Eq 2: 17.5 mm * 10 N / 2.5 1/m = 0.07 N m^2 = 70 kN mm^2.
    assert bending_stiffness(0.0175, 10.0, 2.5) == pytest.approx(0.07, rel=1e-12)
    assert bending_stiffness(0.0175, 0.0, 2.5) == 0.0


def test_bending_stiffness_refuses_tiny_or_bad_curvature():
    with pytest.raises(ValueError, match='too small to divide by'):
        bending_stiffness(0.0175, 10.0, 0.1)
    assert bending_stiffness(0.0175, 10.0, 0.1, min_curvature=0.05) == pytest.approx(1.75)
    for name, args in (
        ('radius', (-0.0175, 10.0, 2.0)),
        ('force', (0.0175, -1.0, 2.0)),
        ('curvature', (0.0175, 10.0, 0.0)),
        ('curvature', (0.0175, 10.0, math.nan)),
    ):
        with pytest.raises(ValueError, match=name):
            bending_stiffness(*args)


def test_second_moments_by_hand():
    # Solid r = 17.5 mm: pi/4 * 17.5^4 mm^4 = 73 662 mm^4.
    assert second_moment_solid(0.0175) == pytest.approx(73662.0e-12, rel=1e-4)
    # 2018 foam tube: 35.0 mm outer, 18 mm inner diameter: pi/4 (17.5^4 - 9^4) mm^4.
    assert second_moment_hollow(0.0175, 0.009) == pytest.approx(
        math.pi / 4.0 * (17.5**4 - 9.0**4) * 1e-12, rel=1e-12
    )
    assert second_moment_hollow(0.0175, 0.0) == pytest.approx(second_moment_solid(0.0175))
    with pytest.raises(ValueError, match='inner_radius'):
        second_moment_hollow(0.01, 0.01)


def test_elastic_modulus_is_kb_over_i():
    # 2018 Eq 4 with the 2018 elastomer cylinders (33.8 mm diameter): E = 265 kPa gives
    # K_b = E I; dividing back recovers E.
    inertia = math.pi * 0.0169**4 / 4.0
    assert elastic_modulus(265e3 * inertia, inertia) == pytest.approx(265e3, rel=1e-12)
    # 65 kN mm^2 over the default 35 mm segment.
    assert elastic_modulus(0.065, second_moment_solid(0.0175)) == pytest.approx(
        0.065 / (math.pi * 0.0175**4 / 4.0), rel=1e-12
    )
    hollow = defaults.MATERIALS['polyethylene_foam'].second_moment(0.0175)
    assert hollow == pytest.approx(second_moment_hollow(0.0175, 0.009))
    with pytest.raises(ValueError, match='second_moment'):
        elastic_modulus(0.065, 0.0)
    with pytest.raises(ValueError, match='bending_stiffness'):
        elastic_modulus(-0.065, 1e-8)


@pytest.mark.parametrize(
    'samples',
    [
        [65.0, 61.0, 69.0, 66.0, 64.0, 70.0, 59.0, 67.0, 63.0, 68.0, 62.0, 66.0],
        [105.0, 98.0, 112.0],
        [1.0, 2.0],
        list(np.random.default_rng(0).normal(0.065, 0.004, 40)),
    ],
)
def test_sample_statistics_against_scipy(samples):
    result = sample_statistics(samples)
    n = len(samples)
    mean = statistics.fmean(samples)
    std = statistics.stdev(samples)  # ddof = 1
    low, high = stats.t.interval(0.95, n - 1, loc=mean, scale=std / math.sqrt(n))
    assert result.count == n
    assert result.mean == pytest.approx(mean, rel=1e-12)
    assert result.std == pytest.approx(std, rel=1e-12)
    assert result.ci95 == pytest.approx((high - low) / 2.0, rel=1e-10)


def test_sample_statistics_edge_cases():
    one = sample_statistics([0.065])
    assert (one.mean, one.std, one.count) == (0.065, 0.0, 1)
    assert math.isinf(one.ci95)
    same = sample_statistics([2.0] * 5)
    assert (same.std, same.ci95) == (0.0, 0.0)
    with pytest.raises(ValueError, match='samples'):
        sample_statistics([])
    with pytest.raises(ValueError, match='samples'):
        sample_statistics([1.0, math.nan])


def _equilibrium_curvature(surface, pressure, stiffness, radius, length):
    # The static balance behind 2019 Eqs 2 and 7: r F(p, l(1 - kappa r)) = K_b kappa.
    def balance(kappa):
        return (
            radius * surface.force(pressure, length * (1.0 - kappa * radius)) - stiffness * kappa
        )

    return optimize.brentq(balance, 1e-6, 10.0, xtol=1e-15, rtol=1e-15)


@pytest.mark.parametrize('stiffness_kn_mm2', [60.0, 65.0, 105.0])
def test_learning_sequence_recovers_the_stiffness(stiffness_kn_mm2):
    # 2019 §V-B: each actuator in turn at 15.0, 18.5, 22.0 psi, 12 samples, mean +/- std.
    stiffness = stiffness_kn_mm2 * 1e-3
    radius, length = 0.0175, 0.100
    skin = defaults.paper_skin()
    samples = []
    for surface in skin.actuators:
        for psi in (15.0, 18.5, 22.0):
            kappa = _equilibrium_curvature(surface, psi * PSI, stiffness, radius, length)
            # A few 1/m, as the papers' segments bend at these pressures.
            assert 0.5 < kappa < 3.0
            force = surface.force(psi * PSI, length * (1.0 - kappa * radius))
            samples.append(bending_stiffness(radius, force, kappa))
    assert len(samples) == 12
    result = sample_statistics(samples)
    assert result.mean == pytest.approx(stiffness, rel=1e-9)
    assert result.std < 1e-9
    assert [p / PSI for p in defaults.LEARNING_PRESSURES] == pytest.approx([15.0, 18.5, 22.0])


def test_ci95_half_width_gives_a_learned_models_interval_back():
    from skin_model.stiffness import ci95_half_width, sample_statistics

    samples = [0.061, 0.066, 0.064, 0.069, 0.063, 0.065, 0.062, 0.068, 0.067, 0.064, 0.066, 0.063]
    stats = sample_statistics(samples)
    # t(0.975, 11) = 2.201: by hand, 2.201 std / sqrt(12).
    assert ci95_half_width(stats.std, 12) == pytest.approx(2.201 * stats.std / 12**0.5, rel=1e-3)
    assert ci95_half_width(stats.std, stats.count) == stats.ci95
    assert ci95_half_width(0.0, 1) == math.inf
    with pytest.raises(ValueError, match='count'):
        ci95_half_width(0.01, 0)


def test_the_tabulated_t_quantiles_are_scipys_to_the_last_bit():
    from scipy.special import stdtrit

    from skin_model.stiffness import t975, T975_TABLE

    for dof in range(1, len(T975_TABLE) + 5):  # the table, then scipy beyond it
        assert t975(dof) == float(stdtrit(dof, 0.975)), dof
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match='dof must be an integer >= 1'):
            t975(bad)
