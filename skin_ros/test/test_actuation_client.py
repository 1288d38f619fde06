"""Tier 2 across packages: the skin_ros actuation client against the real driver (sim backend)."""

from __future__ import annotations

import math

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from std_srvs.srv import Trigger

from skin_driver.driver import Driver
from skin_model.config import load_experiment
from skin_ros.actuation import ActuationClient, ActuationError
from skin_ros.names import RobotNames
from skin_ros.qos import OWNER_LEASE
from skin_ros.segment import SegmentContext
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
PRESSURES = (0.0, 0.0, 0.0, 80e3)
ROBOT = RobotNames('skin')
SEG = ROBOT.segment('seg0')
CONTROLLER = SEG.node('controller')


def client_node(ros, name, **kwargs):
    node = ros.add(rclpy.create_node(name, namespace=SEG.namespace, context=ros.context))
    experiment = load_experiment('')
    context = SegmentContext(experiment, experiment.segments[0], '')
    lost: list[str] = []
    client = ActuationClient(node, context, on_lost=lost.append,
                             callback_group=ReentrantCallbackGroup(), **kwargs)
    return node, client, lost


def claim(ros, client):
    future = ros.executor.create_task(client.claim())
    assert ros.spin_until(future.done, 5.0)
    return future.result()


def test_claim_command_feed_vent_release(ros):
    driver = ros.add(Driver(context=ros.context))
    _, client, lost = client_node(ros, 'controller')
    plant = driver.backend.plant
    with pytest.raises(ActuationError, match=f'does not hold the actuators of {SEG.label}'):
        client.command(PRESSURES)
    result = claim(ros, client)
    assert result.granted and result.owner == CONTROLLER and client.holding
    assert ros.spin_until(lambda: client.owner == CONTROLLER, 2.0)
    sent = client.command([0.0, math.nan, -5.0, 1e9])  # bounded, NaN vents
    assert sent == (0.0, 0.0, 0.0, driver.gate.max_pressure) and client.commands_clamped == 1
    client.command(PRESSURES)
    assert ros.spin_until(lambda: plant.regulator(0, 3).setpoint == 80e3, 2.0)
    # Nothing new is commanded for three command timeouts: the client keeps the watchdog fed.
    ros.spin_for(1.5)
    assert plant.regulator(0, 3).setpoint == 80e3
    assert driver.gate.segments[0].timeouts == 0 and driver.gate.owners()[0] == client.me
    client.release()
    assert not client.holding
    assert ros.spin_until(lambda: client.owner == '' and plant.regulator(0, 3).setpoint == 0.0,
                          2.0)
    assert lost == []


def test_a_second_claimant_is_refused_and_a_revoked_claim_is_reported(ros):
    ros.add(Driver(context=ros.context))
    _, learner, _ = client_node(ros, 'learner')
    _, controller, lost = client_node(ros, 'controller')
    assert claim(ros, controller).granted
    controller.command(PRESSURES)
    refused = claim(ros, learner)
    assert not refused.granted and f'held by {CONTROLLER}' in refused.message
    assert not learner.holding
    estop = ros.helper.create_client(Trigger, ROBOT.estop)
    assert ros.spin_until(estop.service_is_ready, 5.0)
    ros.spin_until(lambda: controller.owner == controller.me, 2.0)
    future: Future = estop.call_async(Trigger.Request())
    assert ros.spin_until(lambda: future.done() and bool(lost), 5.0)
    assert f'took back the actuators of {SEG.label}' in lost[0] and not controller.holding
    with pytest.raises(ActuationError):
        controller.command(PRESSURES)


def test_no_driver_is_said_at_once(ros):
    _, client, _ = client_node(ros, 'controller')
    result = claim(ros, client)
    assert not result.granted
    assert f'no driver serves {SEG.claim}' in result.message


def test_a_driver_that_stops_answering_voids_the_claim(ros):
    # A driver that was killed, or whose executor hangs, says nothing more on actuation/owner;
    # a driver started after it knows nothing of the claim and would take the client's commands.
    # The lease on actuation/owner (OWNER_QOS) tells the client its grant is void.
    driver = ros.add(Driver(context=ros.context))
    _, client, lost = client_node(ros, 'controller')
    assert claim(ros, client).granted
    client.command(PRESSURES)
    assert ros.spin_until(lambda: client.owner == client.me, 2.0)
    ros.spin_for(2.0 * OWNER_LEASE)  # a live driver keeps the lease: the claim stays
    assert client.holding and lost == []
    ros.executor.remove_node(driver)  # its timers stop, as when the process dies
    assert ros.spin_until(lambda: bool(lost), 3.0 * OWNER_LEASE), 'the claim outlived its driver'
    assert f'the driver that granted the actuators of {SEG.label} is gone' in lost[0]
    assert not client.holding and client.owner == ''
    with pytest.raises(ActuationError):
        client.command(PRESSURES)
    ros.executor.add_node(driver)  # for the fixture's clean-up
