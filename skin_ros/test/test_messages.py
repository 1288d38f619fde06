"""Plain tests of skin_ros.messages: curvature, geometry and model messages built and read back."""

from __future__ import annotations

from dataclasses import replace
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3Stamped
import pytest

from skin_interfaces.msg import SegmentGeometry, SegmentModel
from skin_interfaces.srv import LearnGeometry
from skin_model.defaults import default_segment
from skin_model.geometry import RestGeometry
from skin_model.segment_model import Geometry, Model, Stiffness, StiffnessSource
from skin_ros.messages import (
    curvature_message,
    curvature_of,
    curvature_values,
    fill_geometry,
    geometry_message,
    geometry_of,
    model_message,
    model_of,
)
from skin_ros.names import SegmentNames

FRAME = SegmentNames('skin', 'seg0').frame
STAMP = Time(sec=12, nanosec=250_000_000)
GEOMETRY = Geometry(0.0175, 0.1, (0.099, 0.1, 0.101, 0.1), 0.4)


def test_curvature_round_trip():
    msg = curvature_message(STAMP, FRAME, (1.5, -2.25))
    assert isinstance(msg, Vector3Stamped)
    assert msg.header.stamp == STAMP and msg.header.frame_id == FRAME
    assert (msg.vector.x, msg.vector.y, msg.vector.z) == (1.5, -2.25, 0.0)
    assert curvature_of(msg) == (1.5, -2.25)
    assert curvature_values(msg, 0.0175) == (1.5, -2.25)


def test_curvature_of_does_not_judge_and_curvature_values_does():
    msg = curvature_message(STAMP, FRAME, (math.inf, 0.0))
    assert curvature_of(msg) == (math.inf, 0.0)
    with pytest.raises(ValueError, match='not finite'):
        curvature_values(msg, 0.0175)


@pytest.mark.parametrize(('kx', 'ky', 'match'), [
    (math.nan, 0.0, r'\(nan, 0.0\) is not finite \(1/m\)'),
    (0.0, -math.inf, r'is not finite \(1/m\)'),
    (1e6, 0.0, r'bends tighter than the segment is thick \(\|kappa\| <= 1/r = 57.1 1/m\)'),
    (0.0, -58.0, 'bends tighter'),
])
def test_curvature_values_refuse_what_no_segment_can_bend(kx, ky, match):
    with pytest.raises(ValueError, match=match):
        curvature_values(curvature_message(STAMP, FRAME, (kx, ky)), 0.0175)


def test_curvature_values_take_a_bend_up_to_one_over_r():
    assert curvature_values(curvature_message(STAMP, FRAME, (-57.0, 3.0)), 0.0175) == (-57.0, 3.0)


def test_geometry_round_trip():
    msg = geometry_message(GEOMETRY, STAMP, FRAME)
    assert isinstance(msg, SegmentGeometry)
    assert msg.header.stamp == STAMP and msg.header.frame_id == FRAME
    assert (msg.radius, msg.length, msg.curvature_offset) == (0.0175, 0.1, 0.4)
    assert list(msg.rest_lengths) == [0.099, 0.1, 0.101, 0.1]
    assert geometry_of(msg) == GEOMETRY


def test_a_learn_geometry_reply_carries_the_same_fields():
    response = LearnGeometry.Response()
    fill_geometry(response, GEOMETRY)
    assert geometry_of(response) == GEOMETRY


def test_a_rest_geometry_takes_its_offset():
    rest = RestGeometry(0.0175, 0.1, (0.099, 0.1, 0.101, 0.1))
    assert Geometry.of(rest, 0.4) == GEOMETRY


@pytest.mark.parametrize('stiffness', [
    Stiffness(0.06),
    Stiffness(0.065, 0.004, 12, StiffnessSource.LEARNED),
    Stiffness(0.07, 0.0, 30, StiffnessSource.ADAPTED),
])
def test_model_round_trip(stiffness):
    model = Model(GEOMETRY, stiffness)
    msg = model_message(model, STAMP, FRAME)
    assert isinstance(msg, SegmentModel)
    assert msg.header.stamp == STAMP and msg.header.frame_id == FRAME
    assert msg.bending_stiffness == stiffness.value
    assert msg.bending_stiffness_std == stiffness.std
    assert msg.stiffness_samples == stiffness.samples
    assert msg.stiffness_source == stiffness.source
    assert model_of(msg) == model
    assert geometry_of(msg) == GEOMETRY


def test_the_stiffness_sources_are_the_message_constants():
    assert StiffnessSource.CONFIGURED == SegmentModel.CONFIGURED
    assert StiffnessSource.LEARNED == SegmentModel.LEARNED
    assert StiffnessSource.ADAPTED == SegmentModel.ADAPTED


def test_a_model_message_gives_the_control_model_feedforward_needs():
    surfaces = default_segment().skin.actuators
    msg = model_message(Model(GEOMETRY, Stiffness(0.065)), STAMP, FRAME)
    control = model_of(msg).control_model(surfaces)
    assert (control.radius, control.length, control.bending_stiffness) == (0.0175, 0.1, 0.065)
    assert control.surfaces == tuple(surfaces)
    assert model_of(msg).control_model(surfaces, 0.06).bending_stiffness == 0.06
    broken = model_message(Model(replace(GEOMETRY, radius=0.0), Stiffness(0.065)), STAMP, FRAME)
    with pytest.raises(ValueError, match='radius'):
        model_of(broken).control_model(surfaces)
