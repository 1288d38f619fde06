"""Tier 2: the estimator node in this process, fed synthetic sensors/raw on a private domain."""

import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from std_msgs.msg import Float64MultiArray

from skin_estimation.estimator import Estimator
from skin_interfaces.msg import SegmentGeometry
from skin_interfaces.srv import LearnGeometry
from skin_model import defaults
from skin_model.geometry import horizontal_length
from skin_model.units import PSI
from skin_ros.arrays import ACTUATOR_LABEL, array_message
from skin_ros.names import CLOCK, DIAGNOSTICS, RobotNames, SegmentNames, SENSORS_RAW
from skin_ros.parameter_spec import ParameterError
from skin_ros.qos import LATCHED_QOS
from skin_testing.fixtures import open_ros, set_parameter

SKIN = defaults.paper_skin()
R = 0.0175
L = 0.100
ros = pytest.fixture(open_ros, name='ros')
SEG = SegmentNames('skin', 'seg0')
FAST = {'geometry_duration': 0.2, 'min_geometry_samples': 5}


def raw_message(lengths, label='sensor'):
    return array_message([cal.counts(x) if not math.isnan(x) else math.nan
                          for cal, x in zip(SKIN.sensors, lengths, strict=False)], label)


def rest_lengths(kx=0.0, ky=0.0):
    strains = (ky * R, kx * R, -ky * R, -kx * R)
    lh = horizontal_length(R, SKIN.tab_length, SKIN.stretch)
    # Compressed sensors are slack and keep their rest length (2018 §IV-C).
    return [L * (1.0 + max(s, 0.0)) for s in strains] + [lh, lh]


class Feed:
    """Publish synthetic raw samples at about 100 Hz and collect the estimator's outputs."""

    def __init__(self, ros, names=SEG):
        node = ros.helper
        self.ros = ros
        self.raw_pub = node.create_publisher(Float64MultiArray, names.sensors_raw, 10)
        self.curvature = []
        self.lengths = []
        self.geometry = []
        self.diagnostics = []
        node.create_subscription(Vector3Stamped, names.curvature, self.curvature.append,
                                 10)
        node.create_subscription(Float64MultiArray, names.sensors_length,
                                 self.lengths.append, 10)
        node.create_subscription(SegmentGeometry, names.geometry, self.geometry.append,
                                 LATCHED_QOS)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)

    def send(self, lengths, duration, label='sensor'):
        ticks = int(duration / 0.01)
        for _ in range(ticks):
            self.raw_pub.publish(raw_message(lengths, label))
            self.ros.spin_for(0.01)

    def until(self, lengths, condition, timeout):
        for _ in range(int(timeout / 0.01)):
            if condition():
                return True
            self.raw_pub.publish(raw_message(lengths))
            self.ros.spin_for(0.01)
        return condition()

    def estimator_status(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.startswith('estimator'):
                    return status
        return None


def test_parameters_are_validated_on_set(ros):
    node = ros.make(Estimator)
    for name, value, reason in [
        ('alpha', 0.0, 'alpha'),
        ('alpha', 1.5, 'alpha'),
        ('offset_mode', 'sideways', 'offset_mode: expected one of per_axis, magnitude'),
        ('stale_timeout', 0.0, 'stale_timeout'),
        ('stretch_threshold', 0.5, 'stretch_threshold'),
        ('min_geometry_samples', 0, 'min_geometry_samples'),
        ('rest_pressure', -5.0, 'rest_pressure'),
        ('config', '/tmp/other.yaml', 'read-only'),
        ('segment', 'seg1', 'read-only'),
    ]:
        result = set_parameter(node, name, value)
        assert not result.successful, (name, value)
        assert reason in result.reason, result.reason
    assert node.pipeline.alpha == 0.8  # nothing of a refused set was applied
    assert set_parameter(node, 'alpha', 0.5).successful
    assert node.pipeline.alpha == 0.5
    assert set_parameter(node, 'offset_mode', 'magnitude').successful
    assert node.pipeline.offset_mode == 'magnitude'


def test_alpha_zero_names_parameter_and_unit(ros):
    result = set_parameter(ros.make(Estimator), 'alpha', 0.0)
    assert result.reason == 'alpha must be > 0 (unitless): 0 would never take a new sample'


@pytest.mark.parametrize('params, error, match', [
    ({'offset_mode': 'both'}, ParameterError, 'offset_mode: expected one of per_axis, magnitude'),
    ({'alpha': 2.0}, ParameterError, r'alpha: must lie in \[0, 1\] unitless, got 2'),
    ({'segment': 'seg7'}, ValueError, "segment 'seg7' is not in <default> .segments: seg0"),
    ({'config': '/nonexistent/exp.yaml'}, ValueError, 'cannot read file'),
])
def test_bad_start_up_parameters_are_refused(ros, params, error, match):
    with pytest.raises(error, match=match):
        ros.make(Estimator, params)


def test_geometry_curvature_and_insane_readings(ros):
    node = ros.make(Estimator, FAST)
    feed = Feed(ros)
    assert feed.until(rest_lengths(), lambda: feed.geometry, 10.0), 'no geometry at start-up'
    geometry = feed.geometry[-1]
    assert geometry.radius == pytest.approx(R, abs=1e-6)
    assert geometry.length == pytest.approx(L, abs=1e-6)
    assert list(geometry.rest_lengths) == pytest.approx([L] * 4, abs=1e-6)
    # No offset configured: the skin's slack over l r of the measured geometry (docs/design.md §5).
    offset = SKIN.slack / (geometry.length * geometry.radius)
    assert geometry.curvature_offset == pytest.approx(offset, rel=1e-12)
    assert offset == pytest.approx(0.4, abs=1e-3)
    assert geometry.header.frame_id == SEG.frame

    # A bend about y stretches sensor 1: kappa_y = strain / r, plus the offset.
    feed.curvature.clear()
    feed.send(rest_lengths(ky=3.0), 0.3)
    assert feed.curvature, 'no curvature'
    last = feed.curvature[-1]
    assert last.vector.y == pytest.approx(3.0 + offset, abs=1e-6)
    assert last.vector.x == 0.0 and last.vector.z == 0.0
    assert last.header.frame_id == SEG.frame
    assert list(feed.lengths[-1].data)[:4] == pytest.approx(rest_lengths(ky=3.0)[:4], abs=1e-9)

    # Sensor 1 (the one that tells this bend) dies: kappa_y unobservable, nothing published.
    dead = rest_lengths(ky=3.0)
    dead[0] = math.nan
    feed.send(dead, 0.1)
    feed.curvature.clear()
    feed.diagnostics.clear()
    feed.send(dead, 1.3)
    assert feed.curvature == []
    status = feed.estimator_status()
    assert status is not None
    assert status.level == b'\x02'
    assert 'kappa_y unobservable' in status.message and 'v1: no reading' in status.message
    assert math.isnan(feed.lengths[-1].data[0])
    # The offset in use and where it comes from, and the smallest bend an axis shows with it.
    from skin_ros.diagnostics import status_values
    values = status_values(status)
    assert float(values['curvature_offset_per_m']) == pytest.approx(offset, rel=1e-6)
    assert values['offset_source'] == 'slack'
    assert float(values['smallest_bend_per_m']) == pytest.approx(offset + 0.0015 / R, rel=1e-6)

    # A malformed sample is refused whole; a good one brings curvature back.
    feed.curvature.clear()
    feed.send(rest_lengths(ky=3.0), 0.05, label='actuator')
    assert feed.curvature == []
    assert 'layout label' in node._bad_input
    assert feed.until(rest_lengths(ky=3.0), lambda: feed.curvature, 1.0)


def test_stale_readings_stop_curvature_and_say_so(ros):
    ros.make(Estimator, {**FAST, 'stale_timeout': 0.2})
    feed = Feed(ros)
    assert feed.until(rest_lengths(), lambda: feed.geometry, 10.0)
    feed.send(rest_lengths(), 0.2)
    feed.diagnostics.clear()

    # No raw at all: after stale_timeout the diagnostics say why curvature stopped.
    def stale_reported():
        status = feed.estimator_status()
        return status is not None and 'stale' in status.message

    assert ros.spin_until(stale_reported, 3.0)
    # Raw samples still queued when the sending stopped may give curvatures until then (on a
    # loaded machine they did): from the stale report on there are none.
    heard = len(feed.curvature)
    status = feed.estimator_status()
    assert status.message.startswith(f'no curvature: stale: no {SENSORS_RAW} for ')
    assert 'stale_timeout 0.2 s' in status.message
    ros.spin_for(0.5)  # more than two stale_timeouts: nothing may come
    assert len(feed.curvature) == heard


def test_learn_geometry_service(ros):
    ros.make(Estimator, FAST)
    feed = Feed(ros)
    assert feed.until(rest_lengths(), lambda: feed.geometry, 10.0)
    client = ros.helper.create_client(LearnGeometry, SEG.learn_geometry)
    assert ros.spin_until(client.service_is_ready, 5.0)

    def call(duration, lengths):
        future = client.call_async(LearnGeometry.Request(duration=duration))
        assert feed.until(lengths, future.done, 5.0), 'learn_geometry did not answer'
        return future.result()

    for bad in (-1.0, math.nan, 1e3):
        response = call(bad, rest_lengths())
        assert not response.success
        assert 'duration must lie in [0, 60] s' in response.message

    longer = rest_lengths()
    longer[:4] = [0.102, 0.101, 0.103, 0.100]
    response = call(0.3, longer)
    assert response.success, response.message
    assert response.length == pytest.approx(0.1015, abs=2e-4)
    assert list(response.rest_lengths) == pytest.approx(longer[:4], abs=5e-4)
    assert response.radius == pytest.approx(R, abs=1e-6)
    assert ros.spin_until(lambda: feed.geometry[-1].length == response.length, 2.0)

    # A horizontal sensor out of range: too few sane samples, the old geometry stands.
    broken = rest_lengths()
    broken[5] = 0.2
    response = call(0.0, broken)
    assert not response.success
    assert 'h2' in response.message and 'above the calibrated range' in response.message
    assert 'previous one stands' in response.message


def test_measured_pressures_are_taken_only_while_measuring(ros):
    """pressure/measured: subscribed while a rest measurement runs or waits, and only then."""
    from skin_estimation.estimator import PRESSURE_WAIT
    node = ros.make(Estimator, FAST)
    feed = Feed(ros)
    topic = SEG.pressure_measured
    pressures = ros.helper.create_publisher(Float64MultiArray, topic, 10)
    client = ros.helper.create_client(LearnGeometry, SEG.learn_geometry)

    def own():
        return [s for s in node.subscriptions if s.topic_name == topic]

    assert len(own()) == 1, 'the start-up measurement is to come'
    assert feed.until(rest_lengths(), lambda: feed.geometry, 10.0)
    assert own() == [], 'still taking pressures with the geometry measured'
    assert ros.spin_until(lambda: pressures.get_subscription_count() == 0, 5.0)
    assert ros.spin_until(client.service_is_ready, 5.0)

    def call(pressure, condition=None):
        """learn_geometry while the rest lengths and ``pressure`` (Pa, or None) are fed."""
        future = client.call_async(LearnGeometry.Request(duration=0.3))
        for _ in range(500):
            if future.done():
                break
            if condition is not None and condition():
                return future
            feed.raw_pub.publish(raw_message(rest_lengths()))
            if pressure is not None:
                pressures.publish(array_message([0.0, 0.0, pressure, 0.0], ACTUATOR_LABEL))
            ros.spin_for(0.01)
        return future

    # Asked for, the window waits for the new subscription's first sample: an actuated segment
    # fails it however late the subscription matched.
    waiting = call(None, lambda: ros.spin_for(0.5) or True)
    assert len(own()) == 1 and node.measurements.running is None, 'began without pressures'
    started = False
    for _ in range(500):
        if waiting.done():
            break
        feed.raw_pub.publish(raw_message(rest_lengths()))
        pressures.publish(array_message([0.0, 0.0, 5.0 * PSI, 0.0], ACTUATOR_LABEL))
        ros.spin_for(0.01)
        started = started or node.measurements.running is not None
    assert waiting.done() and started
    response = waiting.result()
    assert not response.success
    assert 'actuator 3 measured 5.00 psi' in response.message, response.message
    assert own() == []

    response = call(0.0).result()
    assert response.success, response.message
    assert own() == []

    # No driver's pressures at all: measured after PRESSURE_WAIT, as without the check.
    began = time.monotonic()
    response = call(None).result()
    assert response.success, response.message
    assert time.monotonic() - began >= PRESSURE_WAIT
    assert own() == []


def test_namespace_gives_relative_names_and_the_segment(ros, tmp_path):
    config = tmp_path / 'two.yaml'
    config.write_text(
        'robot: arm\nsegments:\n'
        '  - {name: seg0, skin: paper_2019, material: dragon_skin_10_slow}\n'
        '  - {name: seg1, skin: paper_2019, material: smooth_sil_935}\n'
    )
    arm = RobotNames('arm')
    node = ros.make(Estimator, {'config': str(config), **FAST},
                    namespace=arm.segment('seg1').namespace)
    assert node.segment.spec.name == 'seg1'
    assert node.segment.spec.material.name == 'smooth_sil_935'
    feed = Feed(ros, arm.segment('seg1'))
    assert feed.until(rest_lengths(), lambda: feed.geometry, 10.0)
    assert feed.geometry[-1].header.frame_id == arm.segment('seg1').frame
    # Outside a namespace, absolute names of the configured robot and segment.
    other = ros.make(Estimator, {'config': str(config), 'segment': 'seg0'})
    assert other.segment.prefix == f'{arm.segment("seg0").namespace}/'


def test_on_sim_time_samples_wait_for_the_clock(ros):
    from rosgraph_msgs.msg import Clock

    from skin_ros.diagnostics import status_values

    node = ros.make(Estimator, {**FAST, 'use_sim_time': True})
    feed = Feed(ros)
    feed.send(rest_lengths(), 0.5)
    assert feed.lengths == [] and node._waiting_for_clock > 0  # no time: nothing estimated
    assert ros.spin_until(lambda: (s := feed.estimator_status()) is not None
                          and f'waiting for {CLOCK}' in s.message, 3.0)
    assert int(status_values(feed.estimator_status())['samples_before_clock']) > 0
    clock = ros.helper.create_publisher(Clock, CLOCK, 10)
    clock.publish(Clock(clock=Time(sec=100)))
    assert feed.until(rest_lengths(), lambda: len(feed.lengths) > 5, 5.0)
    assert node.sample_time.now().nanoseconds >= 100 * 10**9
