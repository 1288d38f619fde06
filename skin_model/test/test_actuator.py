import math

import numpy as np
import pytest

from skin_model import actuator, defaults
from skin_model.actuator import fit_force_surface, ForceSurface

PSI = 6894.757

# 2018 Table II typed from the paper: actuator -> rows of (kPa, b0, b1, b2), F = b0 e^2 + b1 e + b2
# with e the contraction strain of the 120 mm actuator, cycled from 120 mm to 80 mm (§IV-B).
PAPER_TABLE_II = {
    1: ((69, 192.6, -116.5, 17.9), (103, 214.8, -141.1, 23.3), (138, 229.3, -180.3, 34.3)),
    2: ((69, 179.5, -114.2, 18.2), (103, 181.2, -140.4, 26.9), (138, 193.8, -171.9, 35.1)),
    3: ((69, 207.0, -123.5, 19.0), (103, 206.5, -138.8, 23.7), (138, 232.9, -185.1, 35.4)),
    4: ((69, 179.4, -104.7, 15.4), (103, 200.1, -135.1, 22.8), (138, 216.1, -170.1, 33.2)),
}
# 2019 actuator i sits where 2018 actuator MAP[i] does (docs/design.md §5 numbering).
FROM_2019 = {1: 1, 2: 4, 3: 3, 4: 2}


def paper_curve(actuator_2018, kpa_row, length):
    _, b0, b1, b2 = PAPER_TABLE_II[actuator_2018][kpa_row]
    strain = (0.120 - length) / 0.120
    return b0 * strain**2 + b1 * strain + b2


def test_table_ii_matches_the_paper():
    for number, rows in PAPER_TABLE_II.items():
        assert actuator.TABLE_II[number] == tuple(
            (kpa * 1e3, b0, b1, b2) for kpa, b0, b1, b2 in rows
        )


@pytest.mark.parametrize('number', [1, 2, 3, 4])
def test_table_ii_fit_residual_under_1_n_rms(number):
    # Compare the fitted surface with the paper's curves on a denser grid than the fit used.
    surface = actuator.fit_table_ii(number).surface
    errors = []
    for row, (kpa, *_) in enumerate(PAPER_TABLE_II[number]):
        for length in np.linspace(0.080, 0.120, 161):
            errors.append(surface.surface(kpa * 1e3, length) - paper_curve(number, row, length))
    rms = math.sqrt(float(np.mean(np.square(errors))))
    assert rms < 1.0
    # docs/design.md §5 reports 0.3 to 0.9 N; the fit's own figure agrees with ours.
    assert actuator.fit_table_ii(number).rms == pytest.approx(rms, abs=0.05)
    assert actuator.fit_table_ii(number).rms < 1.0


@pytest.mark.parametrize('number', [1, 2, 3, 4])
def test_table_ii_fit_is_the_least_squares_optimum(number):
    # An independent least-squares solve on scaled columns (kPa, mm) reaches the same residual.
    kpa, mm, force = [], [], []
    for row, (pressure, *_) in enumerate(PAPER_TABLE_II[number]):
        for length in np.linspace(0.080, 0.120, 41):
            kpa.append(pressure)
            mm.append(length * 1e3)
            force.append(paper_curve(number, row, length))
    p, x, f = np.array(kpa) / 100.0, np.array(mm) / 100.0, np.array(force)
    design = np.column_stack([np.ones_like(p), p, x, p * x, x * x])
    coef, *_ = np.linalg.lstsq(design, f, rcond=None)
    best = math.sqrt(float(np.mean((f - design @ coef) ** 2)))
    assert actuator.fit_table_ii(number).rms == pytest.approx(best, rel=1e-6)


@pytest.mark.parametrize('actuator_2019', [1, 2, 3, 4])
def test_defaults_use_the_matching_2018_actuator(actuator_2019):
    fit = defaults.actuator_fit(actuator_2019)
    surface = fit.surface
    # The paper's 103 kPa curve at 110 mm, where the fit is tight.
    expected = paper_curve(FROM_2019[actuator_2019], 1, 0.110)
    assert surface.force(103e3, 0.110) == pytest.approx(expected, abs=1.5)
    assert fit.rms < 1.0
    assert fit.rms <= fit.max_residual == pytest.approx(float(np.max(np.abs(fit.residuals))))
    assert defaults.paper_skin().actuators[actuator_2019 - 1] == surface


@pytest.mark.parametrize('actuator_2019', [1, 2, 3, 4])
def test_force_at_100_mm_between_15_and_22_psi(actuator_2019):
    # docs/design.md §5: 7 to 14 N at 100 mm and 15 to 22 psi, figures rounded to the newton (the
    # paper's own 103 kPa curve of 2018 actuator 1 gives 5.75 N there, so the bounds are the
    # rounded ones).
    surface = defaults.actuator_fit(actuator_2019).surface
    low, high = surface.force(15.0 * PSI, 0.100), surface.force(22.0 * PSI, 0.100)
    assert 6.5 <= low < high < 14.5
    for psi in np.linspace(15.0, 22.0, 8):
        assert 6.5 <= surface.force(psi * PSI, 0.100) < 14.5


def test_force_is_tension_only():
    surface = defaults.actuator_fit(1).surface
    assert surface.force(0.0, 0.1) == 0.0
    assert surface.force(-5e3, 0.1) == 0.0
    # Where the fit extrapolates below zero (low pressure at 100 mm) it still pulls nothing.
    assert surface.surface(10e3, 0.1) < 0.0
    assert surface.force(10e3, 0.1) == 0.0
    assert surface.force_gain(0.1) == pytest.approx(surface.b1 + surface.b3 * 0.1)


def _hand_force(s, pressure, length):
    # 2019 Eq 3.
    return s.b0 + s.b1 * pressure + s.b2 * length + s.b3 * pressure * length + s.b4 * length**2


@pytest.mark.parametrize('actuator_2019', [1, 2, 3, 4])
@pytest.mark.parametrize('length', [0.088, 0.095, 0.100, 0.105, 0.112, 0.120])
@pytest.mark.parametrize('force', [0.5, 3.0, 7.0, 12.0, 20.0])
def test_inverse_reproduces_the_forward_force(actuator_2019, length, force):
    s = defaults.actuator_fit(actuator_2019).surface
    vented = s.b0 + s.b2 * length + s.b4 * length**2
    assert s.b1 + s.b3 * length > actuator.MIN_FORCE_GAIN
    pressure = s.pressure_for_force(force, length)
    if force > vented:
        # 2019 Eq 5 by hand, and the forward model gives the force back.
        assert pressure == pytest.approx((force - vented) / (s.b1 + s.b3 * length), rel=1e-12)
        assert s.force(pressure, length) == pytest.approx(force, abs=1e-9)
        assert _hand_force(s, pressure, length) == pytest.approx(force, abs=1e-9)
    else:
        # Below the fit's vented force no pressure is needed: vent.
        assert pressure == 0.0


def test_inverse_of_zero_force_is_vented():
    s = defaults.actuator_fit(2).surface
    assert s.pressure_for_force(0.0, 0.1) == 0.0
    # Zero is vented even where the surface is not invertible.
    assert s.pressure_for_force(0.0, 0.05) == 0.0
    assert s.pressure_for_force(0.0, 0.081) == 0.0


@pytest.mark.parametrize('length', [0.0799, 0.07, 0.1201, 0.2])
def test_inverse_outside_the_fitted_lengths_raises(length):
    s = defaults.actuator_fit(1).surface
    with pytest.raises(ValueError, match=r'length .* mm is outside the force surface fit'):
        s.pressure_for_force(5.0, length)


def test_inverse_where_pressure_no_longer_buys_force_raises():
    # The Table II fit of actuator 1 has dF/dp = b1 + b3 l <= 0 near 80 mm: at full contraction
    # the 138 kPa curve lies below the 69 kPa one (2018 Table II).
    s = defaults.actuator_fit(1).surface
    assert paper_curve(1, 2, 0.080) < paper_curve(1, 0, 0.080)
    assert s.force_gain(0.080) <= 0.0
    with pytest.raises(ValueError, match=r'dF/dp'):
        s.pressure_for_force(5.0, 0.080)
    # A surface whose force falls with pressure everywhere is never invertible.
    falling = ForceSurface(b0=10.0, b1=-1e-4, b2=0.0, b3=0.0, b4=0.0)
    with pytest.raises(ValueError, match=r'force no longer grows with pressure'):
        falling.pressure_for_force(1.0, 0.1)


@pytest.mark.parametrize(
    'force, length, name',
    [
        (-1.0, 0.1, 'force'),
        (math.nan, 0.1, 'force'),
        (1.0, math.nan, 'length'),
        (math.inf, 0.1, 'force'),
    ],
)
def test_inverse_rejects_bad_arguments(force, length, name):
    with pytest.raises(ValueError, match=name):
        defaults.actuator_fit(1).surface.pressure_for_force(force, length)


def test_fit_recovers_a_known_surface():
    truth = ForceSurface(b0=120.0, b1=-5e-4, b2=-2600.0, b3=6.4e-3, b4=13000.0)
    pressures, lengths = np.meshgrid(
        np.array([69e3, 103e3, 138e3, 172e3]), np.linspace(0.08, 0.12, 9)
    )
    p, length = pressures.ravel(), lengths.ravel()
    forces = np.array([_hand_force(truth, a, b) for a, b in zip(p, length, strict=True)])
    fit = fit_force_surface(p, length, forces)
    for name in ('b0', 'b1', 'b2', 'b3', 'b4'):
        assert getattr(fit.surface, name) == pytest.approx(getattr(truth, name), rel=1e-6)
    assert fit.rms < 1e-8
    assert fit.max_residual < 1e-8
    assert fit.r_squared == pytest.approx(1.0, abs=1e-12)
    assert fit.surface.length_min == pytest.approx(0.08)
    assert fit.surface.length_max == pytest.approx(0.12)


def test_fit_rejects_degenerate_samples():
    length = np.linspace(0.08, 0.12, 10)
    with pytest.raises(ValueError, match='vary in both pressure'):
        fit_force_surface(np.full(10, 1e5), length, np.ones(10))
    with pytest.raises(ValueError, match='same size'):
        fit_force_surface(np.full(10, 1e5), length[:9], np.ones(10))
    with pytest.raises(ValueError, match='pressures needs at least 5'):
        fit_force_surface([1e5] * 4, [0.1] * 4, [1.0] * 4)
    with pytest.raises(ValueError, match='actuator must be one of 1..4'):
        actuator.fit_table_ii(5)


def test_surface_rejects_bad_parameters():
    with pytest.raises(ValueError, match='b3'):
        ForceSurface(b0=0.0, b1=0.0, b2=0.0, b3=math.nan, b4=0.0)
    with pytest.raises(ValueError, match='length_max must exceed length_min'):
        ForceSurface(b0=0.0, b1=0.0, b2=0.0, b3=0.0, b4=0.0, length_min=0.1, length_max=0.09)
