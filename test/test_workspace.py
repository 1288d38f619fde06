import ast
import xml.etree.ElementTree as ET

import pytest

from skin_testing.graph import bound_addresses, executable_path
from skin_testing.workspace import REPO

PYTHON_PACKAGES = ['skin_model', 'skin_ros', 'skin_sim', 'skin_driver', 'skin_estimation',
                   'skin_control', 'skin_viz', 'skin_bag', 'skin_bringup', 'skin_testing']
ALL_PACKAGES = ['skin_interfaces', *PYTHON_PACKAGES]


def console_scripts(package: str) -> list[str]:
    """Names of the console scripts declared in a package's setup.py, read without running it."""
    tree = ast.parse((REPO / package / 'setup.py').read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    for item in ast.literal_eval(value):
                        names.append(item.split('=')[0].strip())
    return names


DECLARED = [(p, s) for p in PYTHON_PACKAGES for s in console_scripts(p)]


@pytest.mark.parametrize(('package', 'script'), DECLARED, ids=[f'{p}/{s}' for p, s in DECLARED])
def test_console_script_is_where_ros2_run_looks(package, script):
    path = executable_path(package, script)
    assert path.is_file(), f'{path} missing: ros2 run {package} {script} would fail'
    assert path.stat().st_mode & 0o111, f'{path} is not executable'


def test_phase_one_executables_are_declared():
    declared = set(DECLARED)
    for expected in [('skin_driver', 'driver'), ('skin_driver', 'device'),
                     ('skin_estimation', 'estimator'), ('skin_estimation', 'learner'),
                     ('skin_control', 'controller'), ('skin_control', 'reference'),
                     ('skin_control', 'tip')]:
        assert expected in declared


@pytest.mark.parametrize('package', ALL_PACKAGES)
def test_package_layout(package):
    root = REPO / package
    manifest = ET.parse(root / 'package.xml').getroot()
    assert manifest.get('format') == '3'
    assert manifest.findtext('name') == package
    build_type = manifest.find('export/build_type').text
    if package == 'skin_interfaces':
        assert build_type == 'ament_cmake'
        return
    assert build_type == 'ament_python'
    assert (root / 'resource' / package).is_file()
    assert (root / package / '__init__.py').is_file()
    assert (root / 'test').is_dir()
    modules = [m for m in (root / package).glob('*.py') if m.name != '__init__.py']
    if modules:  # a package of the next phase holds no code yet, and so no tests
        assert any((root / 'test').glob('test_*.py')), f'{package} has code but no tests'
    setup_cfg = (root / 'setup.cfg').read_text()
    assert f'install_scripts=$base/lib/{package}' in setup_cfg
    assert f"package_name = '{package}'" in (root / 'setup.py').read_text()


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_declared_package_dependencies_exist(package):
    """Every ROS package a package.xml depends on is in this workspace or the installed wheels."""
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

    manifest = ET.parse(REPO / package / 'package.xml').getroot()
    python_modules = {'python3-numpy': 'numpy', 'python3-scipy': 'scipy', 'python3-yaml': 'yaml',
                      'python3-serial': 'serial', 'python3-smbus2': 'smbus2',
                      'python3-pytest': 'pytest', 'python3-hypothesis': 'hypothesis',
                      'python3-matplotlib': 'matplotlib', 'python3-rich': 'rich',
                      'python3-mcap-pip': 'mcap', 'python3-rosbags-pip': 'rosbags',
                      'python3-pyelastica-pip': 'elastica',
                      'python3-distributed-pip': 'distributed',
                      'python3-foxglove-sdk-pip': 'foxglove'}
    for tag in ('depend', 'exec_depend', 'test_depend'):
        for element in manifest.findall(tag):
            name = element.text
            if name in python_modules:
                __import__(python_modules[name])
            elif name in ('launch', 'launch_ros'):
                # Not shipped as wheels (docs/design.md §7); launch files are for real installs.
                continue
            else:
                try:
                    get_package_share_directory(name)
                except PackageNotFoundError:
                    pytest.fail(f'{package} depends on {name}, which is not installed')


SOCKET_SCRIPT = """
import sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('loopback_talker')
pub = node.create_publisher(String, 'chatter', 10)
node.create_timer(0.05, lambda: pub.publish(String(data='hello')))
print('up', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass  # SIGINT lands in Python or in rclpy's handler, which shuts the context down
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def test_dds_binds_loopback_only(graph):
    from std_msgs.msg import String

    talker = graph.start_python('talker', '-c', SOCKET_SCRIPT)
    talker.wait_for_output('up')
    message = graph.probe.wait_for_message(String, 'chatter')
    assert message.data == 'hello'
    import os
    for pid in (talker.pid, os.getpid()):
        addresses = bound_addresses(pid)
        assert addresses, f'process {pid} has no sockets: the check would be vacuous'
        stray = [a for a in addresses if not a.startswith('127.0.0.1:')]
        assert not stray, f'process {pid} bound sockets off loopback: {stray}'
