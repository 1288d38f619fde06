"""The container (issue 27): several of the stack's nodes in one process, on one executor."""

from __future__ import annotations

import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import pytest
from std_srvs.srv import SetBool

from skin_bringup.container_file import Entry, write
from skin_interfaces.msg import SegmentModel
from skin_model.config import load_experiment
from skin_ros.diagnostics import status_values
from skin_ros.messages import curvature_message
from skin_ros.names import CONTROLLER_ENABLE, DIAGNOSTICS, RobotNames, status_name
from skin_ros.qos import LATCHED_QOS
from skin_testing.control_stack import configured_model
from skin_testing.workspace import REPO

CONFIG = REPO / 'skin_bringup' / 'config' / 'default.yaml'
SEG = RobotNames('skin').segment('seg0')


def container_file(tmp_path, controller_mode='ff_fb'):
    """A segment's estimator, learner and ff_fb controller, as the session would start them."""
    config = {'config': str(CONFIG)}
    return write(tmp_path / 'segment.yaml', [
        Entry('skin_estimation', 'estimator', namespace=SEG.namespace, parameters=config),
        Entry('skin_estimation', 'learner', namespace=SEG.namespace, parameters=config),
        Entry('skin_control', 'controller', 'ff_fb', SEG.namespace,
              {**config, 'mode': controller_mode, 'rate': 50.0}),
    ])


def statuses(probe):
    seen = {}
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)

    def take():
        for array in diagnostics:
            for status in array.status:
                seen[status.name] = status_values(status)
        diagnostics.clear()
        return seen
    return take


@pytest.mark.graph
def test_a_container_runs_a_segments_nodes_each_with_its_name_namespace_and_parameters(
        graph, tmp_path):
    graph.start('skin_driver', 'driver', name='driver',
                params={'config': str(CONFIG), 'backend': 'sim'})
    container = graph.start('skin_bringup', 'container', str(container_file(tmp_path)),
                            name='container')
    probe = graph.probe
    seen = statuses(probe)
    names = [status_name(n, SEG.label) for n in ('estimator', 'learner', 'ff_fb')]
    assert probe.spin_until(lambda: all(n in seen() for n in names), 30.0), (
        f'{sorted(seen())}\n{container.stderr()}')
    # Each its own node, name and parameters, in one process.
    assert seen()[names[2]]['mode'] == 'ff_fb'
    nodes = {f'{ns.rstrip("/")}/{n}' for n, ns in probe.node.get_node_names_and_namespaces()}
    assert {SEG.node('estimator'), SEG.node('learner'), SEG.node('ff_fb')} <= nodes
    assert probe.spin_until(lambda: seen()[names[1]].get('ready') == 'true', 20.0), seen()
    assert container.stop(signal.SIGINT) == 0
    assert 'Traceback' not in container.stderr()


@pytest.mark.graph
def test_a_node_failing_in_a_container_stops_it_loudly_after_every_vent_hook(graph, tmp_path):
    driver = graph.start('skin_driver', 'driver', name='driver',
                         params={'config': str(CONFIG), 'backend': 'sim'})
    # The estimator fails on its 1500th raw sample (15 s): the controller beside it is then
    # enabled and commanding.
    container = graph.start_python(
        'container', '-m', 'skin_testing.inject', 'skin_bringup.container',
        'skin_estimation.estimator:Estimator._on_raw', '1500', str(container_file(tmp_path)))
    probe = graph.probe
    spec = load_experiment(CONFIG).segments[0]
    model = probe.node.create_publisher(SegmentModel, SEG.model, LATCHED_QOS)
    model.publish(configured_model(spec))
    reference = probe.node.create_publisher(Vector3Stamped, SEG.curvature_reference, 10)
    probe.node.create_timer(0.1, lambda: reference.publish(
        curvature_message(probe.node.get_clock().now().to_msg(), SEG.frame, (2.0, 0.0))))
    enable = probe.node.create_client(SetBool, SEG.controller(CONTROLLER_ENABLE, 'ff_fb'))
    assert probe.spin_until(enable.service_is_ready, 30.0)

    def enabled():
        response = probe.call(enable, SetBool.Request(data=True), idempotent=True)
        return response.success

    assert probe.spin_until(lambda: enabled() or probe.spin_for(0.3), 12.0), \
        'the controller never enabled'
    assert probe.spin_until(lambda: not container.alive(), 30.0), 'the container ran on'
    code = container.popen.wait()
    graph.processes.remove(container)  # exited 1 on purpose
    stderr = container.stderr()
    assert code == 1, stderr
    # Loudly, as a lone node: the callback's exception names itself.
    assert ('stopping on an unexpected InjectedFaultError: injected into Estimator._on_raw'
            in stderr), stderr
    assert 'shutdown failed' not in stderr, stderr
    # The controller's vent hook ran: it vented and released the segment, not the watchdog.
    released = f'release by {SEG.node("ff_fb")}: released'
    assert probe.spin_until(lambda: released in driver.stdout() + driver.stderr(), 5.0), (
        driver.stderr()[-2000:])


def test_a_container_file_that_is_wrong_is_refused_naming_the_entry_and_field(tmp_path):
    import subprocess

    from skin_testing.graph import executable_path

    cases = {
        'nodes: []\n': 'nodes: expected a non-empty list of nodes',
        'nodes: [{package: skin_control, executable: nope}]\n':
            "nodes[0]: 'skin_control' 'nope' is not a node a container holds",
        'nodes: [{package: skin_control, executable: controller, colour: red}]\n':
            "nodes[0]: unknown field 'colour'",
        'nodes: [{package: skin_control, executable: controller, parameters: 3}]\n':
            'nodes[0].parameters: expected a mapping, got 3',
    }
    for text, said in cases.items():
        path = tmp_path / 'bad.yaml'
        path.write_text(text)
        done = subprocess.run([sys.executable, str(executable_path('skin_bringup', 'container')),
                               str(path)], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        assert said in done.stderr and 'Traceback' not in done.stderr, done.stderr
