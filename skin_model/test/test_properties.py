import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from skin_model import control, defaults, geometry, kinematics, stiffness
from skin_model.actuator import MIN_FORCE_GAIN
from skin_model.calibration import fit_sensor_calibration, SensorCalibration
from skin_model.filters import ExponentialFilter
from skin_model.kinematics import CurvatureUnobservableError, STRETCH_THRESHOLD

settings.register_profile('skin_model', deadline=None, max_examples=150)
settings.load_profile('skin_model')

PSI = 6894.757
SURFACES = defaults.paper_skin().actuators


def reals(low, high):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


curvature = reals(-50.0, 50.0)
length = reals(1e-3, 2.0)
radius = reals(1e-3, 0.2)
bad_numbers = st.sampled_from([math.nan, math.inf, -math.inf])
not_positive = st.one_of(st.just(0.0), st.just(-0.0), reals(-1e3, -1e-12))


def all_finite(values):
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


# Valid inputs never give NaN.


@given(curvature, curvature, length, radius)
def test_line_lengths_finite_and_antisymmetric(kx, ky, seg, r):
    lengths = kinematics.line_lengths(kx, ky, seg, r)
    assert all_finite(lengths)
    # Opposite lines change by equal and opposite amounts (2019 Eq 6).
    assert lengths[0] + lengths[2] == pytest.approx(2.0 * seg, rel=1e-12)
    assert lengths[1] + lengths[3] == pytest.approx(2.0 * seg, rel=1e-12)


@given(curvature, curvature, length)
def test_segment_pose_is_finite_and_rigid(kx, ky, seg):
    pose = kinematics.segment_transform(kx, ky, seg)
    assert all_finite(pose)
    rotation = pose[:3, :3]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
    # The chord to the tip is never longer than the arc.
    assert np.linalg.norm(pose[:3, 3]) <= seg * (1.0 + 1e-12)


@given(st.lists(st.tuples(curvature, curvature, length), min_size=1, max_size=4))
def test_stack_poses_are_finite(segments):
    poses = kinematics.stack_transforms(
        [(kx, ky) for kx, ky, _ in segments], [s for *_, s in segments]
    )
    assert all(all_finite(p) for p in poses)


@given(
    st.lists(reals(0.0, 0.3), min_size=4, max_size=4),
    st.lists(reals(0.05, 0.15), min_size=4, max_size=4),
    reals(1e-3, 0.05),
    st.lists(st.booleans(), min_size=4, max_size=4),
)
def test_estimate_curvature_never_nan(lengths, rest, r, valid):
    try:
        est = kinematics.estimate_curvature(lengths, rest, r, valid)
    except CurvatureUnobservableError as error:
        assert 'unobservable' in str(error)
        assert not all(valid)
        return
    assert all_finite([est.kappa_x, est.kappa_y, est.magnitude])


observable = st.one_of(st.just(0.0), reals(0.2, 20.0), reals(-20.0, -0.2))


@given(observable, observable, reals(0.05, 0.2), reals(0.01, 0.03))
def test_curvature_round_trip_single_sensor(kx, ky, seg, r):
    # Past the stretch threshold on the taut side (|kappa| r > 0.3 %) or exactly straight.
    assume(kx == 0.0 or abs(kx) * r > STRETCH_THRESHOLD * 1.001)
    assume(ky == 0.0 or abs(ky) * r > STRETCH_THRESHOLD * 1.001)
    est = kinematics.estimate_curvature(kinematics.line_lengths(kx, ky, seg, r), (seg,) * 4, r)
    assert est.kappa_x == pytest.approx(kx, rel=1e-9, abs=1e-9)
    assert est.kappa_y == pytest.approx(ky, rel=1e-9, abs=1e-9)


@given(reals(-2.0, 2.0), reals(-2.0, 2.0), reals(0.0, 0.05), reals(0.05, 0.2))
def test_curvature_round_trip_pair(kx, ky, extra, seg):
    r = 0.0175
    # Both sides of both axes taut: axial strain above |kappa| r plus the threshold.
    axial = max(abs(kx), abs(ky)) * r + STRETCH_THRESHOLD * 1.01 + extra
    lengths = [seg * (1.0 + axial + s) for s in (ky * r, kx * r, -ky * r, -kx * r)]
    est = kinematics.estimate_curvature(lengths, (seg,) * 4, r)
    assert (est.method_x, est.method_y) == ('pair', 'pair')
    assert est.kappa_x == pytest.approx(kx, abs=1e-9)
    assert est.kappa_y == pytest.approx(ky, abs=1e-9)


@given(curvature, curvature, reals(-5.0, 5.0), st.booleans())
def test_offset_never_nan(kx, ky, offset, per_axis):
    assert all_finite(kinematics.apply_curvature_offset(kx, ky, offset, per_axis))


@given(
    reals(-2.0, 2.0), reals(-2.0, 2.0), reals(0.03, 0.15), reals(0.015, 0.025), reals(0.09, 0.11)
)
def test_feedforward_never_nan(kx, ky, kb, r, seg):
    # Eq 6 keeps every actuator within 85.5-115.5 mm here, inside the fit and where dF/dp > 0.
    p = control.feedforward_pressures(kx, ky, kb, r, seg, SURFACES)
    assert all_finite(p)
    assert all(value >= 0.0 for value in p)


@given(st.sampled_from(range(4)), reals(0.080, 0.120), reals(0.0, 60.0))
def test_inverse_round_trip_over_the_domain(index, la, force):
    s = SURFACES[index]
    gain = s.b1 + s.b3 * la
    vented = s.b0 + s.b2 * la + s.b4 * la * la
    if force == 0.0:
        assert s.pressure_for_force(force, la) == 0.0
    elif gain <= MIN_FORCE_GAIN:
        with pytest.raises(ValueError, match='dF/dp'):
            s.pressure_for_force(force, la)
    elif force <= vented:
        assert s.pressure_for_force(force, la) == 0.0
    else:
        pressure = s.pressure_for_force(force, la)
        assert math.isfinite(pressure) and pressure > 0.0
        assert s.force(pressure, la) == pytest.approx(force, abs=1e-9)


@given(
    st.lists(
        st.tuples(
            reals(-5.0, 5.0),
            reals(-5.0, 5.0),
            reals(-5.0, 5.0),
            reals(-5.0, 5.0),
            reals(1e-3, 1.0),
        ),
        min_size=1,
        max_size=40,
    ),
    st.lists(reals(-1e5, 4e5), min_size=4, max_size=4),
)
def test_pd_never_nan_and_stays_in_bounds(steps, base):
    pd = control.IncrementalPD()
    for kx_d, ky_d, kx, ky, dt in steps:
        p = pd.step((kx_d, ky_d), (kx, ky), dt, base=base)
        assert all_finite(p)
        assert all(0.0 <= value <= pd.max_pressure for value in p)


@given(reals(1e-3, 1.0), reals(0.0, 1e3), reals(stiffness.MIN_CURVATURE, 100.0))
def test_stiffness_never_nan(r, force, kappa):
    kb = stiffness.bending_stiffness(r, force, kappa)
    assert math.isfinite(kb) and kb >= 0.0
    assert math.isfinite(stiffness.elastic_modulus(kb, stiffness.second_moment_solid(r)))
    assert math.isfinite(stiffness.elastic_modulus(kb, stiffness.second_moment_hollow(r, r / 2)))


@given(st.lists(reals(-1e6, 1e6), min_size=1, max_size=50))
def test_sample_statistics_never_nan(samples):
    result = stiffness.sample_statistics(samples)
    assert math.isfinite(result.mean) and math.isfinite(result.std)
    assert math.isfinite(result.ci95) or len(samples) == 1


@given(reals(0.005, 0.05), reals(0.0, 0.05), reals(0.0, 0.9), reals(0.05, 0.3))
def test_radius_round_trip(r, c, ratio, reference):
    stretch = geometry.SkinStretch(ratio=ratio, reference_circumference=reference)
    lh = geometry.horizontal_length(r, c, stretch)
    assume(lh > 1e-4)
    assert geometry.radius_from_horizontal([lh, lh], c, stretch) == pytest.approx(r, rel=1e-9)


@given(st.lists(reals(-1e3, 1e3), min_size=1, max_size=20))
def test_filter_never_nan(samples):
    f = ExponentialFilter()
    assert all_finite([f.smooth(sample) for sample in samples])


@given(reals(1e3, 1e6), reals(-1e5, 1e5), reals(0.05, 0.15))
def test_calibration_round_trip(a0, a1, la):
    cal = SensorCalibration(a0=a0, a1=a1, gauge_length=0.08, linear_min=0.088, linear_max=0.128)
    assert cal.length(cal.counts(la)) == pytest.approx(la, rel=1e-9)


# Invalid inputs raise ValueError naming the argument.

R, L = 0.0175, 0.1
SCALAR_CALLS = {
    ('line_lengths', 'kappa_x'): lambda v: kinematics.line_lengths(v, 0.0, L, R),
    ('line_lengths', 'kappa_y'): lambda v: kinematics.line_lengths(0.0, v, L, R),
    ('line_lengths', 'length'): lambda v: kinematics.line_lengths(1.0, 0.0, v, R),
    ('line_lengths', 'radius'): lambda v: kinematics.line_lengths(1.0, 0.0, L, v),
    ('segment_transform', 'kappa_x'): lambda v: kinematics.segment_transform(v, 0.0, L),
    ('segment_transform', 'length'): lambda v: kinematics.segment_transform(1.0, 0.0, v),
    ('estimate_curvature', 'sensor_radius'): lambda v: kinematics.estimate_curvature(
        kinematics.line_lengths(1.0, 0.0, L, R), (L,) * 4, v
    ),
    ('estimate_curvature', 'rest_lengths'): lambda v: kinematics.estimate_curvature(
        kinematics.line_lengths(1.0, 0.0, L, R), (L, L, v, L), R
    ),
    ('estimate_curvature', 'lengths'): lambda v: kinematics.estimate_curvature(
        (L, v, L, L), (L,) * 4, R
    ),
    ('feedforward', 'kappa_x'): lambda v: control.feedforward_pressures(
        v, 0.0, 0.06, R, L, SURFACES
    ),
    ('feedforward', 'bending_stiffness'): lambda v: control.feedforward_pressures(
        1.0, 0.0, v, R, L, SURFACES
    ),
    ('feedforward', 'radius'): lambda v: control.feedforward_pressures(
        1.0, 0.0, 0.06, v, L, SURFACES
    ),
    ('feedforward', 'length'): lambda v: control.feedforward_pressures(
        1.0, 0.0, 0.06, R, v, SURFACES
    ),
    ('pd', 'desired'): lambda v: control.IncrementalPD().step((v, 0.0), (0.0, 0.0), 0.1),
    ('pd', 'measured'): lambda v: control.IncrementalPD().step((1.0, 0.0), (0.0, v), 0.1),
    ('pd', 'dt'): lambda v: control.IncrementalPD().step((1.0, 0.0), (0.0, 0.0), v),
    ('bending_stiffness', 'radius'): lambda v: stiffness.bending_stiffness(v, 10.0, 2.0),
    ('bending_stiffness', 'curvature'): lambda v: stiffness.bending_stiffness(R, 10.0, v),
    ('second_moment_solid', 'radius'): stiffness.second_moment_solid,
    ('elastic_modulus', 'second_moment'): lambda v: stiffness.elastic_modulus(0.06, v),
    ('skin_stretch', 'radius'): lambda v: geometry.SkinStretch().delta(v),
    ('radius_from_horizontal', 'horizontal_lengths'): lambda v: geometry.radius_from_horizontal(
        [0.08, v], 0.0275, geometry.SkinStretch()
    ),
    ('pressure_for_force', 'length'): lambda v: SURFACES[0].pressure_for_force(5.0, v),
}
NON_FINITE_ONLY = {
    ('line_lengths', 'kappa_x'),
    ('line_lengths', 'kappa_y'),
    ('segment_transform', 'kappa_x'),
    ('feedforward', 'kappa_x'),
    ('pd', 'desired'),
    ('pd', 'measured'),
    ('estimate_curvature', 'lengths'),
    ('pressure_for_force', 'length'),
}


@given(st.sampled_from(sorted(SCALAR_CALLS)), bad_numbers)
def test_non_finite_argument_is_named(call, value):
    _, name = call
    with pytest.raises(ValueError, match=name):
        SCALAR_CALLS[call](value)


@given(st.sampled_from(sorted(set(SCALAR_CALLS) - NON_FINITE_ONLY)), not_positive)
def test_non_positive_radius_or_length_is_named(call, value):
    # Negative radius, zero length and the like.
    _, name = call
    with pytest.raises(ValueError, match=name):
        SCALAR_CALLS[call](value)


@given(st.integers(0, 8).filter(lambda n: n != 4), st.sampled_from(['lengths', 'rest_lengths']))
def test_wrong_length_vectors_are_named(size, name):
    good = list(kinematics.line_lengths(1.0, 0.0, L, R))
    args = {'lengths': good, 'rest_lengths': [L] * 4}
    args[name] = [L] * size
    with pytest.raises(ValueError, match=name):
        kinematics.estimate_curvature(args['lengths'], args['rest_lengths'], R)


@given(st.integers(0, 8).filter(lambda n: n != 4))
def test_wrong_length_eq1_inputs_are_named(size):
    with pytest.raises(ValueError, match='lengths'):
        kinematics.curvature_2019_eq1([L] * size, L, R)
    with pytest.raises(ValueError, match='lengths'):
        kinematics.to_2018_numbering([L] * size)
    with pytest.raises(ValueError, match='valid'):
        kinematics.estimate_curvature([L] * 4, [L] * 4, R, valid=[True] * size)


@given(st.integers(0, 6).filter(lambda n: n != 2), st.integers(0, 6).filter(lambda n: n != 4))
def test_wrong_length_pd_inputs_are_named(size2, size4):
    pd = control.IncrementalPD()
    with pytest.raises(ValueError, match='desired'):
        pd.step((1.0,) * size2, (0.0, 0.0), 0.1)
    with pytest.raises(ValueError, match='measured'):
        pd.step((1.0, 0.0), (0.0,) * size2, 0.1)
    with pytest.raises(ValueError, match='base'):
        pd.step((1.0, 0.0), (0.0, 0.0), 0.1, base=(0.0,) * size4)


@given(st.tuples(st.integers(1, 4), st.integers(2, 4)))
def test_two_dimensional_arrays_are_named(shape):
    with pytest.raises(ValueError, match='horizontal_lengths'):
        geometry.radius_from_horizontal(np.full(shape, 0.08), 0.0275, geometry.SkinStretch())
    with pytest.raises(ValueError, match='samples'):
        stiffness.sample_statistics(np.ones(shape))
    with pytest.raises(ValueError, match='lengths'):
        kinematics.estimate_curvature(np.full(shape, L), [L] * 4, R)


@given(st.integers(2, 10), st.integers(2, 10))
def test_mismatched_fit_samples_are_named(n, m):
    assume(n != m)
    with pytest.raises(ValueError, match='lengths and counts'):
        fit_sensor_calibration(np.linspace(0.09, 0.12, n), np.ones(m), gauge_length=0.08)
