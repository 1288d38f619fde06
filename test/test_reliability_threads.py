"""
Reliability, threads and exceptions (tier 2): failures injected into the driver's device thread
and the learner's action, in this process on a fresh rclpy Context.

Each must either recover (vent, say so on /diagnostics, go on) or stop the node loudly with the
actuators vented (``SkinNode.fail``: the runner then exits 1 after the vent hook); none may end
silently. The callbacks the executor runs need no injection here: an exception out of any of them
leaves ``spin_once`` and the runner stops the node (test_reliability_callbacks_graph.py shows it
node by node, with the real runner); the device thread and an action's execute callback are the
places where an exception does not reach the runner by itself.
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.action import ActionClient
from std_msgs.msg import Float64MultiArray

from skin_bag.player import Player
from skin_driver.driver import Driver, make_backend
from skin_estimation import learner as learner_module
from skin_estimation.learner import Learner
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentGeometry
from skin_model.config import load_experiment
from skin_model.segment_model import Geometry
from skin_ros.arrays import ACTUATOR_LABEL, array_message
from skin_ros.diagnostics import Level
from skin_ros.messages import curvature_message, geometry_message
from skin_ros.names import DEVICE_SUBJECT, DIAGNOSTICS, RobotNames, status_name
from skin_ros.qos import LATCHED_QOS
from skin_testing.fixtures import open_ros, StandInDriver
from skin_testing.workspace import REPO

ros = pytest.fixture(open_ros, name='ros')
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
COMMAND = [0.0, 0.0, 0.0, 80e3]


class InjectedError(Exception):
    """The fault a test injects (no production code raises it)."""


class FaultyBackend:
    """The real sim backend, whose next cycle raises what a test puts in ``raise_next``."""

    def __init__(self, params, experiment) -> None:
        self.inner = make_backend(params, experiment)
        self.name = self.inner.name
        self.segment_count = self.inner.segment_count
        self.raise_next: BaseException | None = None
        self.vents = 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def vent(self) -> None:
        self.vents += 1
        self.inner.vent()

    def cycle(self, setpoints, period):
        if self.raise_next is not None:
            error, self.raise_next = self.raise_next, None
            raise error
        return self.inner.cycle(setpoints, period)


class DriverRig:
    def __init__(self, ros) -> None:
        self.ros = ros
        self.backend: FaultyBackend | None = None

        def factory(params, experiment):
            self.backend = FaultyBackend(params, experiment)
            return self.backend

        self.driver = ros.add(Driver(context=ros.context, backend_factory=factory))
        self.diagnostics: list[DiagnosticArray] = []
        ros.helper.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append,
                                       10)
        self.command_pub = ros.helper.create_publisher(Float64MultiArray, SEG.pressure_command,
                                                       10)

    def setpoint(self) -> float:
        return self.backend.plant.regulator(0, 3).setpoint

    def actuate(self, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.command_pub.publish(Float64MultiArray(data=COMMAND))
            if self.ros.spin_until(lambda: self.setpoint() > 0.0, 0.05):
                return True
        return False

    def device_level(self) -> Level | None:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name('driver', ROBOT.label(DEVICE_SUBJECT)):
                    return Level(status.level[0] if isinstance(status.level, bytes)
                                 else status.level)
        return None


@pytest.mark.parametrize('where', ['cycle', 'publisher'])
def test_an_exception_in_the_device_thread_vents_reports_and_recovers(ros, reliability, where):
    rig = DriverRig(ros)
    assert rig.actuate(), 'the driver never actuated'
    vents = rig.backend.vents
    injected_at = time.monotonic()
    if where == 'cycle':
        rig.backend.raise_next = InjectedError('the device answered nonsense')
        fault = 'an unexpected exception from the backend in the device thread'
    else:
        publisher = rig.driver.raw_pubs[0]
        original = publisher.publish

        def broken(msg):
            publisher.publish = original  # once
            raise InjectedError('publisher gone')

        publisher.publish = broken
        fault = 'an exception from a publisher of the device thread (sensors/raw)'
    assert ros.spin_until(lambda: rig.backend.vents > vents and rig.setpoint() == 0.0, 2.0)
    vented = time.monotonic() - injected_at
    assert ros.spin_until(lambda: rig.device_level() is Level.ERROR, 3.0)
    assert rig.driver.faults == 1 and rig.driver._loop.is_alive()
    assert rig.actuate(), 'the driver did not actuate again after the fault'
    reliability.row('thread', f'driver: {fault}',
                    'vented at once, ERROR on /diagnostics, reconnected, actuates again',
                    vented, 's', 0.5)


def test_a_base_exception_in_the_device_thread_stops_the_node_loudly_vented(ros, reliability):
    rig = DriverRig(ros)
    assert rig.actuate(), 'the driver never actuated'
    rig.backend.raise_next = SystemExit('the device thread was told to exit')
    assert ros.spin_until(lambda: rig.driver.failure is not None, 2.0)
    assert not rig.driver._loop.is_alive() and rig.setpoint() == 0.0
    assert 'device thread ended: SystemExit' in rig.driver.failure
    reliability.row('thread', 'driver: a BaseException (SystemExit) in the device thread',
                    'vented; the node is failed (the runner exits 1 naming it)', ok=True)


class Streams:
    """The estimator's and the driver's streams a learner needs before it takes a goal."""

    def __init__(self, ros) -> None:
        node = ros.helper
        experiment = load_experiment('')
        spec = experiment.segments[0]
        self.geometry_pub = node.create_publisher(SegmentGeometry, SEG.geometry, LATCHED_QOS)
        self.geometry_pub.publish(geometry_message(
            Geometry(spec.radius, spec.length, (0.1,) * 4, 0.0), Time(), SEG.frame))
        pressure_pub = node.create_publisher(Float64MultiArray, SEG.pressure_measured, 10)
        curvature_pub = node.create_publisher(Vector3Stamped, SEG.curvature, 10)

        def tick() -> None:
            pressure_pub.publish(array_message([0.0] * 4, ACTUATOR_LABEL))
            curvature_pub.publish(curvature_message(Time(), SEG.frame, (0.0, 0.0)))

        node.create_timer(0.05, tick)


def test_an_exception_in_the_learning_goal_stops_the_learner_loudly_released(
        ros, reliability, monkeypatch):
    # rclpy catches what an action's execute callback raises, logs it, aborts the goal and keeps
    # the node running. Here the goal's set-up raised before the learner had anything to release
    # it with: it stayed busy for ever (every later goal refused) with the claim held, and
    # nothing but a log line said so.
    def broken(*args, **kwargs):
        raise InjectedError('the sequence could not be built')

    monkeypatch.setattr(learner_module, 'LearningSequence', broken)
    driver = StandInDriver(ros)
    Streams(ros)
    learner = ros.make(Learner, {'stale_timeout': 1.0}, namespace=SEG.namespace)
    client = ActionClient(ros.helper, LearnStiffness, SEG.learn_stiffness)
    assert ros.spin_until(client.server_is_ready, 5.0)
    assert ros.spin_until(lambda: learner.geometry is not None and not learner._blocked(), 5.0)
    goal = client.send_goal_async(LearnStiffness.Goal())
    assert ros.spin_until(goal.done, 5.0) and goal.result().accepted
    assert driver.holder == SEG.node('learner')
    assert ros.spin_until(lambda: learner.failure is not None, 3.0), \
        'the exception was swallowed: the learner runs on'
    assert 'learn_stiffness raised InjectedError: the sequence could not be built' in \
        learner.failure
    # Released (vented) at once, not left to the driver's watchdog.
    assert ros.spin_until(lambda: driver.holder == '', 2.0)
    assert not learner._busy and not learner.actuation.holding
    reliability.row('thread', 'learner: an exception in the learn_stiffness goal (execute '
                    'callback, which rclpy swallows)', 'released and vented; the node is failed '
                    '(the runner exits 1 naming it)', ok=True)


def test_a_base_exception_in_the_player_thread_stops_the_player_loudly(ros, reliability,
                                                                      monkeypatch):
    # The play thread caught Exception only: a SystemExit (a library calling sys.exit) ended it
    # unseen, and the node ran on for ever, playing nothing, never exiting.
    def exits(self):
        raise SystemExit('a library called sys.exit')

    monkeypatch.setattr(Player, '_play', exits)
    player = ros.make(Player, {'bag': str(REPO / 'bags' / 'dragon')})
    assert ros.spin_until(lambda: player.failure is not None, 5.0), \
        'the play thread ended unseen: the player runs on'
    assert 'player thread ended: SystemExit: a library called sys.exit' in player.failure
    reliability.row('thread', 'player: a BaseException (SystemExit) in the play thread',
                    'the node is failed (the runner exits 1 naming it)', ok=True)
