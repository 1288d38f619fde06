import dataclasses
import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.estimation import (
    check_reading,
    GeometryError,
    RestSampler,
    SegmentEstimator,
)
from skin_model.geometry import horizontal_length, RestGeometry
from skin_model.units import PSI

R = 0.0175  # m, 2019 §III
L = 0.100  # m
SKIN = defaults.paper_skin()
#: 2019 §V-A: each vertical sensor's own rest length.
REST = (0.1004, 0.1033, 0.1017, 0.0984)


def counts_for(lengths):
    """IC of the six sensors at ``lengths`` (m), through the nominal calibration."""
    return [cal.counts(length) for cal, length in zip(SKIN.sensors, lengths, strict=True)]


def bent_lengths(kx, ky, rest=REST, radius=R, slack=0.0):
    """Vertical lengths of a bend (2019 Eq 1 solved for l), each against its own rest length.

    An elongating sensor first takes up ``slack`` (m) of fabric (the origin of 2018 Eq 5's offset);
    a compressed one is slack and buckles, reading its rest length.
    """
    strains = (ky * radius, kx * radius, -ky * radius, -kx * radius)
    out = []
    for r, s in zip(rest, strains, strict=True):
        out.append(r + max(0.0, r * s - slack) if s > 0 else r)
    return out


def horizontals(radius=R):
    lh = horizontal_length(radius, SKIN.tab_length, SKIN.stretch)
    return [lh, lh]


def estimator_with_geometry(**kwargs):
    est = SegmentEstimator(SKIN, curvature_offset=1.5, **kwargs)
    est.geometry = RestGeometry(radius=R, length=float(np.mean(REST)), rest_lengths=REST)
    return est


def test_counts_become_lengths_through_the_calibration():
    est = SegmentEstimator(SKIN, curvature_offset=1.5)
    lengths = [*REST, *horizontals()]
    out = est.update(counts_for(lengths), 0.0)
    assert out.lengths == pytest.approx(lengths, abs=1e-12)
    assert out.all_sane and out.problems == ()
    # By hand for v1: IC = a0 l + a1 inverted.
    cal = SKIN.sensors[0]
    assert out.lengths[0] == pytest.approx((cal.counts(REST[0]) - cal.a1) / cal.a0, abs=1e-15)


def test_filter_is_2019_exponential_filter_per_channel():
    est = SegmentEstimator(SKIN, curvature_offset=1.5, alpha=0.8)
    first = [*REST, *horizontals()]
    second = [x + 0.002 for x in first]
    est.update(counts_for(first), 0.00)
    out = est.update(counts_for(second), 0.01)
    expected = [0.8 * b + 0.2 * a for a, b in zip(first, second, strict=True)]
    assert out.lengths == pytest.approx(expected, abs=1e-12)


def test_no_curvature_until_geometry_exists():
    est = SegmentEstimator(SKIN, curvature_offset=1.5)
    out = est.update(counts_for([*REST, *horizontals()]), 0.0)
    assert out.curvature is None
    assert 'geometry' in out.reason


@pytest.mark.parametrize('kx, ky', [(3.0, 0.0), (-2.5, 0.0), (0.0, 4.0), (0.0, -3.0), (2.0, -2.0)])
def test_single_sensor_bend_with_slack_is_corrected_by_the_offset(kx, ky):
    # The paper's 1.5 1/m offset as a fabric slack on a 100 mm x 17.5 mm segment (2019 §V-A):
    # each stretched sensor is short by the slack, so per axis the offset restores it.
    slack = 1.5 * np.mean(REST) * R
    est = estimator_with_geometry()
    lengths = bent_lengths(kx, ky, slack=slack)
    out = est.update(counts_for([*lengths, *horizontals()]), 0.0)
    assert out.curvature is not None, out.reason
    # The stretched sensor's strain is taken against its own rest length (2019 §V-A): sensor 2
    # for kappa_x > 0, 4 for kappa_x < 0, 1 for kappa_y > 0, 3 for kappa_y < 0.
    rest_x = REST[1] if kx > 0 else REST[3]
    rest_y = REST[0] if ky > 0 else REST[2]
    for got, want, rest in zip(out.curvature, (kx, ky), (rest_x, rest_y), strict=True):
        if want == 0.0:
            assert got == 0.0
        else:
            residual = 1.5 - slack / (rest * R)  # the slack is a little more or less than e
            assert got == pytest.approx(want + math.copysign(1.0, want) * residual, abs=1e-9)
            assert abs(got - want) < 0.1


def test_offset_is_not_added_to_a_pair_difference():
    # Both x sensors stretched by an axial strain: 2018 Eq 1 cancels the slack, no offset.
    est = estimator_with_geometry()
    axial = 0.05
    lengths = [r * (1.0 + axial + s) for r, s in zip(REST, (0.0, 2.0 * R, 0.0, -2.0 * R),
                                                          strict=True)]
    out = est.update(counts_for([*lengths, *horizontals()]), 0.0)
    assert out.methods[0] == 'pair'
    assert out.curvature[0] == pytest.approx(2.0, abs=1e-9)


def test_magnitude_mode_is_2018_eq5():
    est = estimator_with_geometry(offset_mode='magnitude')
    kx, ky = 3.0, -4.0
    lengths = bent_lengths(kx, ky, rest=(L,) * 4)
    est.geometry = RestGeometry(radius=R, length=L, rest_lengths=(L,) * 4)
    out = est.update(counts_for([*lengths, *horizontals()]), 0.0)
    # kappa = |k| + e along the same direction.
    assert math.hypot(*out.curvature) == pytest.approx(5.0 + 1.5, abs=1e-9)
    assert out.curvature[0] / out.curvature[1] == pytest.approx(kx / ky, abs=1e-12)


def test_rest_reads_zero_and_gets_no_offset():
    out = estimator_with_geometry().update(counts_for([*REST, *horizontals()]), 0.0)
    assert out.curvature == (0.0, 0.0)
    assert out.methods == ('rest', 'rest')


def test_sensor_radius_includes_the_standoff():
    skin = dataclasses.replace(SKIN, sensor_standoff=0.002)
    est = SegmentEstimator(skin, curvature_offset=0.0)
    est.geometry = RestGeometry(radius=R, length=L, rest_lengths=(L,) * 4)
    assert est.sensor_radius == pytest.approx(R + 0.002)
    lengths = bent_lengths(2.0, 0.0, rest=(L,) * 4, radius=R + 0.002)
    out = est.update(counts_for([*lengths, *horizontals()]), 0.0)
    assert out.curvature[0] == pytest.approx(2.0, abs=1e-9)


def test_dead_sensor_is_not_used_where_its_partner_tells_the_bend():
    est = estimator_with_geometry(offset_mode='per_axis')
    # kappa_x < 0 stretches sensor 4; sensor 2 (compressed) dead does not matter.
    lengths = bent_lengths(-3.0, 0.0)
    counts = counts_for([*lengths, *horizontals()])
    counts[1] = math.nan
    out = est.update(counts, 0.0)
    assert out.curvature is not None, out.reason
    assert out.curvature[0] == pytest.approx(-3.0 - 1.5, abs=1e-9)
    assert out.methods[0] == 'sensor 4'
    assert not out.sensors[1].sane and 'v2' in out.sensors[1].problem
    assert math.isnan(out.lengths[1])


def test_dead_sensor_where_it_is_needed_gives_no_curvature_and_says_why():
    est = estimator_with_geometry()
    # kappa_x > 0 would stretch sensor 2, which is dead; sensor 4 is compressed: unobservable.
    lengths = bent_lengths(3.0, 0.0)
    counts = counts_for([*lengths, *horizontals()])
    counts[1] = math.nan
    out = est.update(counts, 0.0)
    assert out.curvature is None
    assert 'kappa_x unobservable' in out.reason
    assert 'v2: no reading' in out.reason


def test_out_of_range_reading_restarts_its_filter():
    est = estimator_with_geometry()
    base = [*REST, *horizontals()]
    est.update(counts_for(base), 0.00)
    too_long = list(base)
    too_long[0] = SKIN.sensors[0].linear_max + 0.001
    out = est.update(counts_for(too_long), 0.01)
    assert not out.sensors[0].sane
    assert 'above the calibrated range' in out.sensors[0].problem
    assert 'mm' in out.sensors[0].problem
    back = list(base)
    back[0] = REST[0] + 0.004
    out = est.update(counts_for(back), 0.02)
    # The returning sample passes unfiltered: nothing from before the gap is blended in.
    assert out.lengths[0] == pytest.approx(back[0], abs=1e-12)
    # The other channels kept filtering.
    assert out.lengths[1] == pytest.approx(REST[1], abs=1e-12)


def test_stale_gap_restarts_every_filter():
    est = estimator_with_geometry(stale_timeout=0.5)
    base = [*REST, *horizontals()]
    est.update(counts_for(base), 0.0)
    assert not est.is_stale(0.4)
    assert est.is_stale(0.6)
    assert 'stale' in est.stale_reason(0.6) and '0.5 s' in est.stale_reason(0.6)
    moved = [x + 0.001 for x in base]
    out = est.update(counts_for(moved), 0.7)
    assert out.lengths == pytest.approx(moved, abs=1e-12)


def test_check_reading_names_sensor_and_unit():
    cal = SKIN.sensors[3]
    assert check_reading(cal, 'v4', cal.counts(0.100)) == (pytest.approx(0.100), '')
    length, problem = check_reading(cal, 'v4', cal.counts(0.080))
    assert length == pytest.approx(0.080)
    assert problem.startswith('v4: 80.0 mm is below the calibrated range [88.0,')
    assert problem.endswith('mm (slack)')
    # 0 IC, a board with a broken lead, is shorter than the unstretched gauge: not slack.
    assert check_reading(cal, 'v4', 0.0)[1].endswith('mm (dead or disconnected?)')
    assert check_reading(cal, 'v4', math.nan)[1] == 'v4: no reading (nan IC)'


def test_the_offset_is_derived_from_the_slack_and_the_learned_geometry():
    # No offset configured: each geometry set gives slack / (l r) of that geometry (docs/design.md
    # §5), so a bend read through the skin's slack comes out right on any segment.
    est = SegmentEstimator(SKIN)
    assert est.curvature_offset is None and est.offset_source == 'slack'
    for radius, length in ((0.0175, 0.100), (0.016, 0.095), (0.0225, 0.115)):
        rest = (length,) * 4
        est.geometry = RestGeometry(radius=radius, length=length, rest_lengths=rest)
        assert est.curvature_offset == pytest.approx(SKIN.slack / (length * radius), rel=1e-12)
        lengths = bent_lengths(2.0, 0.0, rest=rest, radius=radius, slack=SKIN.slack)
        est.reset()  # another segment: no filtered length of the last one blended in
        out = est.update(counts_for([*lengths, *horizontals(radius)]), 0.0)
        assert out.methods[0] == 'sensor 2'
        assert out.curvature[0] == pytest.approx(2.0, abs=1e-9)
    est.geometry = None
    assert est.curvature_offset is None and est.smallest_bend is None


def test_a_configured_offset_overrides_the_slack():
    est = SegmentEstimator(SKIN, curvature_offset=1.5)
    assert est.curvature_offset == 1.5 and est.offset_source == 'configured'
    est.geometry = RestGeometry(radius=0.015, length=0.08, rest_lengths=(0.08,) * 4)
    assert est.curvature_offset == 1.5
    # The smallest bend an axis shows: the offset plus the stretch threshold over r.
    assert est.smallest_bend == pytest.approx(1.5 + est.stretch_threshold / 0.015)


def test_the_offset_follows_the_sensor_radius():
    # The strain is divided by the sensor line's radius, so the slack is too.
    skin = dataclasses.replace(SKIN, sensor_standoff=0.002)
    est = SegmentEstimator(skin)
    est.geometry = RestGeometry(radius=R, length=L, rest_lengths=(L,) * 4)
    assert est.curvature_offset == pytest.approx(skin.slack / (L * (R + 0.002)), rel=1e-12)


def test_estimator_rejects_bad_settings_and_input():
    with pytest.raises(ValueError, match=r'alpha.*unitless'):
        SegmentEstimator(SKIN, 1.5, alpha=0.0)
    with pytest.raises(ValueError, match=r'alpha must lie in \[0, 1\]'):
        SegmentEstimator(SKIN, 1.5, alpha=1.2)
    with pytest.raises(ValueError, match='offset_mode must be one of per_axis, magnitude'):
        SegmentEstimator(SKIN, 1.5, offset_mode='both')
    with pytest.raises(ValueError, match=r'stale_timeout must be > 0 s'):
        SegmentEstimator(SKIN, 1.5, stale_timeout=0.0)
    with pytest.raises(ValueError, match=r'stretch_threshold.*strain'):
        SegmentEstimator(SKIN, 1.5, stretch_threshold=-0.1)
    with pytest.raises(ValueError, match=r'curvature_offset.*1/m'):
        SegmentEstimator(SKIN, math.nan)
    est = SegmentEstimator(SKIN, 1.5)
    with pytest.raises(ValueError, match=r'sensors/raw must have 6 values .* in IC, got 4'):
        est.update([1.0, 2.0, 3.0, 4.0], 0.0)
    with pytest.raises(ValueError, match=r'stamp.* s'):
        est.update(counts_for([*REST, *horizontals()]), math.nan)


@pytest.mark.parametrize(('geometry', 'message'), [
    (RestGeometry(R, L, (L, 0.0, L, L)), r'rest_lengths\[1\] must be > 0 m'),
    (RestGeometry(R, L, (L, L, math.nan, L)), r'rest_lengths\[2\] must be finite \(in m\)'),
    (RestGeometry(R, L, (L, L, L)), r'rest_lengths must have 4 values in m, got 3'),
    (RestGeometry(-0.5, L, (L,) * 4), r'sensor_radius must be > 0 m'),
])
def test_a_bad_geometry_is_refused_when_it_is_set(geometry, message):
    # Checked once, where it enters: the per-sample curvature checks nothing.
    est = SegmentEstimator(SKIN, 1.5)
    with pytest.raises(ValueError, match=message):
        est.geometry = geometry
    assert est.geometry is None


def test_changing_alpha_restarts_the_filter():
    est = SegmentEstimator(SKIN, 1.5, alpha=0.8)
    base = [*REST, *horizontals()]
    est.update(counts_for(base), 0.0)
    est.alpha = 0.5
    moved = [x + 0.001 for x in base]
    assert est.update(counts_for(moved), 0.01).lengths == pytest.approx(moved, abs=1e-12)
    assert est.alpha == 0.5


# --- geometry ---------------------------------------------------------------------------------


def rest_samples(sampler, est, lengths, start, count, rate=100.0, rng=None, noise=0.0):
    for i in range(count):
        values = list(lengths)
        if rng is not None:
            values = [v + rng.normal(0.0, noise) for v in values]
        sampler.add(est.update(counts_for(values), start + i / rate))


@pytest.mark.parametrize('diameter', [0.035, 0.040, 0.045])
@pytest.mark.parametrize('length', [0.090, 0.100, 0.120])
def test_rest_sampler_measures_2019_eq4_radius_and_mean_length(diameter, length):
    radius = diameter / 2.0
    rest = (length + 0.0004, length + 0.0033 * length / 0.1, length + 0.0017, length - 0.0016)
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=1.0, started_at=0.0)
    rng = np.random.default_rng(7)
    # Sensor noise of a few IC is ~0.03 mm: the filtered mean is far better than 0.1 mm.
    rest_samples(sampler, est, [*rest, *horizontals(radius)], 0.0, 100, rng=rng, noise=3e-5)
    assert sampler.done(1.0)
    geometry = sampler.result()
    assert geometry.radius == pytest.approx(radius, abs=0.05e-3)
    assert geometry.length == pytest.approx(float(np.mean(rest)), abs=0.05e-3)
    assert geometry.rest_lengths == pytest.approx(rest, abs=0.05e-3)


def test_rest_sampler_ignores_samples_before_its_window():
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=0.5, started_at=1.0, min_samples=5)
    rest_samples(sampler, est, [x + 0.003 for x in REST] + horizontals(), 0.0, 50)
    assert sampler.total == 0
    rest_samples(sampler, est, [*REST, *horizontals()], 1.0, 50)
    assert sampler.result().rest_lengths == pytest.approx(REST, abs=1e-6)


def test_rest_sampler_fails_with_too_few_sane_samples():
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=1.0, started_at=0.0, min_samples=10)
    dead = [*REST, *horizontals()]
    rest_samples(sampler, est, dead, 0.0, 5)
    lengths = list(dead)
    lengths[4] = SKIN.sensors[4].linear_min - 0.002
    rest_samples(sampler, est, lengths, 0.05, 5)
    with pytest.raises(GeometryError, match=r'only 5 of 10 samples .*\(need 10\).*h1: .* below'):
        sampler.result()


def test_rest_sampler_fails_when_most_samples_are_insane():
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=1.0, started_at=0.0, min_samples=10)
    rest_samples(sampler, est, [*REST, *horizontals()], 0.0, 20)
    counts = counts_for([*REST, *horizontals()])
    counts[2] = math.nan
    for i in range(30):
        sampler.add(est.update(counts, 0.2 + i / 100))
    with pytest.raises(GeometryError, match=r'only 20 of 50 .* v3: no reading'):
        sampler.result()


def test_rest_sampler_refuses_a_moving_segment():
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=1.0, started_at=0.0)
    for i in range(100):
        lengths = bent_lengths(0.0, 3.0 * i / 100)  # bending up while measuring
        sampler.add(est.update(counts_for([*lengths, *horizontals()]), i / 100))
    with pytest.raises(GeometryError, match=r'not at rest: v1 varied by .* mm'):
        sampler.result()


def test_rest_sampler_refuses_an_actuated_segment():
    est = SegmentEstimator(SKIN, 1.5)
    sampler = RestSampler(SKIN, duration=1.0, started_at=0.0)
    rest_samples(sampler, est, [*REST, *horizontals()], 0.0, 100)
    sampler.add_pressures([0.0, 0.1 * PSI, 0.0, 0.0])
    sampler.result()  # a regulator's zero noise is still at rest
    sampler.add_pressures([0.0, 0.0, 5.0 * PSI, 0.0])
    with pytest.raises(GeometryError, match=r'actuator 3 measured 5.00 psi .* unactuated'):
        sampler.result()


def test_rest_sampler_rejects_bad_settings():
    with pytest.raises(ValueError, match=r'duration must be > 0 s'):
        RestSampler(SKIN, duration=0.0, started_at=0.0)
    with pytest.raises(ValueError, match=r'min_samples must be an integer >= 1'):
        RestSampler(SKIN, duration=1.0, started_at=0.0, min_samples=0)
    with pytest.raises(ValueError, match=r'rest_pressure must be >= 0 Pa'):
        RestSampler(SKIN, duration=1.0, started_at=0.0, rest_pressure=-1.0)
