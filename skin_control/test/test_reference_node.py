"""Tier 2: the reference node in this process: profiles, start and stop, clamping, bad input."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from std_srvs.srv import Trigger

from skin_control.reference import Reference
from skin_interfaces.msg import SegmentModel
from skin_ros.diagnostics import status_values
from skin_ros.names import (
    DIAGNOSTICS,
    REFERENCE_START,
    REFERENCE_STOP,
    REFERENCE_SUBJECT,
    RobotNames,
    status_name,
)
from skin_ros.parameter_spec import ParameterError
from skin_ros.qos import LATCHED_QOS
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
#: The reference node's services, by the name tests call them.
SERVICES = {'start': ROBOT(REFERENCE_START), 'stop': ROBOT(REFERENCE_STOP)}


class Listener:
    def __init__(self, ros):
        node = ros.helper
        self.ros = ros
        self.references = []
        self.diagnostics = []
        node.create_subscription(Vector3Stamped, SEG.curvature_reference,
                                 self.references.append, 100)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 10)
        self.model_pub = node.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)

    def call(self, name):
        client = self.ros.helper.create_client(Trigger, SERVICES[name])
        assert self.ros.spin_until(client.service_is_ready, 5.0)
        future = client.call_async(Trigger.Request())
        assert self.ros.spin_until(future.done, 5.0)
        return future.result()

    def latest(self):
        return self.references[-1].vector.x, self.references[-1].vector.y

    def status(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name('reference', ROBOT.label(REFERENCE_SUBJECT)):
                    return status
        return None


def test_holds_the_first_value_runs_on_start_and_holds_on_stop(ros):
    listener = Listener(ros)
    ros.make(Reference, {'profile': 'steps', 'points': [0.0, 0.0, 0.0, 0.3, 0.5, -0.2]})
    assert ros.spin_until(lambda: len(listener.references) > 3, 5.0)
    assert listener.latest() == (0.0, 0.0)  # not started: the profile's first value
    assert listener.call('start').success
    assert ros.spin_until(lambda: listener.latest() == (0.5, -0.2), 3.0)
    assert listener.references[-1].header.frame_id == SEG.frame
    assert listener.call('stop').success
    mark = len(listener.references)
    assert ros.spin_until(lambda: len(listener.references) > mark + 3, 3.0)
    assert all((m.vector.x, m.vector.y) == (0.5, -0.2) for m in listener.references[mark:])
    assert ros.spin_until(lambda: listener.status() is not None, 3.0)
    assert listener.status().message == 'stopped'


def test_a_reference_beyond_the_model_is_clamped_and_reported(ros):
    listener = Listener(ros)
    ros.make(Reference, {'profile': 'steps', 'points': [0.0, 5.0, 0.0], 'autostart': True})
    listener.model_pub.publish(SegmentModel(radius=0.0175, length=0.1, rest_lengths=[0.1] * 4,
                                            bending_stiffness=0.105))
    assert ros.spin_until(lambda: listener.references and 1.8 < listener.latest()[0] < 2.2, 5.0)
    assert ros.spin_until(lambda: (s := listener.status()) is not None
                          and 'clamped to (2.03, 0.00)' in s.message, 3.0)
    assert status_values(listener.status())['running'] == 'true'


@pytest.mark.parametrize(('params', 'message'), [
    ({'profile': 'steps', 'points': [0.0, 1.0]}, r'points: expected \(t, kappa_x, kappa_y\)'),
    ({'profile': 'csv'}, 'csv: profile csv needs the csv parameter'),
    ({'profile': 'csv', 'csv': '/nonexistent.csv'}, '/nonexistent.csv: cannot read file'),
    ({'segments': ['seg7']}, "segment 'seg7' is not in"),
    ({'scales': [1.0, 2.0]}, 'scales: expected 1 or 1 factors'),
    ({'dwell': -1.0}, r'dwell: must lie in \[0.1, 600\] s'),
])
def test_bad_parameters_are_refused_by_name(ros, params, message):
    with pytest.raises((ValueError, ParameterError), match=message):
        ros.make(Reference, params)
