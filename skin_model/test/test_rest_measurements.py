"""RestMeasurements: the estimator's start-up and requested geometry measurements, without ROS."""

import math

import pytest

from skin_model import defaults
from skin_model.estimation import RestMeasurements, SegmentEstimator
from skin_model.geometry import horizontal_length
from skin_model.units import PSI

R = 0.0175
SKIN = defaults.paper_skin()
REST = (0.1004, 0.1033, 0.1017, 0.0984)
LH = horizontal_length(R, SKIN.tab_length, SKIN.stretch)
AT_REST = [cal.counts(x) for cal, x in zip(SKIN.sensors, [*REST, LH, LH], strict=True)]


def feed(pipeline, measurements, counts, start, count, rate=100.0):
    """Feed ``count`` samples from ``start`` s; return the outcomes and the time reached."""
    outcomes = []
    t = start
    for index in range(count):
        t = start + index / rate
        estimate = pipeline.update(counts, t)
        outcome = measurements.sample(pipeline, estimate, t)
        if outcome is not None:
            outcomes.append((t, outcome))
    return outcomes, t


def test_the_first_sane_sample_opens_the_start_up_window_and_the_geometry_is_set():
    pipeline = SegmentEstimator(SKIN)
    measurements = RestMeasurements(SKIN, duration=0.5, min_samples=10)
    outcomes, _ = feed(pipeline, measurements, AT_REST, 2.0, 100)
    assert len(outcomes) == 1
    t, outcome = outcomes[0]
    # Opened at 2.00 s by the first sample, closed by the first at or past 2.50 s.
    assert t == pytest.approx(2.5)
    assert outcome.automatic and outcome.error is None
    assert outcome.geometry.rest_lengths == pytest.approx(REST, abs=1e-9)
    assert pipeline.geometry is outcome.geometry
    assert measurements.running is None


def test_an_insane_start_waits_and_a_failed_start_up_measurement_begins_again():
    pipeline = SegmentEstimator(SKIN)
    measurements = RestMeasurements(SKIN, duration=0.2, min_samples=5)
    dead = [math.nan, *AT_REST[1:]]
    outcomes, t = feed(pipeline, measurements, dead, 0.0, 10)
    assert outcomes == [] and measurements.running is None  # never opened: nothing sane
    feed(pipeline, measurements, AT_REST, t + 0.01, 1)
    measurements.pressures([0.0, 0.0, 3.0 * PSI, 0.0])  # an actuator pressurised meanwhile
    outcomes, t = feed(pipeline, measurements, AT_REST, t + 0.02, 30)
    assert len(outcomes) == 1 and outcomes[0][1].geometry is None
    assert 'actuator 3' in str(outcomes[0][1].error) and pipeline.geometry is None
    # The next sane sample begins the start-up measurement again, and this time it holds.
    outcomes, _ = feed(pipeline, measurements, AT_REST, t + 0.01, 40)
    assert len(outcomes) == 1 and outcomes[0][1].geometry is not None


def test_a_requested_measurement_uses_its_own_window_and_one_runs_at_a_time():
    pipeline = SegmentEstimator(SKIN)
    measurements = RestMeasurements(SKIN, duration=0.2, min_samples=5)
    feed(pipeline, measurements, AT_REST, 0.0, 30)
    assert pipeline.geometry is not None and measurements.running is None
    measurements.begin(1.0, duration=0.5)
    with pytest.raises(RuntimeError, match='one at a time'):
        measurements.begin(1.0)
    assert not measurements.automatic
    outcomes, _ = feed(pipeline, measurements, AT_REST, 1.0, 80)
    assert [round(t, 2) for t, _ in outcomes] == [1.5]
    assert not outcomes[0][1].automatic


def test_a_window_no_sample_closes_expires_after_the_stale_timeout():
    pipeline = SegmentEstimator(SKIN)
    measurements = RestMeasurements(SKIN, duration=0.2, min_samples=5)
    feed(pipeline, measurements, AT_REST, 0.0, 10)  # 0.09 s of the 0.2 s window
    assert measurements.expire(pipeline, 0.6, stale_timeout=0.5) is None
    outcome = measurements.expire(pipeline, 0.71, stale_timeout=0.5)
    assert outcome is not None and outcome.geometry is not None  # 9 sane samples, 5 needed
    assert measurements.running is None


def test_settings_apply_from_the_next_measurement():
    measurements = RestMeasurements(SKIN)
    measurements.duration = 3.0
    assert measurements.begin(0.0).duration == 3.0
    with pytest.raises(ValueError, match='duration'):
        RestMeasurements(SKIN, duration=0.0)
    with pytest.raises(RuntimeError, match='no rest measurement'):
        RestMeasurements(SKIN).finish()
