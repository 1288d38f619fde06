"""ResentCall: an idempotent request whose answer is lost is sent again, only until answered."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from std_srvs.srv import SetBool

from skin_interfaces.srv import ClaimActuation
from skin_model.config import load_experiment
from skin_ros.actuation import ActuationClient
from skin_ros.calls import ResentCall
from skin_ros.names import RobotNames
from skin_ros.segment import SegmentContext
from skin_testing.fixtures import open_ros

ros = pytest.fixture(open_ros, name='ros')
SEG = RobotNames('skin').segment('seg0')


class LossyServer:
    """
    Answers every request but the first ``lose`` ones, as Fast DDS does to a client it has not
    matched yet (the lost requests are served and their answers never leave).
    """

    def __init__(self, node, srv_type, name, lose, answer):
        self.requests = []
        self.never = Future()
        self.lose = lose
        self.answer = answer
        node.create_service(srv_type, name, self._serve, callback_group=ReentrantCallbackGroup())

    async def _serve(self, request, response):
        self.requests.append(request)
        if len(self.requests) <= self.lose:
            await self.never
        return self.answer(request, response, len(self.requests))


def enable_answer(request, response, copy):
    response.success, response.message = True, f'copy {copy}'
    return response


def setup(ros, lose):
    node = ros.add(rclpy.create_node('calls', context=ros.context))
    server = LossyServer(node, SetBool, 'enable', lose, enable_answer)
    client = node.create_client(SetBool, 'enable')
    assert ros.spin_until(client.service_is_ready, 5.0)
    return node, server, client


def test_a_lost_answer_is_asked_again_and_the_first_answer_ends_the_copies(ros):
    node, server, client = setup(ros, lose=1)
    call = ResentCall(node, client, SetBool.Request(data=True), resend_after=0.2)
    assert ros.spin_until(call.done, 5.0)
    assert call.result().message == 'copy 2' and call.sent == 2
    ros.spin_for(0.6)  # three more periods: no copy goes out after the answer
    assert len(server.requests) == 2
    server.never.cancel()


def test_an_answered_call_is_sent_once(ros):
    node, server, client = setup(ros, lose=0)
    call = ResentCall(node, client, SetBool.Request(data=True), resend_after=0.2)
    assert ros.spin_until(call.done, 5.0)
    ros.spin_for(0.5)
    assert call.sent == 1 and len(server.requests) == 1 and call.result().message == 'copy 1'


def test_a_closed_call_sends_no_more_and_drops_late_answers(ros):
    node, server, client = setup(ros, lose=2)
    call = ResentCall(node, client, SetBool.Request(data=True), resend_after=0.2)
    assert ros.spin_until(lambda: len(server.requests) == 2, 5.0)
    call.close()
    server.never.cancel()  # the lost answers now go out: to nobody waiting
    ros.spin_for(0.6)
    assert len(server.requests) == 2 and not call.done()


@pytest.mark.parametrize('resend_after', [0.0, -1.0, float('nan')])
def test_a_resend_period_that_is_not_positive_is_refused(ros, resend_after):
    node, _, client = setup(ros, lose=0)
    with pytest.raises(ValueError, match='resend_after: must be > 0 s'):
        ResentCall(node, client, SetBool.Request(data=True), resend_after=resend_after)


def test_a_claim_whose_grant_is_lost_is_granted_by_a_copy(ros):
    # The driver grants the same claimant again ('already held'): the copy's answer is the
    # grant, within the claim's timeout, where one lost answer used to void the enable.
    node = ros.add(rclpy.create_node('driver', namespace=SEG.namespace, context=ros.context))

    def grant(request, response, copy):
        response.success, response.owner = True, request.claimant
        response.message = 'granted' if copy == 1 else 'already held'
        return response

    driver = LossyServer(node, ClaimActuation, SEG.claim, 1, grant)
    controller = ros.add(rclpy.create_node('controller', namespace=SEG.namespace,
                                           context=ros.context))
    experiment = load_experiment('')
    client = ActuationClient(controller, SegmentContext(experiment, experiment.segments[0], ''),
                             on_lost=lambda reason: None, callback_group=ReentrantCallbackGroup())
    assert ros.spin_until(client.driver_serves, 5.0)
    future = ros.executor.create_task(client.claim())
    assert ros.spin_until(future.done, 5.0)
    result = future.result()
    assert result.granted and result.message == 'already held' and client.holding
    assert len(driver.requests) == 2
    driver.never.cancel()
