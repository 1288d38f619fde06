"""A container's file: the nodes one process holds, each as its executable would be started."""

# Usage: a YAML list under `nodes:` of
#   {package: skin_control, executable: controller, name: ff_fb, namespace: /skin/seg0,
#    parameters: {config: stack.yaml, mode: ff_fb}}
# (name and namespace optional; parameters a mapping, or parameters_file: a ROS 2 parameter file).
# Pure: the session's plan writes these files without rclpy (skin_bringup.container runs them).

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from skin_bringup.processes import NodeLaunch, write_parameters
from skin_model.config import ConfigError

#: (package, executable) -> (module, class): the nodes a container can hold, as their
#: executables build them.
NODES: dict[tuple[str, str], tuple[str, str]] = {
    ('skin_driver', 'driver'): ('skin_driver.driver', 'Driver'),
    ('skin_estimation', 'estimator'): ('skin_estimation.estimator', 'Estimator'),
    ('skin_estimation', 'learner'): ('skin_estimation.learner', 'Learner'),
    ('skin_control', 'controller'): ('skin_control.controller', 'Controller'),
    ('skin_control', 'reference'): ('skin_control.reference', 'Reference'),
    ('skin_control', 'tip'): ('skin_control.tip', 'Tip'),
    ('skin_viz', 'viz'): ('skin_viz.viz', 'Viz'),
    ('skin_bag', 'record'): ('skin_bag.recorder', 'Recorder'),
}
_FIELDS = ('package', 'executable', 'name', 'namespace', 'parameters', 'parameters_file')


@dataclass(frozen=True)
class Entry:
    """One node of a container file: what ``ros2 run PACKAGE EXECUTABLE`` would be given."""

    package: str
    executable: str
    name: str = ''
    namespace: str = ''
    parameters: Mapping[str, Any] = field(default_factory=dict)
    parameters_file: str = ''

    def arguments(self, scratch: Path, index: int) -> list[str]:
        """Return the node's own command-line arguments, those ``ros2 run`` (a NodeLaunch) gets."""
        launch = NodeLaunch(f'{index}', self.package, self.executable, self.namespace, self.name,
                            self.parameters)
        parameters: Path | None = Path(self.parameters_file) if self.parameters_file else None
        if self.parameters:
            parameters = write_parameters(scratch / f'{index}.{self.executable}.yaml',
                                          self.parameters)
        return launch.command(parameters)[1:]  # without the executable's path


def load(path: Path) -> list[Entry]:
    """Read a container file; ConfigError names the file, the entry and the field when wrong."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(str(path), '', f'cannot read it: {error}') from None
    if not isinstance(data, dict) or not isinstance(data.get('nodes'), list) or not data['nodes']:
        raise ConfigError(str(path), 'nodes', 'expected a non-empty list of nodes')
    entries = []
    for index, item in enumerate(data['nodes']):
        where = f'nodes[{index}]'
        if not isinstance(item, dict):
            raise ConfigError(str(path), where, 'expected a mapping with package and executable')
        unknown = sorted(set(item) - set(_FIELDS))
        if unknown:
            raise ConfigError(str(path), where, f'unknown field {unknown[0]!r} (expected one '
                              f'of {", ".join(_FIELDS)})')
        for key in ('package', 'executable', 'name', 'namespace', 'parameters_file'):
            if key in item and not isinstance(item[key], str):
                raise ConfigError(str(path), f'{where}.{key}',
                                  f'expected a string, got {item[key]!r}')
        parameters = item.get('parameters', {})
        if not isinstance(parameters, dict):
            raise ConfigError(str(path), f'{where}.parameters',
                              f'expected a mapping, got {parameters!r}')
        if parameters and item.get('parameters_file'):
            raise ConfigError(str(path), where, 'give parameters or parameters_file, not both')
        entry = Entry(item.get('package', ''), item.get('executable', ''), item.get('name', ''),
                      item.get('namespace', ''), parameters, item.get('parameters_file', ''))
        if (entry.package, entry.executable) not in NODES:
            known = ', '.join(f'{p} {e}' for p, e in NODES)
            raise ConfigError(str(path), where, f'{entry.package!r} {entry.executable!r} is not '
                              f'a node a container holds (one of: {known})')
        entries.append(entry)
    return entries


def write(path: Path, entries: Sequence[Entry]) -> Path:
    """Write ``entries`` as a container file ``load`` reads back; return ``path``."""
    nodes = []
    for entry in entries:
        item: dict[str, Any] = {'package': entry.package, 'executable': entry.executable}
        for key in ('name', 'namespace', 'parameters_file'):
            if getattr(entry, key):
                item[key] = getattr(entry, key)
        if entry.parameters:
            item['parameters'] = dict(entry.parameters)
        nodes.append(item)
    path.write_text(yaml.safe_dump({'nodes': nodes}))
    return path
