"""The Foxglove side of skin_viz: the shipped layout reads what the stack publishes; addresses."""

from __future__ import annotations

import json
from pathlib import Path
import re

import pytest

from skin_ros.declarations.viz_parameters import VizParameters
from skin_ros.names import DIAGNOSTICS, RobotNames
from skin_ros.parameter_spec import check_values, ParameterError

LAYOUT = Path(__file__).resolve().parents[1] / 'foxglove' / 'skin.json'
ROBOT = RobotNames('skin')
SEGMENTS = ('seg0', 'seg1')
#: topic -> the message fields a panel may read (its type's, as the stack publishes it).
FIELDS = {
    **{ROBOT.segment(s).curvature: r'vector\.[xy]' for s in SEGMENTS},
    **{ROBOT.segment(s).curvature_reference: r'vector\.[xy]' for s in SEGMENTS},
    **{ROBOT.segment(s).pressure_measured: r'data\[[0-3]\]' for s in SEGMENTS},
    **{ROBOT.segment(s).pressure_command: r'data\[[0-3]\]' for s in SEGMENTS},
}
SHOWN = {ROBOT.markers, ROBOT.tip_target, DIAGNOSTICS,
         *(ROBOT.segment(s).tip_pose for s in SEGMENTS),
         *(ROBOT.segment(s).ground_truth_tip_pose for s in SEGMENTS)}


def _layout() -> dict:
    return json.loads(LAYOUT.read_text())


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node['first']) + _panels(node['second'])


def test_every_panel_in_the_tree_is_configured_and_every_configuration_is_shown():
    layout = _layout()
    assert sorted(_panels(layout['layout'])) == sorted(layout['configById'])


def test_the_3d_panel_draws_the_markers_and_tip_poses_in_the_base_frame():
    panel = _layout()['configById']['3D!skin']
    assert panel['followTf'] == ROBOT.base_frame
    assert panel['layers']['grid']['frameId'] == ROBOT.base_frame
    assert set(panel['topics']) <= SHOWN
    assert ROBOT.markers in panel['topics']
    assert panel['publish']['pointTopic'] == ROBOT.tip_target


def test_each_segment_has_its_curvature_and_pressure_plot_of_topics_the_stack_publishes():
    panels = _layout()['configById']
    for segment in SEGMENTS:
        names = ROBOT.segment(segment)
        curvature = [p['value'] for p in panels[f'Plot!{segment}curvature']['paths']]
        assert f'{names.curvature}.vector.x' in curvature
        assert f'{names.curvature_reference}.vector.y' in curvature
        pressure = [p['value'] for p in panels[f'Plot!{segment}pressure']['paths']
                    if p['enabled']]
        assert pressure == [f'{names.pressure_measured}.data[{i}]' for i in range(4)]
    for key, panel in panels.items():
        for path in panel.get('paths', []):
            topic, _, field = path['value'].partition('.')
            # A topic name holds no dot; the first one starts the message path.
            assert topic in FIELDS, f'{key}: {topic} is not a stream of the stack'
            assert re.fullmatch(FIELDS[topic], field), f'{key}: {topic} has no field {field}'


@pytest.mark.parametrize('address', ['localhost', '127.0.0.256', '', 'ws://127.0.0.1'])
def test_a_foxglove_address_that_is_no_ip_address_is_refused_naming_the_field(address):
    with pytest.raises(ParameterError, match=r'foxglove_address: expected an IPv4 or IPv6'):
        check_values(VizParameters, {'config': '', 'foxglove_address': address})


@pytest.mark.parametrize('address', ['127.0.0.1', '0.0.0.0', '::1'])
def test_ip_addresses_are_taken_for_the_foxglove_server(address):
    assert check_values(VizParameters, {'config': '', 'foxglove_address': address}
                        ).foxglove_address == address
