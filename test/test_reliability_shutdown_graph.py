"""
Reliability, clean shutdown: SIGINT and SIGTERM of every installed executable while it works.

Each must exit 0 with no traceback; a node commanding actuators must vent them on the way out
itself (a release the driver logs, the vent applied sooner than the driver's watchdog would),
and a driver must vent its device (the serial twin is left with nothing for its own watchdog to
do). One graph per signal: three robots, one per driver backend, the sim one with every node.
"""

from __future__ import annotations

import json
from pathlib import Path
import re
import signal
import time

import pytest
from rclpy.action import ActionClient
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from skin_interfaces.action import LearnStiffness
from skin_interfaces.msg import SegmentModel
from skin_model.units import PSI
from skin_ros.names import CONTROLLER_ENABLE, SegmentNames
from skin_ros.qos import LATCHED_QOS
from skin_testing.control_stack import write_stack
from skin_testing.workspace import REPO

pytestmark = pytest.mark.graph

SIGNALS = [signal.SIGINT, signal.SIGTERM]
COMMAND_TIMEOUT = 0.5  # the driver's default, s
HOST_TIMEOUT = 0.5  # the twin's default, s
#: What the twin prints when its own watchdog vents.
TWIN_VENTED = 'host silent for'
HELD = [0.0, 0.0, 0.0, 103421.0]  # 15 psi in whole Pa, as the serial line carries it


def stop(process, sig, probe) -> str:
    """Signal ``process``; assert it exits 0 without a traceback; return its stderr."""
    process.send_signal(sig)
    # Spinning meanwhile: the probe takes what the driver applies (its queue is bounded).
    probe.spin_until(lambda: not process.alive(), 15.0)
    code = process.stop(sig)  # only collects the exit code when the process is gone
    stderr = process.stderr()
    assert code == 0, f'{process.name} exited with {code} on {sig.name}:\n{stderr}'
    assert 'Traceback' not in stderr + process.stdout(), f'{process.name}:\n{stderr}'
    return stderr


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_every_executable_exits_0_and_vents_on_a_stop_signal(graph, tmp_path, reliability, sig):
    probe = graph.probe
    name = sig.name
    configs = {robot: str(write_stack(tmp_path, robot, [{'name': 'seg0',
                                                          'material': 'dragon_skin_10_slow'}]))
               for robot in ('sim', 'ser', 'iic')}
    link = tmp_path / 'twin_tty'
    twin = graph.start('skin_driver', 'device', '--config', configs['ser'], '--link', str(link),
                       name='device')
    twin.wait_for_output('/dev/pts/')
    drivers = {
        'sim': graph.start('skin_driver', 'driver', name='driver_sim',
                           params={'config': configs['sim'], 'backend': 'sim'}),
        'serial': graph.start('skin_driver', 'driver', name='driver_serial',
                              params={'config': configs['ser'], 'backend': 'serial',
                                      'port': str(link)}),
        'i2c': graph.start('skin_driver', 'driver', name='driver_i2c',
                           params={'config': configs['iic'], 'backend': 'i2c',
                                   'i2c_bus': 'sim'}),
    }
    sim = {'config': configs['sim']}
    segment = SegmentNames('sim', 'seg0')
    ns = segment.namespace
    nodes = {
        'estimator': graph.start('skin_estimation', 'estimator', name='estimator', params=sim,
                                 namespace=ns),
        'learner': graph.start('skin_estimation', 'learner', name='learner', params=sim,
                               namespace=ns),
        'controller': graph.start('skin_control', 'controller', name='controller',
                                  params={**sim, 'mode': 'ff_fb'}, namespace=ns),
        'reference': graph.start('skin_control', 'reference', name='reference',
                                 params={**sim, 'profile': 'steps', 'autostart': True,
                                         'points': [0.0, 1.0, 0.0]}),
        'tip': graph.start('skin_control', 'tip', name='tip', params={'config': configs['iic']}),
        'viz': graph.start('skin_viz', 'viz', name='viz', params=sim),
    }
    # By the driver's stamps: a vent is timed where it happened.
    applied = {robot: probe.collect_stamped(Float64MultiArray,
                                            SegmentNames(robot, 'seg0').pressure_applied,
                                            100, lambda m: list(m.data))
               for robot in ('sim', 'ser')}
    models = probe.collect(SegmentModel, segment.model, LATCHED_QOS)

    def vented_since(stream, since: float) -> float:
        assert probe.spin_until(lambda: any(t > since and not any(v) for t, v in stream), 5.0)
        return next(t for t, v in stream if t > since and not any(v)) - since

    def released(who: str) -> bool:
        driver = drivers['sim']
        return f'release by {segment.node(who)}: released' in driver.stdout() + driver.stderr()

    def vents_itself(process, who: str) -> None:
        signalled = time.time()
        stop(process, sig, probe)
        vented = vented_since(applied['sim'], signalled)
        assert probe.spin_until(lambda: released(who), 5.0), drivers['sim'].stderr()
        reliability.row('shutdown', f'{name} to the {who} while it commands the actuators',
                        'exit 0, no traceback; vented and released itself, before the '
                        "driver's watchdog would have", vented, 's', COMMAND_TIMEOUT)

    # The controller, enabled and tracking.
    enable = probe.node.create_client(SetBool, segment.controller(CONTROLLER_ENABLE))
    assert probe.spin_until(lambda: enable.service_is_ready() and bool(models), 60.0)
    deadline = time.monotonic() + 30.0
    request = SetBool.Request(data=True)
    while not (response := probe.call(enable, request, idempotent=True)).success:
        assert time.monotonic() < deadline, response.message  # until it has every input
        probe.spin_for(0.2)
    assert probe.spin_until(lambda: applied['sim'] and any(applied['sim'][-1][1]), 10.0)
    vents_itself(nodes.pop('controller'), 'controller')

    # The learner, holding a step of its learning sequence.
    client = ActionClient(probe.node, LearnStiffness, segment.learn_stiffness)
    assert probe.spin_until(client.server_is_ready, 10.0)
    goal = client.send_goal_async(LearnStiffness.Goal(actuators=[4]))
    assert probe.spin_until(goal.done, 10.0) and goal.result().accepted
    assert probe.spin_until(lambda: any(applied['sim'][-1][1]), 10.0)
    vents_itself(nodes.pop('learner'), 'learner')

    for who, process in nodes.items():
        stop(process, sig, probe)
        reliability.row('shutdown', f'{name} to the {who}', 'exit 0, no traceback', ok=True)
    for backend in ('sim', 'i2c'):
        stop(drivers[backend], sig, probe)
        reliability.row('shutdown', f'{name} to the driver ({backend} backend)',
                        'exit 0, no traceback (the simulated device is inside it)', ok=True)

    # The serial driver, holding a pressure on the twin: it must vent the device itself.
    commands = probe.node.create_publisher(Float64MultiArray,
                                           SegmentNames('ser', 'seg0').pressure_command, 10)

    def command_until(condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            commands.publish(Float64MultiArray(data=HELD))
            if probe.spin_until(condition, 0.1):
                return True
        return False

    assert command_until(lambda: bool(applied['ser']) and applied['ser'][-1][1] == HELD, 20.0)
    # The twin says when its own watchdog vents (a host stalled on a loaded machine, too): only
    # what it says after the driver's stop counts.
    before = twin.stderr().count(TWIN_VENTED)
    stop(drivers['serial'], sig, probe)
    # Longer than the twin's own watchdog: had the driver left the device pressurised, the
    # twin would have vented on its own by now, and said so.
    probe.spin_for(HOST_TIMEOUT + 0.3)
    stderr = stop(twin, sig, probe)
    match = re.search(r'stopped after (\d+) requests', stderr)
    assert match and int(match.group(1)) > 0, stderr
    reliability.row('shutdown', f'{name} to the driver (serial backend, to the device twin) '
                    'holding a pressure', 'exit 0, no traceback; it vented the device itself '
                    "(the twin's watchdog had nothing to do after it)",
                    float(stderr.count(TWIN_VENTED) - before), 'vents', 0.0)
    reliability.row('shutdown', f'{name} to the device twin (skin_driver device)',
                    'exit 0, no traceback, its counters printed', ok=True)


SHORT = ['control=[{name: ff_fb, mode: ff_fb}]', 'learn.actuators=[4]',
         f'learn.pressures=[{15 * PSI:.0f}, {22 * PSI:.0f}]']


def test_sigterm_to_a_session_while_learning_vents_and_exits_0(graph, tmp_path, reliability):
    output = tmp_path / 'sessions'
    session = graph.start('skin_bringup', 'session',
                          str(REPO / 'skin_bringup' / 'config' / 'paper' / 'dragon.yaml'),
                          '--no-record', *[a for o in SHORT for a in ('-p', o)],
                          '--output', str(output), name='session')
    # A step's line comes while the learner holds its pressure.
    session.wait_for_output('step 1/2', timeout=120.0)
    stop(session, signal.SIGTERM, graph.probe)
    assert 'session interrupted' in session.stdout()
    (folder,) = [p for p in Path(output).iterdir() if p.is_dir()]
    summary = json.loads((folder / 'summary.json').read_text())
    assert summary['outcome'] == 'interrupted'
    assert summary['peak_applied_pressure'] > 10 * PSI, summary  # it was pressurised
    reliability.row('shutdown', 'SIGTERM to a session while it learns (pressurised)',
                    'exit 0, no traceback, "session interrupted"; every node stopped in order',
                    summary['final_applied_pressure'] / PSI, 'psi at the end', 0.0)
