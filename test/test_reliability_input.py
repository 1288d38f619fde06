"""
Reliability, bad input at every boundary: each node in this process takes seeded random bad input.

Every subscribed topic of every node gets messages of the wrong length or layout, NaN, inf and
huge values; the services and the action get requests with invalid fields; every declared
parameter is set at run time to a wrong type, NaN, inf and out-of-range values; experiment files
are corrupted at random. Each bad input must be refused naming its field in the log (/rosout) and
on /diagnostics, the node must keep running (and still take good input), and no pressure may
leave [0, max_pressure]: on pressure/command of the commanding nodes, and on pressure/applied and
the plant's truth for the driver. The seed of each row is printed and in docs/reliability.md;
SKIN_RELIABILITY_SEED replays another.
"""

from __future__ import annotations

import math
import os
import random
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
import pytest
from rcl_interfaces.msg import Log
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

from skin_bag.recorder import Recorder
from skin_control.controller import Controller
from skin_control.reference import Reference
from skin_control.tip import Tip
from skin_driver.driver import Driver
from skin_estimation.estimator import Estimator
from skin_estimation.learner import Learner
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_interfaces.srv import ClaimActuation, LearnGeometry
from skin_model import defaults
from skin_model.config import load_experiment
from skin_ros.arrays import array_message, nanoseconds_of
from skin_ros.diagnostics import DiagnosticsPublisher
from skin_ros.messages import curvature_message
from skin_ros.names import (
    CLAIM,
    CONTROLLER_ENABLE,
    CURVATURE,
    CURVATURE_REFERENCE,
    DIAGNOSTICS,
    GEOMETRY,
    LEARN_GEOMETRY,
    MODEL,
    PRESSURE_COMMAND,
    PRESSURE_MEASURED,
    RobotNames,
    ROSOUT,
    SENSORS_RAW,
    TIP_TARGET,
)
from skin_ros.parameter_spec import fields as declared_fields
from skin_ros.qos import LATCHED_QOS
from skin_ros.runner import CONFIGURATION_ERRORS
from skin_testing.fixtures import open_ros, StandInDriver
from skin_viz.viz import Viz

ros = pytest.fixture(open_ros, name='ros')
SEED = int(os.environ.get('SKIN_RELIABILITY_SEED', '14'))
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
R, L = 0.0175, 0.100
MAX = defaults.MAX_PRESSURE
CASES = 12  # random bad messages per topic
NOT_FINITE = (math.nan, math.inf, -math.inf)
HUGE = (1e308, -1e308, 1e6, -1e6)


# --- bad messages -------------------------------------------------------------------------------
def array(values, label):
    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    msg.data = [float(v) for v in values]
    return msg


def bad_array(rng: random.Random, label: str, size: int, good: float) -> tuple[str, object]:
    """A Float64MultiArray of the wrong size (up to a million values) or layout label."""
    kind = rng.choice(['size', 'size', 'huge', 'label'])
    if kind == 'label':
        wrong = rng.choice(['', 'x' * 5000, 'sensor' if label == 'actuator' else 'actuator'])
        msg = array([good] * size, label)
        msg.layout.dim[0].label = wrong or 'nope'
        return f'layout label {wrong[:12]!r}', msg
    count = 1_000_000 if kind == 'huge' else rng.choice(
        [n for n in (0, 1, size - 1, size + 1, 2 * size) if n != size])
    values = [rng.choice([good, *NOT_FINITE, *HUGE]) for _ in range(min(count, 16))]
    return f'{count} values', array(values + [good] * (count - len(values)), label)


def bad_command(rng: random.Random) -> tuple[str, object]:
    """pressure/command: wrong size or label, or a value NaN, inf, negative or above the limit."""
    if rng.random() < 0.4:
        return bad_array(rng, 'actuator', 4, 1000.0)
    values = [rng.uniform(0.0, MAX) for _ in range(4)]
    index = rng.randrange(4)
    values[index] = rng.choice([*NOT_FINITE, 1e308, -1e308, -1.0, MAX * 1.001, 1e9])
    return f'[{index}] = {values[index]:g}', array(values, 'actuator')


def vector(kx, ky):
    return curvature_message(Time(), SEG.frame, (kx, ky))


def bad_curvature(rng: random.Random) -> tuple[str, object]:
    """A Vector3Stamped curvature that is not finite, or bends tighter than 1/r (huge)."""
    values = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)]
    index = rng.randrange(2)
    values[index] = rng.choice([*NOT_FINITE, *HUGE, 1.01 / R, -2.0 / R])
    return f'({values[0]:g}, {values[1]:g}) 1/m', vector(*values)


def model(radius=R, length=L, stiffness=0.065):
    return SegmentModel(radius=radius, length=length, rest_lengths=[length] * 4,
                        bending_stiffness=stiffness)


def bad_model(rng: random.Random) -> tuple[str, object]:
    """A SegmentModel whose radius, length or bending stiffness is not finite or not > 0."""
    field = rng.choice(['radius', 'length', 'bending_stiffness'])
    value = rng.choice([*NOT_FINITE, 0.0, -1.0, -1e308])
    msg = model()
    setattr(msg, field, value)
    return f'{field} = {value:g}', msg


def geometry(radius=R, length=L):
    return SegmentGeometry(radius=radius, length=length, rest_lengths=[length] * 4,
                           curvature_offset=0.4)


def bad_geometry(rng: random.Random) -> tuple[str, object]:
    """A SegmentGeometry: radius or length not > 0, or an offset or rest length not finite."""
    field = rng.choice(['radius', 'length', 'curvature_offset', 'rest_lengths'])
    msg = geometry()
    if field == 'rest_lengths':
        rest = [L] * 4
        rest[rng.randrange(4)] = rng.choice(NOT_FINITE)
        msg.rest_lengths = rest
        return f'rest_lengths = {rest}', msg
    value = rng.choice([*NOT_FINITE, 0.0, -1.0] if field != 'curvature_offset' else NOT_FINITE)
    setattr(msg, field, value)
    return f'{field} = {value:g}', msg


def target(x=0.0, y=0.0, z=0.09, frame=ROBOT.base_frame):
    msg = PointStamped()
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = float(x), float(y), float(z)
    return msg


def bad_target(rng: random.Random) -> tuple[str, object]:
    """A tip target not finite, beyond twice the stack's reach, or in another frame."""
    kind = rng.choice(['value', 'value', 'frame'])
    if kind == 'frame':
        frame = rng.choice(['world', 'x' * 100_000, f'{ROBOT.base_frame}\n[FATAL] forged',
                            '\x1b[2J'])
        return f'frame {frame[:12]!r}', target(frame=frame)
    point = [0.0, 0.0, 0.09]
    index = rng.randrange(3)
    point[index] = rng.choice([*NOT_FINITE, *HUGE, 0.5])
    return f'point {point}', target(*point)


# --- watching the node --------------------------------------------------------------------------
class Watch:
    """/rosout and /diagnostics as the helper node hears them."""

    def __init__(self, ros):
        self.ros = ros
        self.logs: list[Log] = []
        self.diagnostics: list[DiagnosticArray] = []
        ros.helper.create_subscription(Log, ROSOUT, self.logs.append, 1000)
        ros.helper.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append,
                                       100)

    def log_lines(self, node, since=0):
        return [log.msg for log in self.logs[since:] if log.name == node.get_logger().name]

    def report(self, node) -> str:
        """Publish the node's diagnostics now and return its statuses' text as received."""
        publisher = next(v for v in vars(node).values() if isinstance(v, DiagnosticsPublisher))
        # By stamp, not by arrival: an array the node's own timer published just before this
        # call can arrive after it, and it says nothing of the refusal just counted.
        since = nanoseconds_of(node.get_clock().now().to_msg())
        publisher.publish()
        prefix = f'{node.get_name()}: '

        def ours():
            return [s for a in self.diagnostics if nanoseconds_of(a.header.stamp) >= since
                    for s in a.status if s.name.startswith(prefix)]

        assert self.ros.spin_until(ours, 5.0)
        return ' | '.join(f'{s.message} {[(kv.key, kv.value) for kv in s.values]}'
                          for s in ours())


def fuzz_topic(ros, watch, node, topic, qos, make_bad, source, cases=CASES, *,
               refused=None, check=None, seed=SEED):
    """
    Publish ``cases`` random bad messages on ``topic``; each must be refused naming ``source``.

    A case counts as refused by a new refusal of ``source`` itself (``refused(node)``, by default
    the node's count of that input's refusals): another input's refusal meanwhile is not its.
    Returns the cases that were not refused as they must be.
    """
    if refused is None:
        def refused(node):
            return node.refusals.count(source)
    rng = random.Random(f'{seed}:{topic}:{node.get_name()}')
    publisher = ros.helper.create_publisher(type(make_bad(random.Random(0))[1]), topic, qos)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, 5.0)
    missed = []
    log_mark = len(watch.logs)
    for _ in range(cases):
        what, msg = make_bad(rng)
        before = refused(node)
        publisher.publish(msg)
        if not ros.spin_until(lambda b=before: refused(node) > b, 3.0):
            missed.append(f'{what}: not refused')
            continue
        text = watch.report(node)
        if source not in text:
            missed.append(f'{what}: /diagnostics does not name {source}: {text[:200]}')
        if check is not None:
            problem = check()
            if problem:
                missed.append(f'{what}: {problem}')
    # Logged at once for the first refusal of each input, then at most once a second.
    assert ros.spin_until(lambda: any(source in line for line in
                                      watch.log_lines(node, log_mark)), 3.0), \
        f'no log line names {source}: {watch.log_lines(node, log_mark)[-3:]}'
    assert node.failure is None
    assert all(len(line) < 2000 for line in watch.log_lines(node, log_mark)), 'log flooded'
    return missed


def record(reliability, node_label, topic, missed, seed=SEED, extra='', cases=CASES):
    reliability.row(
        'input', f'{cases} seeded random bad messages on {topic} of the {node_label}',
        'each refused naming the field in the log and on /diagnostics, node kept running'
        + extra if not missed else f'{len(missed)} not handled: {missed[0]}',
        float(len(missed)), 'inputs mishandled', 0.0, seed=seed)


# --- the controller -----------------------------------------------------------------------------
def test_controller_refuses_bad_input_and_its_commands_do_not_move(ros, reliability):
    """
    Enabled ff_fb at rest on its reference: no bad input may change what it commands.

    Adapting, so that it takes pressure/measured too (only adaptation reads it).
    """
    watch = Watch(ros)
    driver = StandInDriver(ros)
    helper = ros.helper
    curvature = helper.create_publisher(Vector3Stamped, SEG.curvature, 10)
    reference = helper.create_publisher(Vector3Stamped, SEG.curvature_reference, 10)
    models = helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)
    controller = ros.make(Controller, {'mode': 'ff_fb', 'rate': 50.0, 'adapt': True},
                          namespace=SEG.namespace)
    helper.create_timer(0.01, lambda: curvature.publish(vector(1.0, 0.0)))
    models.publish(model())
    reference.publish(vector(1.0, 0.0))
    assert ros.spin_until(lambda: controller.law.model is not None and controller.reference
                          and controller.curvature, 5.0)
    enable = helper.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE))
    assert ros.spin_until(enable.service_is_ready, 5.0)
    future = enable.call_async(SetBool.Request(data=True))
    assert ros.spin_until(future.done, 5.0) and future.result().success
    ros.spin_for(0.6)  # past feedback_hold: the PD runs on a zero error
    steady = driver.commands[-1][1]
    mark = len(driver.commands)

    def unmoved():
        moved = [c for _, c in driver.commands[mark:]
                 if any(abs(a - b) > 1.0 for a, b in zip(c, steady, strict=True))]
        return f'a command moved from {steady} to {moved[0]}' if moved else ''

    inputs = [
        (CURVATURE, SEG.curvature, 10, bad_curvature),
        (CURVATURE_REFERENCE, SEG.curvature_reference, 10, bad_curvature),
        (MODEL, SEG.model, LATCHED_QOS, bad_model),
        (PRESSURE_MEASURED, SEG.pressure_measured, 10,
         lambda rng: bad_array(rng, 'actuator', 4, 0.0)),
    ]
    for source, topic, qos, make_bad in inputs:
        missed = fuzz_topic(ros, watch, controller, topic, qos, make_bad, source, check=unmoved)
        record(reliability, 'controller (ff_fb adapting, enabled)', topic, missed,
               extra='; its commands did not move')
    commands = [p for _, c in driver.commands for p in c]
    reliability.row('input', 'every command of the controller during its bad input',
                    'in [0, max_pressure]', max(commands), 'Pa', MAX,
                    ok=min(commands) >= 0.0 and max(commands) <= MAX)
    assert controller.enabled and controller.curvature == (1.0, 0.0)


def test_a_huge_curvature_sample_gives_no_pressure_kick(ros, reliability):
    """
    Regression: one curvature sample of 1e6 1/m once drove ff_fb to max_pressure and held it.

    The PD's derivative of the error jumped by 1e7 1/m s; the accumulated pressure hit its bound
    and stayed there, as the error of the good samples after it was zero again.
    """
    driver = StandInDriver(ros)
    helper = ros.helper
    curvature = helper.create_publisher(Vector3Stamped, SEG.curvature, 10)
    reference = helper.create_publisher(Vector3Stamped, SEG.curvature_reference, 10)
    models = helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)
    controller = ros.make(Controller, {'mode': 'ff_fb', 'feedback_hold': 0.0},
                          namespace=SEG.namespace)
    sample = {'kappa': 1.0}
    helper.create_timer(0.01, lambda: curvature.publish(vector(sample['kappa'], 0.0)))
    models.publish(model())
    reference.publish(vector(1.0, 0.0))
    assert ros.spin_until(lambda: controller.law.model is not None and controller.reference
                          and controller.curvature, 5.0)
    enable = helper.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE))
    assert ros.spin_until(enable.service_is_ready, 5.0)
    future = enable.call_async(SetBool.Request(data=True))
    assert ros.spin_until(future.done, 5.0) and future.result().success
    ros.spin_for(0.5)
    steady = max(driver.commands[-1][1])
    mark = len(driver.commands)
    sample['kappa'] = 1e6
    ros.spin_for(0.25)  # spans more than two control periods (10 Hz)
    sample['kappa'] = 1.0
    ros.spin_for(0.5)
    peak = max(max(c) for _, c in driver.commands[mark:])
    reliability.row('input', 'curvature of 1e6 1/m for 0.25 s into ff_fb control at rest',
                    'refused (beyond 1/r); no pressure kick', peak - steady, 'Pa', 1.0)


# --- the estimator ------------------------------------------------------------------------------
def test_estimator_refuses_bad_input_and_publishes_only_finite_curvature(ros, reliability):
    watch = Watch(ros)
    estimator = ros.make(Estimator, {}, namespace=SEG.namespace)
    curvatures = []
    ros.helper.create_subscription(Vector3Stamped, SEG.curvature, curvatures.append, 100)
    missed = fuzz_topic(ros, watch, estimator, SEG.sensors_raw, 10,
                        lambda rng: bad_array(rng, 'sensor', 6, 20000.0), SENSORS_RAW)
    record(reliability, 'estimator', SEG.sensors_raw, missed)
    missed = fuzz_topic(ros, watch, estimator, SEG.pressure_measured, 10,
                        lambda rng: bad_array(rng, 'actuator', 4, 0.0), PRESSURE_MEASURED)
    record(reliability, 'estimator', SEG.pressure_measured, missed)
    # NaN, inf, huge and negative counts are readings of broken boards: named, never estimated.
    rng = random.Random(f'{SEED}:counts')
    raw = ros.helper.create_publisher(Float64MultiArray, SEG.sensors_raw, 10)
    for _ in range(40):
        counts = [20000.0] * 6
        counts[rng.randrange(6)] = rng.choice([*NOT_FINITE, *HUGE, -5.0, 0.0])
        raw.publish(array_message(counts, 'sensor'))
        ros.spin_for(0.01)
    ros.spin_for(0.2)
    text = watch.report(estimator)
    bad = [c for c in curvatures if not (math.isfinite(c.vector.x) and math.isfinite(c.vector.y))]
    reliability.row('input', '40 seeded sensors/raw samples with one count NaN, inf, huge, '
                    'negative or 0 (estimator)',
                    'named as sensor problems on /diagnostics; no curvature not finite',
                    float(len(bad)), 'curvatures not finite', 0.0,
                    ok=not bad and 'sensor_' in text and estimator.failure is None, seed=SEED)
    client = ros.helper.create_client(LearnGeometry, SEG.learn_geometry)
    assert ros.spin_until(client.service_is_ready, 5.0)
    wrong = []
    for duration in (math.nan, math.inf, -math.inf, -1.0, 61.0, 1e308):
        # Its own input's count: a late refusal of another input is not this request's.
        before = estimator.refusals.count(LEARN_GEOMETRY)
        future = client.call_async(LearnGeometry.Request(duration=duration))
        assert ros.spin_until(future.done, 5.0)
        response = future.result()
        if response.success or 'duration' not in response.message \
                or estimator.refusals.count(LEARN_GEOMETRY) != before + 1 \
                or LEARN_GEOMETRY not in \
                watch.report(estimator):
            wrong.append(f'{duration}: {response.message}')
    reliability.row('input', 'learn_geometry with duration NaN, inf, -inf, -1, 61 s, 1e308 s',
                    'each refused naming duration (reply, log, /diagnostics), nothing measured'
                    if not wrong else f'mishandled: {wrong[0]}',
                    float(len(wrong)), 'requests mishandled', 0.0)


# --- the learner --------------------------------------------------------------------------------
GOALS = [
    ({'actuators': [0]}, 'actuators'), ({'actuators': [5]}, 'actuators'),
    ({'actuators': [255]}, 'actuators'), ({'actuators': [1, 1]}, 'actuators'),
    ({'pressures': [math.nan]}, 'pressures'), ({'pressures': [math.inf]}, 'pressures'),
    ({'pressures': [-1.0]}, 'pressures'), ({'pressures': [1e9]}, 'pressures'),
    ({'pressures': [1e308] * 1000}, 'pressures'),
    ({'settle_timeout': math.nan}, 'settle_timeout'), ({'settle_timeout': -1.0}, 'settle_timeout'),
    ({'settle_timeout': 1e308}, 'settle_timeout'),
]


def test_learner_refuses_bad_input_and_bad_goals_naming_the_field(ros, reliability):
    watch = Watch(ros)
    StandInDriver(ros)
    learner = ros.make(Learner, {}, namespace=SEG.namespace)
    inputs = [
        (CURVATURE, SEG.curvature, 10, bad_curvature),
        (PRESSURE_MEASURED, SEG.pressure_measured, 10,
         lambda rng: bad_array(rng, 'actuator', 4, 0.0)),
        (GEOMETRY, SEG.geometry, LATCHED_QOS, bad_geometry),
    ]
    for source, topic, qos, make_bad in inputs:
        missed = fuzz_topic(ros, watch, learner, topic, qos, make_bad, source)
        if source == GEOMETRY:
            missed += [] if learner.geometry is None else ['a bad geometry was taken in']
        record(reliability, 'learner', topic, missed)
    client = ActionClient(ros.helper, LearnStiffness, SEG.learn_stiffness)
    assert ros.spin_until(client.server_is_ready, 5.0)
    wrong = []
    log_mark = len(watch.logs)
    for fields, name in GOALS:
        future = client.send_goal_async(LearnStiffness.Goal(**fields))
        assert ros.spin_until(future.done, 5.0)
        reason = learner._last_rejection
        text = watch.report(learner)
        if future.result().accepted or name not in reason or name not in text:
            wrong.append(f'{fields}: {reason}')
    assert ros.spin_until(lambda: len([line for line in watch.log_lines(learner, log_mark)
                                       if 'goal rejected' in line]) >= len(GOALS), 3.0)
    reliability.row('input', f'{len(GOALS)} learn_stiffness goals with an invalid field '
                    '(actuators 0, 5, 255, twice; pressures NaN, inf, -1, 1e9 Pa, 1000 x '
                    '1e308; settle_timeout NaN, -1, 1e308 s)',
                    'each rejected naming the field (log, /diagnostics), nothing actuated'
                    if not wrong else f'mishandled: {wrong[0]}',
                    float(len(wrong)), 'goals mishandled', 0.0)
    assert learner.failure is None and not learner.actuation.holding


# --- reference, tip, viz ------------------------------------------------------------------------
def test_reference_refuses_bad_models_and_survives_start_stop_in_any_order(ros, reliability):
    watch = Watch(ros)
    node = ros.make(Reference, {'profile': 'staircase', 'rate': 50.0})
    references = []
    ros.helper.create_subscription(Vector3Stamped, SEG.curvature_reference,
                                   references.append, 100)
    missed = fuzz_topic(ros, watch, node, SEG.model, LATCHED_QOS, bad_model,
                        SEG.model)
    record(reliability, 'reference node', SEG.model, missed)
    rng = random.Random(f'{SEED}:reference services')
    clients = {name: ros.helper.create_client(Trigger, service) for name, service in (
        ('start', ROBOT.reference_start), ('stop', ROBOT.reference_stop))}
    order = [rng.choice(['start', 'stop']) for _ in range(12)]
    for name in order:
        assert ros.spin_until(clients[name].service_is_ready, 5.0)
        future = clients[name].call_async(Trigger.Request())
        assert ros.spin_until(future.done, 5.0) and future.result().success
        ros.spin_for(0.05)
    bad = [r for r in references if not (math.isfinite(r.vector.x) and math.isfinite(r.vector.y))
           or max(abs(r.vector.x), abs(r.vector.y)) > 1.0 / R]
    reliability.row('input', f'reference start/stop called {len(order)} times in seeded random '
                    'order (stop before start, twice in a row)',
                    'every call answered, node running, references finite and within 1/r',
                    float(len(bad)), 'references out of bounds', 0.0,
                    ok=not bad and bool(references) and node.failure is None, seed=SEED)


def test_tip_refuses_bad_targets_models_and_curvatures(ros, reliability):
    watch = Watch(ros)
    node = ros.make(Tip)
    ros.helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS).publish(model())
    assert ros.spin_until(lambda: node.segments[0].bounds is not None, 5.0)
    inputs = [
        (ROBOT.tip_target, ROBOT.tip_target, 10, bad_target),
        (SEG.model, SEG.model, LATCHED_QOS, bad_model),
        (SEG.curvature, SEG.curvature, 10, bad_curvature),
    ]
    for source, topic, qos, make_bad in inputs:
        missed = fuzz_topic(ros, watch, node, topic, qos, make_bad, source)
        record(reliability, 'tip node', topic, missed)
    assert node.target is None and node.segments[0].bounds is not None


def test_viz_refuses_bad_input_on_every_topic(ros, reliability):
    watch = Watch(ros)
    node = ros.make(Viz)
    inputs = [
        ('seg0 estimated curvature', SEG.curvature, 10, _not_finite_curvature),
        ('seg0 true curvature', SEG.ground_truth_curvature, 10, _not_finite_curvature),
        (f'seg0 {CURVATURE_REFERENCE}', SEG.curvature_reference, 10, _not_finite_curvature),
        (f'seg0 {PRESSURE_MEASURED}', SEG.pressure_measured, 10,
         lambda rng: bad_array(rng, 'actuator', 4, 0.0)),
        ('seg0 geometry', SEG.geometry, LATCHED_QOS, _bad_viz_geometry),
        ('seg0 model', SEG.model, LATCHED_QOS, _bad_viz_model),
        (TIP_TARGET, ROBOT.tip_target, 10, _not_finite_target),
    ]
    for source, topic, qos, make_bad in inputs:
        missed = fuzz_topic(ros, watch, node, topic, qos, make_bad, source)
        record(reliability, 'viz node', topic, missed)


def _not_finite_curvature(rng):
    # viz draws whatever bend it is told (a huge one is drawn as a tight coil); NaN and inf no.
    values = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)]
    values[rng.randrange(2)] = rng.choice(NOT_FINITE)
    return f'{values}', vector(*values)


def _bad_viz_geometry(rng):
    msg = geometry()
    field = rng.choice(['radius', 'length'])
    setattr(msg, field, rng.choice([*NOT_FINITE, 0.0, -1.0]))
    return field, msg


def _bad_viz_model(rng):
    msg = model()
    field = rng.choice(['radius', 'length'])
    setattr(msg, field, rng.choice([*NOT_FINITE, 0.0, -1.0]))
    return field, msg


def _not_finite_target(rng):
    if rng.random() < 0.3:
        return 'frame', target(frame=rng.choice(['world', 'x' * 100_000]))
    point = [0.0, 0.0, 0.09]
    point[rng.randrange(3)] = rng.choice(NOT_FINITE)
    return f'{point}', target(*point)


# --- the driver ---------------------------------------------------------------------------------
def test_driver_refuses_bad_commands_and_claims_and_nothing_leaves_the_bounds(ros, reliability):
    watch = Watch(ros)
    driver = ros.make(Driver, {'seed': 3})
    plant = driver.backend.plant
    applied = []
    ros.helper.create_subscription(Float64MultiArray, SEG.pressure_applied,
                                   lambda m: applied.append(list(m.data)), 1000)
    truth = []
    ros.helper.create_timer(0.01, lambda: truth.append(list(plant.true_pressures(0))))
    good = ros.helper.create_publisher(Float64MultiArray, SEG.pressure_command, 10)
    rng = random.Random(f'{SEED}:driver')
    for _ in range(20):  # a valid command now and then, so the bad ones meet a held command
        good.publish(array([rng.uniform(0.0, MAX) for _ in range(4)], 'actuator'))
        ros.spin_for(0.02)

    def rejected(node):
        return node.gate.segments[0].rejected

    missed = fuzz_topic(ros, watch, driver, SEG.pressure_command, 10, bad_command,
                        PRESSURE_COMMAND, cases=3 * CASES, refused=rejected)
    record(reliability, 'driver', SEG.pressure_command, missed, cases=3 * CASES)
    # The service's full name is also the source the driver's refusals of it are counted under.
    claim_service = SEG.claim
    claim = ros.helper.create_client(ClaimActuation, claim_service)
    assert ros.spin_until(claim.service_is_ready, 5.0)
    wrong = []
    for claimant in ('', 'controller', '/x\n[FATAL] forged', '/' + 'x' * 100_000, '\x1b[2J'):
        before = driver.refusals.count(claim_service)
        future = claim.call_async(ClaimActuation.Request(claimant=claimant, claim=True))
        assert ros.spin_until(future.done, 5.0)
        response = future.result()
        if response.success or 'claimant' not in response.message \
                or driver.refusals.count(claim_service) != before + 1 \
                or len(response.message) > 400:
            wrong.append(f'{claimant[:12]!r}: {response.message[:80]}')
    assert CLAIM in watch.report(driver)
    reliability.row('input', 'actuation/claim with claimant empty, relative, with a newline, '
                    '100 kB long, a terminal escape',
                    'each refused naming claimant (reply, log, /diagnostics), nothing granted'
                    if not wrong else f'mishandled: {wrong[0]}',
                    float(len(wrong)), 'claims mishandled', 0.0)
    estop = ros.helper.create_client(Trigger, ROBOT.estop)
    reset = ros.helper.create_client(Trigger, ROBOT.reset)
    assert ros.spin_until(lambda: estop.service_is_ready() and reset.service_is_ready(), 5.0)
    for name in [rng.choice(['estop', 'reset']) for _ in range(10)] + ['reset']:
        future = (estop if name == 'estop' else reset).call_async(Trigger.Request())
        assert ros.spin_until(future.done, 5.0) and future.result().success
        good.publish(array([MAX] * 4, 'actuator'))
        ros.spin_for(0.03)
    ros.spin_for(0.3)
    sent = [p for a in applied for p in a]
    reliability.row('input', 'estop and reset called 11 times in seeded random order, with '
                    'commands at max_pressure between, after all the bad input above',
                    'every call answered; every pressure/applied in [0, max_pressure]',
                    max(sent), 'Pa', MAX, ok=min(sent) >= 0.0 and max(sent) <= MAX
                    and driver.failure is None, seed=SEED)
    # The plant's regulators hold a set point within their deadband (1.47 psi = 10 kPa).
    held = [float(p) for t in truth for p in t]
    reliability.row('input', "the plant's true pressures throughout the driver's bad input",
                    "within [0, max_pressure] and the regulators' deadband", max(held), 'Pa',
                    MAX + 10.2e3, ok=min(held) >= -10.2e3 and max(held) <= MAX + 10.2e3)
    assert driver.connected


# --- parameters at run time, experiment files ---------------------------------------------------
NODES = {
    'driver': (Driver, {}), 'estimator': (Estimator, {'namespace': SEG.namespace}),
    'learner': (Learner, {'namespace': SEG.namespace}),
    'controller': (Controller, {'namespace': SEG.namespace}),
    'reference': (Reference, {}), 'tip': (Tip, {}), 'viz': (Viz, {}),
    'recorder': (Recorder, {}),
}


def bad_parameter_values(rng: random.Random, item) -> list[object]:
    """Values the field's check must refuse: wrong types, NaN and inf, beyond its range."""
    kind, spec = item.kind, item.spec
    values: list[object] = [rng.choice([[1.0, 2.0], ['a'], [True]])] if kind is not tuple else [
        rng.choice([1.5, 'x', True])]
    if kind in (float, int):
        values += ['fast', True]
        values += [math.nan, rng.choice([math.inf, -math.inf])] if kind is float else [2.5]
        if spec.low is not None:
            values.append(spec.low - rng.choice([1e-3, 1.0, 1e308]) if kind is float
                          else int(spec.low) - rng.choice([1, 2**40]))
        if spec.high is not None:
            values.append(spec.high + rng.choice([1e-3, 1.0, 1e308]) if kind is float
                          else int(spec.high) + rng.choice([1, 2**40]))
    elif kind is str:
        values += [rng.choice([1, 2.5, True])]
        if spec.choices:
            values.append(rng.choice(['', 'FB', 'x' * 1000, spec.choices[0] + ' ']))
    elif kind is bool:
        values += [rng.choice(['true', 1, 0.0])]
    return values


@pytest.mark.parametrize('name', list(NODES))
def test_every_parameter_set_at_run_time_to_a_bad_value_is_refused_by_name(ros, reliability,
                                                                           name, tmp_path):
    watch = Watch(ros)
    cls, kwargs = NODES[name]
    if name in ('controller', 'learner'):
        StandInDriver(ros)
    node = ros.make(cls, {'output': str(tmp_path / 'bag')} if name == 'recorder' else {},
                    **kwargs)
    table = next(v for v in vars(node).values() if type(v).__name__ == 'ParameterTable')
    rng = random.Random(f'{SEED}:{name} parameters')
    fields = dict(declared_fields(table._schema))
    before = {key: node.get_parameter(key).value for key in fields}
    wrong, tried = [], 0
    log_mark = len(watch.logs)
    for key, item in [*fields.items(), ('use_sim_time', None)]:
        values = bad_parameter_values(rng, item) if item else ['yes', 1.0, [True]]
        for value in values:
            tried += 1
            result = node.set_parameters([Parameter(key, value=value)])[0]
            if result.successful or key not in result.reason:
                wrong.append(f'{key} = {value!r:.40}: {result.reason or "accepted"}')
    text = watch.report(node)
    after = {key: node.get_parameter(key).value for key in fields}
    assert ros.spin_until(lambda: any('parameter refused' in line
                                      for line in watch.log_lines(node, log_mark)), 3.0)
    ok = not wrong and after == before and 'refused parameter' in text and node.failure is None
    reliability.row('input', f'every parameter of the {name} set at run time to seeded random '
                    f'wrong types, NaN, inf and values beyond its range ({tried} sets)',
                    'each refused with a reason naming the parameter (reply, log, /diagnostics);'
                    ' values unchanged' if ok else f'mishandled: {(wrong or [text])[0]}',
                    float(len(wrong)), 'sets mishandled', 0.0, ok=ok, seed=SEED)


def corrupt(text: str, rng: random.Random) -> tuple[str, str]:
    """One seeded corruption of an experiment file: a value, a line, a byte, the structure."""
    lines = text.splitlines()
    values = [i for i, line in enumerate(lines) if ':' in line and not line.lstrip().startswith(
        '#') and line.split(':', 1)[1].split('#')[0].strip()]
    kind = rng.choice(['value', 'value', 'value', 'line', 'byte', 'indent'])
    if kind == 'value':
        index = rng.choice(values)
        key = lines[index].split(':', 1)[0]
        value = rng.choice(['.nan', '.inf', '-.inf', '-1', '0', '1e308', "'wide'", '[1, 2]',
                            '{a: 1}', 'true', '~', '1e-320'])
        lines[index] = f'{key}: {value}'
        what = f'{key.strip()}: {value}'
    elif kind == 'line':
        index = rng.choice(values)
        what = f'line {index + 1} removed ({lines[index].strip()[:30]})'
        del lines[index]
    elif kind == 'byte':
        index = rng.choice(values)
        column = rng.randrange(len(lines[index]))
        char = rng.choice([':', '[', '{', '"', '\t', '&', '*', '%'])
        lines[index] = lines[index][:column] + char + lines[index][column + 1:]
        what = f'line {index + 1} column {column + 1} set to {char!r}'
    else:
        index = rng.choice(values)
        lines[index] = '   ' + lines[index]
        what = f'line {index + 1} indented'
    return what, '\n'.join(lines) + '\n'


def test_corrupted_experiment_files_are_refused_naming_file_and_field(ros, reliability,
                                                                      tmp_path):
    """Each node refuses (or, for a harmless change, takes) a corrupted file; nothing else."""
    text = _default_text()
    rng = random.Random(f'{SEED}:yaml')
    wrong, refused, taken = [], 0, 0
    for case in range(30):
        what, corrupted = corrupt(text, rng)
        path = tmp_path / f'case{case}.yaml'
        path.write_text(corrupted)
        try:
            load_experiment(str(path))
        except CONFIGURATION_ERRORS as error:
            refused += 1
            if str(path) not in str(error):
                wrong.append(f'{what}: the error does not name the file: {error}')
            cls, kwargs = list(NODES.values())[case % len(NODES)]
            try:
                ros.make(cls, {'config': str(path), **({'output': str(tmp_path / 'bag')}
                                                       if cls is Recorder else {})}, **kwargs)
                wrong.append(f'{what}: {cls.__name__} started on a file load_experiment refuses')
            except CONFIGURATION_ERRORS as node_error:
                if str(path) not in str(node_error):
                    wrong.append(f'{what}: {cls.__name__} error does not name the file')
        except Exception as error:  # anything else would be a traceback at start-up
            wrong.append(f'{what}: {type(error).__name__}: {error}')
        else:
            taken += 1
    reliability.row('input', '30 seeded random corruptions of the default experiment file '
                    '(values NaN, inf, huge, wrong type; lines removed; bytes; indentation), each '
                    'given to load_experiment and to a node as config',
                    f'{refused} refused naming file (and field), {taken} harmless and taken; no '
                    'other error' if not wrong else f'mishandled: {wrong[0]}',
                    float(len(wrong)), 'files mishandled', 0.0, seed=SEED)


def _default_text() -> str:
    from skin_testing.workspace import REPO

    return (REPO / 'skin_bringup' / 'config' / 'default.yaml').read_text()


def test_a_forged_owner_stops_the_controller_and_its_text_cannot_forge_log_lines(ros,
                                                                                 reliability):
    """
    Regression: the owner topic's text went into the controller's log line as it was, 100 kB
    and newlines included (a forged '[FATAL]' line). The driver is its only writer, so whatever
    it says is obeyed: the controller stops commanding, and says so in one bounded line.
    """
    watch = Watch(ros)
    driver = StandInDriver(ros)
    helper = ros.helper
    curvature = helper.create_publisher(Vector3Stamped, SEG.curvature, 10)
    helper.create_publisher(SegmentModel, SEG.model, LATCHED_QOS).publish(model())
    reference = helper.create_publisher(Vector3Stamped, SEG.curvature_reference, 10)
    controller = ros.make(Controller, {'mode': 'ff'}, namespace=SEG.namespace)
    helper.create_timer(0.01, lambda: curvature.publish(vector(1.0, 0.0)))
    helper.create_timer(0.05, lambda: reference.publish(vector(1.0, 0.0)))
    assert ros.spin_until(lambda: controller.law.model is not None and controller.reference
                          and controller.curvature, 5.0)
    enable = helper.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE))
    assert ros.spin_until(enable.service_is_ready, 5.0)
    future = enable.call_async(SetBool.Request(data=True))
    assert ros.spin_until(future.done, 5.0) and future.result().success
    assert ros.spin_until(lambda: controller.actuation.owner == controller.actuation.me, 3.0)
    mark = len(watch.logs)
    driver.give_to('/x' + 'y' * 100_000 + '\n[FATAL] [controller]: forged line')
    assert ros.spin_until(lambda: not controller.enabled, 3.0)
    # By the controller's stamps: a command it sent before it let go may arrive after this.
    disabled = time.time()
    # The line the controller logs as it disables itself reaches the watch through /rosout, which
    # a loaded machine delivers late: wait for it, then judge what was logged.
    assert ros.spin_until(lambda: watch.log_lines(controller, mark), 5.0), \
        f'no /rosout line of the controller ({len(watch.logs)} lines from any node)'
    ros.spin_for(0.3)
    lines = watch.log_lines(controller, mark)
    longest = max((len(line) for line in lines), default=0)
    reliability.row('input', 'actuation/owner forged: 100 kB naming another node, with a newline '
                    'and a forged [FATAL] line, while the controller is enabled',
                    'the controller stops commanding at once; its log line escaped and bounded',
                    float(longest), 'characters', 400.0,
                    ok=longest <= 400 and not any('\n' in line for line in lines)
                    and not any(t > disabled for t in driver.sent)
                    and controller.failure is None)
