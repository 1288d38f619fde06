"""
Reliability, threads and exceptions (graph): one callback of each node made to raise, in the real
executable under the real runner (skin_testing.inject), while the node does its work.

Every one must take its node down loudly (exit 1, its last words naming the fault on stderr), and
a node holding actuators must vent them on the way out through its vent hook (a release the
driver logs), not leave them to the driver's watchdog. The device thread and the learner's goal
are injected in-process (test_reliability_threads.py).
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import socket
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.action import ActionClient
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from skin_bag.reader import open_bag
from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_interfaces.srv import LearnGeometry
from skin_model.config import load_experiment
from skin_ros.diagnostics import status_values
from skin_ros.names import (
    CONTROLLER_ENABLE,
    DIAGNOSTICS,
    RobotNames,
    SegmentNames,
    STACK_SUBJECT,
    status_name,
)
from skin_ros.qos import LATCHED_QOS
from skin_testing.control_stack import write_stack
from skin_testing.workspace import REPO

pytestmark = pytest.mark.graph

INJECT = ('-m', 'skin_testing.inject')
COMMAND_TIMEOUT = 0.5  # the driver's default, s


def ros_args(params: dict, namespace: str | None = None, node: str | None = None) -> list[str]:
    args = ['--ros-args']
    for key, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        if isinstance(value, list):
            text = '[' + ','.join(str(v) for v in value) + ']'
        args += ['-p', f'{key}:={text}']
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if node:
        args += ['-r', f'__node:={node}']
    return args


class Injected:
    """A node process with one injected fault."""

    def __init__(self, graph, name: str, module: str, target: str, calls: int, params: dict,
                 namespace: str | None = None, node: str | None = None) -> None:
        self.graph = graph
        self.target = target
        self.process = graph.start_python(name, *INJECT, module, target, str(calls),
                                          *ros_args(params, namespace, node))

    def injected_at(self) -> float | None:
        match = re.search(r'injected ([0-9.]+) into', self.process.stdout())
        return float(match.group(1)) if match else None

    def wait_down(self, timeout: float = 30.0) -> str:
        """Wait for the node to exit 1 loudly; return its stderr. It leaves the graph's list."""
        # Spinning meanwhile: the probe takes what the driver applies (its queue is bounded).
        assert self.graph.probe.spin_until(lambda: not self.process.alive(), timeout), \
            f'{self.target}: the node ran on'
        code = self.process.popen.wait()
        stderr = self.process.stderr()
        self.graph.processes.remove(self.process)  # exited non-zero on purpose
        assert self.injected_at() is not None, f'{self.target}: never called\n{stderr}'
        assert code == 1, f'{self.target}: exit {code}\n{stderr}'
        assert 'InjectedFaultError' in stderr and self.target in stderr, stderr
        assert 'shutdown failed' not in stderr, stderr  # the vent hook ran through
        return stderr


def test_an_exception_in_any_callback_takes_its_node_down_loudly_and_vented(graph, tmp_path,
                                                                            reliability):
    probe = graph.probe
    config = str(write_stack(tmp_path, 'rel', [{'name': 'seg0',
                                                'material': 'dragon_skin_10_slow'}]))
    other = str(write_stack(tmp_path, 'rel2', [{'name': 'seg0',
                                                'material': 'dragon_skin_10_slow'}]))
    rel, rel2 = SegmentNames('rel', 'seg0'), SegmentNames('rel2', 'seg0')
    ns = rel.namespace
    driver = graph.start('skin_driver', 'driver', name='driver',
                         params={'config': config, 'backend': 'sim', 'seed': 3})
    graph.start('skin_estimation', 'estimator', name='estimator', params={'config': config},
                namespace=ns)
    reference = {'config': config, 'profile': 'steps', 'points': [0.0, 1.0, 0.0],
                 'autostart': True}
    graph.start('skin_control', 'reference', name='reference', params=reference)
    # By the driver's stamps: a vent is timed where it happened.
    applied = probe.collect_stamped(Float64MultiArray, rel.pressure_applied, 100,
                                    lambda m: list(m.data))

    # Nodes that hold no actuators: each dies on its own a moment after it starts.
    alone = [
        ('driver (timer publishing actuation/owner)', Injected(
            graph, 'driver2', 'skin_driver.driver', 'Driver._publish_owners', 40,
            {'config': other, 'backend': 'sim'})),
        # Beside the stack's estimator, on its driver's readings; it dies before it has a
        # geometry, so before it publishes anything.
        ('estimator (sensors/raw subscription)', Injected(
            graph, 'estimator2', 'skin_estimation.estimator', 'Estimator._on_raw', 5,
            {'config': config}, ns, 'estimator_injected')),
        ('reference (publishing timer)', Injected(
            graph, 'reference2', 'skin_control.reference', 'Reference._tick', 5,
            {'config': other})),
        ('tip (publishing timer)', Injected(
            graph, 'tip', 'skin_control.tip', 'Tip._tick', 5, {'config': other})),
        ('viz (update timer)', Injected(
            graph, 'viz', 'skin_viz.viz', 'Viz._tick', 5, {'config': other})),
        # Disabled, its control timer is stopped (issue 27): its diagnostics timer runs.
        ('controller (diagnostics timer)', Injected(
            graph, 'controller_timer', 'skin_control.controller', 'Controller._diagnose', 2,
            {'config': other}, rel2.namespace)),
        ('recorder (flush timer)', Injected(
            graph, 'recorder', 'skin_bag.recorder', 'Recorder._flush', 3,
            {'config': config, 'output': str(tmp_path / 'injected_bag'), 'flush_period': 0.5})),
        # Not a ROS node: its serve loop's exception leaves main() (after venting, in serve's
        # finally) with Python's own traceback.
        ('device twin (serve loop)', Injected(
            graph, 'twin', 'skin_driver.device', 'Bridge.tick', 10, {})),
        ('player (play thread)', Injected(
            graph, 'player', 'skin_bag.player', 'Player._play_once', 0,
            {'bag': str(REPO / 'bags' / 'dragon')})),
    ]
    for what, injected in alone:
        injected.wait_down()
        outcome = 'exit 1 after the vent hook ran, the fault named on stderr'
        if what.startswith('device twin'):
            outcome = 'exit 1, the fault and its traceback on stderr (serve vents on the way out)'
        if what.startswith('recorder'):
            # The vent hook of the recorder closes the bag: it is complete, as after a SIGINT.
            assert open_bag(tmp_path / 'injected_bag').topics, 'an empty bag'
            outcome += '; the bag closed complete (no recover needed)'
        reliability.row('thread', f'{what}: an exception in the callback', outcome, ok=True)

    def vented_after(injected: Injected) -> float:
        at = injected.injected_at()
        assert probe.spin_until(lambda: any(t > at and not any(v) for t, v in applied), 5.0)
        return next(t for t, v in applied if t > at and not any(v)) - at

    def released(who: str) -> bool:
        return f'release by {rel.node(who)}: released' in driver.stdout() + driver.stderr()

    # The controller, enabled and commanding, fails in its control period. The model it needs
    # is the learner's; the learners below are the injected ones, so the probe gives it.
    spec = load_experiment(config).segments[0]
    model = SegmentModel(radius=spec.radius, length=spec.length, rest_lengths=[0.1] * 4,
                         bending_stiffness=spec.bending_stiffness,
                         stiffness_source=SegmentModel.CONFIGURED)
    model_pub = probe.node.create_publisher(SegmentModel, rel.model, LATCHED_QOS)
    model_pub.publish(model)
    controller = Injected(graph, 'controller_step', 'skin_control.controller',
                          'Controller._step', 20, {'config': config}, ns)
    enable = probe.node.create_client(SetBool, rel.controller(CONTROLLER_ENABLE))
    assert probe.spin_until(enable.service_is_ready, 30.0)
    deadline = time.monotonic() + 30.0
    while True:  # until the controller has the model, the curvature and the reference
        response = probe.call(enable, SetBool.Request(data=True), idempotent=True)
        if response.success or time.monotonic() > deadline:
            break
        probe.spin_for(0.2)
    assert response.success, response.message
    controller.wait_down()
    vented = vented_after(controller)
    assert released('controller'), driver.stdout()
    reliability.row('thread', 'controller: an exception in the control period (enabled, '
                    'commanding)', 'exit 1; vented and released by its vent hook, not by the '
                    "driver's watchdog", vented, 's', COMMAND_TIMEOUT)
    # Services: the controller's enable, the estimator's learn_geometry (on the other robot,
    # whose own estimator is gone, so that it alone serves the name).
    services = [
        ('controller: an exception in the enable service', Injected(
            graph, 'controller_enable', 'skin_control.controller', 'Controller._enable', 0,
            {'config': config}, ns), SetBool, rel.controller(CONTROLLER_ENABLE),
         SetBool.Request(data=True)),
        ('estimator: an exception in the learn_geometry service', Injected(
            graph, 'estimator_service', 'skin_estimation.estimator',
            'Estimator._learn_geometry', 0, {'config': other}, rel2.namespace), LearnGeometry,
         rel2.learn_geometry, LearnGeometry.Request()),
    ]
    for what, injected, kind, name, request in services:
        client = probe.node.create_client(kind, name)
        assert probe.spin_until(client.service_is_ready, 30.0), name
        client.call_async(request)
        injected.wait_down()
        reliability.row('thread', what, 'exit 1 after the vent hook ran, the fault named on '
                        'stderr', ok=True)

    # The learner: in its goal callback, in its goal's coroutine, and in a stream callback of a
    # running goal (holding the actuators).
    goal_params = {'config': config}
    for what, target, holding in (
            ('goal callback', 'Learner._on_goal', False),
            ('learn_stiffness goal (execute callback)', 'Learner._execute', True),
            ('step feedback of a running goal (stream callback)', 'Learner._feedback', True)):
        learner = Injected(graph, target.split('.')[1].strip('_'), 'skin_estimation.learner',
                           target, 0, goal_params, ns)
        client = ActionClient(probe.node, LearnStiffness, rel.learn_stiffness)
        assert probe.spin_until(client.server_is_ready, 30.0)
        deadline = time.monotonic() + 30.0
        while learner.process.alive() and learner.injected_at() is None:
            goal = client.send_goal_async(LearnStiffness.Goal(actuators=[4]))
            # Refused until the learner has the geometry and fresh streams: ask again.
            probe.spin_until(lambda g=goal, n=learner: g.done() and not g.result().accepted
                             or n.injected_at() is not None, 3.0)
            assert time.monotonic() < deadline, 'the learner never took the goal'
        learner.wait_down()
        outcome = 'exit 1 after the vent hook, the fault named on stderr'
        figure = target_s = float('nan')
        if holding:
            assert probe.spin_until(lambda: released('learner'), 5.0), driver.stdout()
            outcome = 'exit 1; vented and released by its vent hook'
            figure, target_s = vented_after(learner), COMMAND_TIMEOUT
        reliability.row('thread', f'learner: an exception in the {what}', outcome, figure,
                        's' if holding else '', target_s)
        client.destroy()


def children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            found |= {int(c) for c in (task / 'children').read_text().split()}
        except FileNotFoundError:
            continue  # a thread that ended while the tasks were listed
    return found


def test_the_viz_web_viewer_killed_is_started_again(graph, reliability):
    probe = graph.probe
    diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS, 50)
    viz = graph.start('skin_viz', 'viz', name='viz', params={'web': True, 'web_port': 0,
                                                              'grpc_port': 0, 'rate': 5.0})

    def status(key: str) -> str:
        for array in reversed(diagnostics):
            for item in array.status:
                if item.name == status_name('viz', RobotNames('skin').label(STACK_SUBJECT)):
                    return status_values(item).get(key, '')
        return ''

    assert probe.spin_until(lambda: bool(status('web_url')), 60.0), viz.stderr()
    url = status('web_url')
    port = int(re.match(r'http://127\.0\.0\.1:(\d+)/', url).group(1))
    (viewer,) = children(viz.pid)
    os.kill(viewer, signal.SIGKILL)  # the viewer this test's viz node started
    killed = time.monotonic()

    def serving() -> bool:
        new = children(viz.pid) - {viewer}
        if not new:
            return False
        with socket.socket() as client:
            return client.connect_ex(('127.0.0.1', port)) == 0

    assert probe.spin_until(serving, 30.0), f'the web viewer was not started again\n' \
                                            f'{viz.stderr()}'
    restarted = time.monotonic() - killed
    assert probe.spin_until(lambda: status('web_restarts') == '1', 10.0)
    assert viz.alive() and f'the rerun web viewer exited with {-signal.SIGKILL}' in viz.stderr()
    reliability.row('thread', 'viz: its Rerun web viewer (a child process) killed',
                    'logged as an ERROR and started again on the same ports; WARN on '
                    '/diagnostics with the count', restarted, 's', 20.0)
