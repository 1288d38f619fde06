"""Replay configures each node from the node's own parameter declarations, as recorded."""

from __future__ import annotations

from pathlib import Path

import pytest

from skin_bag.recording import Session, SessionError
from skin_bag.replay import replay_estimator
from skin_bag.replay.nodes import recorded_parameters
from skin_ros.declarations.controller_parameters import ControllerParameters
from skin_ros.declarations.learner_parameters import LearnerParameters
from skin_ros.names import node_name
from skin_ros.parameter_spec import defaults

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'dragon'


@pytest.fixture(scope='module')
def loaded():
    return Session.load(BAG)


@pytest.fixture
def session(loaded, monkeypatch):
    # Each test changes the recorded parameters of its own copy.
    monkeypatch.setattr(loaded, 'parameters', {node: dict(values) for node, values in
                                               loaded.parameters.items()})
    return loaded


def node(session, name):
    return next(n for n in session.parameters if n.endswith(node_name('', name)))


def test_recorded_values_are_taken_and_the_nodes_other_parameters_left_out(session):
    learner = node(session, 'learner')
    assert 'use_sim_time' in session.parameters[learner]
    session.parameters[learner]['settle_window'] = 0.5
    session.parameters[learner]['rest_timeout'] = 4.0
    params = recorded_parameters(session, learner, LearnerParameters)
    assert params.settings.criteria.window == 0.5 and params.settings.rest_timeout == 4.0
    assert params.settle_timeout == session.parameters[learner]['settle_timeout']


def test_a_declared_parameter_not_recorded_takes_its_declared_default(session):
    controller = node(session, 'ff_fb')
    del session.parameters[controller]['feedback_hold']
    params = recorded_parameters(session, controller, ControllerParameters)
    assert params.feedback_hold == defaults(ControllerParameters).feedback_hold == 0.4


def test_a_recorded_value_the_declaration_refuses_names_node_and_parameter(session):
    estimator = node(session, 'estimator')
    session.parameters[estimator]['alpha'] = 2.0
    segment = next(s for s in session.segments.values() if s.raw)
    with pytest.raises(SessionError, match=f'{estimator} recorded alpha: must lie in'):
        replay_estimator(session, segment)
