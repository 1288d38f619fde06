import math

import pytest

from skin_model import profiles
from skin_model.profiles import read_csv, SineProfile, staircase, steps, TableProfile


def test_staircase_walks_each_axis_up_down_and_back():
    profile = staircase(step=0.5, levels=2, dwell=2.0)
    xs = [profile.at(t)[0] for t in range(0, 18, 2)]
    assert xs == [0.0, 0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5, 0.0]
    assert all(profile.at(t)[1] == 0.0 for t in range(0, 18))
    ys = [profile.at(t)[1] for t in range(18, 34, 2)]
    assert ys == [0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5, 0.0]
    assert profile.duration == 34.0
    assert profile.at(1.999) == (0.0, 0.0) and profile.at(2.0) == (0.5, 0.0)
    assert profile.at(1e6) == (0.0, 0.0)


def test_default_staircase_stays_within_what_smooth_sil_reaches():
    profile = staircase()
    values = [abs(v) for p in profile.points for v in p[1:]]
    assert max(values) == pytest.approx(2 * profiles.STAIRCASE_STEP) and max(values) < 2.0


def test_steps_hold_and_interpolation():
    held = steps([(0.0, 0.0, 0.0), (1.0, 1.0, -1.0)], hold=2.0)
    assert held.at(0.5) == (0.0, 0.0) and held.at(1.5) == (1.0, -1.0) and held.duration == 3.0
    ramp = TableProfile(((0.0, 0.0, 0.0), (2.0, 1.0, 2.0)), interpolate=True)
    assert ramp.at(1.0) == pytest.approx((0.5, 1.0))


def test_sine_is_a_circle_by_default():
    sine = SineProfile(1.0, 1.0, period=4.0, span=8.0)
    for t in (0.0, 0.3, 1.7, 3.9):
        kx, ky = sine.at(t)
        assert math.hypot(kx, ky) == pytest.approx(1.0)
    assert sine.at(1.0) == pytest.approx((1.0, 0.0), abs=1e-12)


@pytest.mark.parametrize(('points', 'message'), [
    ([], 'at least one'),
    ([(1.0, 0.0, 0.0)], r'points\[0\].t must be 0 s'),
    ([(0.0, 0.0, 0.0), (0.0, 1.0, 0.0)], 'times must increase'),
    ([(0.0, math.nan, 0.0)], r'points\[0\].kappa_x must be finite \(in 1/m\)'),
    ([(0.0, 1.0)], r'points\[0\] must be \(t s, kappa_x 1/m, kappa_y 1/m\)'),
])
def test_bad_points_name_the_field_and_unit(points, message):
    with pytest.raises(ValueError, match=message):
        steps(points)


def test_csv_with_header_and_errors_naming_file_and_line(tmp_path):
    good = tmp_path / 'ref.csv'
    good.write_text('t,kappa_x,kappa_y\n0,0,0\n1.5,1.0,0.5\n\n3,0,0\n')
    profile = read_csv(good)
    assert profile.at(2.0) == (1.0, 0.5) and profile.duration == 3.0
    bad = tmp_path / 'bad.csv'
    bad.write_text('0,0,0\n1,one,0\n')
    with pytest.raises(ValueError, match=r'bad.csv: line 2: expected numbers t \(s\)'):
        read_csv(bad)
    backwards = tmp_path / 'backwards.csv'
    backwards.write_text('0,0,0\n2,1,0\n1,0,0\n')
    with pytest.raises(ValueError, match='backwards.csv: .*times must increase'):
        read_csv(backwards)
    with pytest.raises(ValueError, match='missing.csv: cannot read file'):
        read_csv(tmp_path / 'missing.csv')


def test_staircase_refuses_nonsense():
    with pytest.raises(ValueError, match='step must be > 0 1/m'):
        staircase(step=0.0)
    with pytest.raises(ValueError, match='levels must be an integer'):
        staircase(levels=0)
    with pytest.raises(ValueError, match="axes must name 'x' or 'y'"):
        staircase(axes=('z',))
