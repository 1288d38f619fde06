"""The session launch file, run against stand-ins for launch and launch_ros: it starts plan()."""

import importlib.util
from pathlib import Path
import sys
import types

import pytest

from skin_bringup.session import plan
from skin_bringup.session_config import load_session

PACKAGE = Path(__file__).resolve().parent.parent
LAUNCH_FILE = PACKAGE / 'launch' / 'session_launch.py'
DEMO = PACKAGE / 'config' / 'demo.yaml'


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_file(monkeypatch):
    """Import session_launch.py with launch and launch_ros replaced by recorders."""
    modules = {
        'launch': types.ModuleType('launch'),
        'launch.actions': types.ModuleType('launch.actions'),
        'launch.substitutions': types.ModuleType('launch.substitutions'),
        'launch_ros': types.ModuleType('launch_ros'),
        'launch_ros.actions': types.ModuleType('launch_ros.actions'),
    }
    modules['launch'].LaunchDescription = _Recorded
    modules['launch.actions'].DeclareLaunchArgument = _Recorded
    modules['launch.actions'].OpaqueFunction = _Recorded
    modules['launch.substitutions'].LaunchConfiguration = _LaunchConfiguration
    modules['launch_ros.actions'].Node = _Recorded
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('session_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _started(launch_file, context):
    description = launch_file.generate_launch_description()
    (entities,) = description.args
    arguments = {e.args[0]: e.kwargs['default_value'] for e in entities
                 if 'default_value' in e.kwargs}
    (opaque,) = [e for e in entities if 'function' in e.kwargs]
    return arguments, opaque.kwargs['function']({**arguments, **context})


def test_launch_file_starts_what_the_session_starts(launch_file, tmp_path):
    arguments, nodes = _started(launch_file, {'experiment': str(DEMO),
                                              'bag': str(tmp_path / 'bag')})
    assert set(arguments) == {'experiment', 'overrides', 'bag'}
    expected = plan(load_session(DEMO), tmp_path / 'bag')
    assert len(nodes) == len(expected) == 9  # recorder, driver, 2 x (estimator, learner, ff_fb),
    # reference
    for node, (_, launch) in zip(nodes, expected, strict=True):
        kwargs = node.kwargs
        assert (kwargs['package'], kwargs['executable']) == (launch.package, launch.executable)
        assert kwargs['namespace'] == launch.namespace
        assert kwargs['name'] == (launch.node_name or None)
        assert kwargs['parameters'] == [dict(launch.parameters)]
    recorder = nodes[0].kwargs
    assert recorder['executable'] == 'record'
    assert recorder['parameters'][0]['output'] == str(tmp_path / 'bag')


def test_launch_overrides_reach_the_nodes(launch_file, tmp_path):
    _, nodes = _started(launch_file, {'experiment': str(DEMO), 'bag': '',
                                      'overrides': 'driver.seed=3 record=false view=true'})
    executables = [n.kwargs['executable'] for n in nodes]
    assert 'record' not in executables and executables[-1] == 'viz'
    driver = next(n.kwargs for n in nodes if n.kwargs['executable'] == 'driver')
    assert driver['parameters'][0]['seed'] == 3
