import math

import pytest

from skin_model import units
from skin_model.validation import array, finite, in_range, non_negative, positive, vector


def test_psi_is_the_design_value():
    # docs/design.md §5: 1 psi = 6894.757 Pa; docs/design.md §3: 25 psi = 172.4 kPa.
    assert units.psi_to_pa(1.0) == pytest.approx(6894.757, abs=1e-9)
    assert units.psi_to_pa(25.0) == pytest.approx(172.4e3, abs=0.05e3)
    assert units.pa_to_psi(units.psi_to_pa(18.5)) == pytest.approx(18.5, rel=1e-15)
    # The 2018 paper's pairs: 69, 103, 138, 172 kPa are 10, 15, 20, 25 psi.
    for kpa, psi in ((69, 10), (103, 15), (138, 20), (172, 25)):
        assert units.pa_to_psi(kpa * 1e3) == pytest.approx(psi, abs=0.1)


def test_stiffness_and_length_units():
    # 1 kN mm^2 = 1e3 N * 1e-6 m^2 = 1e-3 N m^2.
    assert units.kn_mm2_to_n_m2(60.0) == pytest.approx(0.060, rel=1e-15)
    assert units.n_m2_to_kn_mm2(0.105) == pytest.approx(105.0, rel=1e-15)
    assert units.mm_to_m(17.5) == pytest.approx(0.0175, rel=1e-15)
    assert units.m_to_mm(0.1) == pytest.approx(100.0, rel=1e-15)


def test_us_units_are_the_exact_definitions():
    assert units.INCH == 25.4 * units.MM
    assert units.LBF == pytest.approx(0.45359237 * 9.80665, rel=1e-15)
    # 1 psi is 1 lbf per square inch.
    assert units.PSI == pytest.approx(units.LBF / units.INCH**2, rel=1e-6)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf, 'x', None])
def test_finite_names_the_argument(bad):
    with pytest.raises(ValueError, match='radius'):
        finite('radius', bad, 'm')


def test_bounds_name_the_argument_and_unit():
    assert positive('length', 0.1, 'm') == 0.1
    with pytest.raises(ValueError, match=r'length must be > 0 m'):
        positive('length', 0.0, 'm')
    with pytest.raises(ValueError, match=r'force must be >= 0 N'):
        non_negative('force', -1e-12, 'N')
    assert non_negative('force', 0.0, 'N') == 0.0
    with pytest.raises(ValueError, match=r'alpha must lie in \[0, 1\]'):
        in_range('alpha', 1.5, 0.0, 1.0, '(unitless)')


@pytest.mark.parametrize(
    'values, pattern',
    [
        ([1.0, 2.0, 3.0], r'lengths must have 4 values in m, got 3'),
        ([1.0, 2.0, 3.0, 4.0, 5.0], r'lengths must have 4 values'),
        ([[1.0, 2.0], [3.0, 4.0]], r'lengths must be'),
        ([1.0, math.nan, 3.0, 4.0], r'lengths\[1\] must be finite'),
        (5.0, r'lengths must be a sequence'),
        ('abcd', r'lengths must be a sequence'),
        ([None, 1.0, 2.0, 3.0], r'lengths must be a sequence'),
    ],
)
def test_vector_rejects_wrong_shape_and_values(values, pattern):
    with pytest.raises(ValueError, match=pattern):
        vector('lengths', values, 4, 'm')


def test_array_rejects_wrong_shape_and_values():
    assert array('samples', [1, 2, 3], 'N').tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match='samples must be one-dimensional'):
        array('samples', [[1.0, 2.0]], 'N')
    with pytest.raises(ValueError, match='samples needs at least 2'):
        array('samples', [1.0], 'N', min_size=2)
    with pytest.raises(ValueError, match='samples must be finite'):
        array('samples', [1.0, math.inf], 'N')
    with pytest.raises(ValueError, match='samples must be numbers'):
        array('samples', ['a', 'b'], 'N')
