"""The ``session`` section of an experiment file: what one run of the session command does."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import re
from typing import Any

import yaml

from skin_model.config import (
    ConfigError,
    ExperimentConfig,
    FORMAT_VERSION,
    load_yaml,
    parse_experiment,
    Section,
    SESSION_KEY,
)

BACKENDS = ('sim', 'serial', 'i2c')
#: The node kinds whose parameters a session file may set, as sections of ``session``.
#: The session's process layouts (SessionConfig.compose).
COMPOSE = ('separate', 'per_segment', 'all')
NODE_SECTIONS = ('driver', 'estimator', 'learner', 'recorder', 'viz')
#: Parameters the session itself gives each kind of node: a file that sets them is refused.
RESERVED = {
    'driver': ('config', 'backend'),
    'estimator': ('config', 'segment'),
    'learner': ('config', 'segment'),
    'controller': ('config', 'segment', 'mode'),
    'reference': ('config', 'autostart'),
    'recorder': ('config', 'output'),
    'viz': ('config',),
}
#: 2019 §V-B's comparison: the generalized model (60 kN mm^2) is ``ff`` on a fixed stiffness.
CONTROL_MODES = ('ff', 'fb', 'ff_fb')
DEFAULT_OUTPUT = 'sessions'
#: A campaign file's key: a list of experiment files run one after the other.
RUNS_KEY = 'runs'

#: Checks one node kind's parameters as the node will (skin_ros.parameter_spec.check_values and
#: more); raises ValueError naming the parameter and unit.
Checker = Callable[[Mapping[str, Any]], object]


@dataclass(frozen=True)
class NodeParameters:
    """Parameters for the nodes of one kind, and the field of the file they came from."""

    values: Mapping[str, Any] = field(default_factory=dict)
    where: str = ''


@dataclass(frozen=True)
class Learning:
    """What is learned before tracking (2019 §V-A geometry, §V-B stiffness)."""

    geometry: bool = True
    geometry_duration: float = 0.0  # s; 0 = the estimator's default
    #: Segments whose stiffness is learned, in this order (the base first, 2019 §V-C).
    stiffness: tuple[str, ...] = ()
    actuators: tuple[int, ...] = ()  # 1..4; empty = all four
    pressures: tuple[float, ...] = ()  # Pa; empty = 15.0, 18.5, 22.0 psi
    settle_timeout: float = 0.0  # s; 0 = the learner's default
    timeout: float = 300.0  # s, longest a segment's learning may take


@dataclass(frozen=True)
class ControllerRun:
    """One controller on every segment; the runs take turns tracking the whole profile."""

    name: str  # the node name, /<robot>/<segment>/<name>
    mode: str
    parameters: NodeParameters


@dataclass(frozen=True)
class SessionConfig:
    experiment: ExperimentConfig
    path: Path  # the experiment file, absolute
    name: str  # the session folder's prefix
    output: Path  # where session folders are made
    backend: str
    nodes: Mapping[str, NodeParameters]  # by NODE_SECTIONS kind
    learning: Learning
    controllers: tuple[ControllerRun, ...]
    reference: NodeParameters | None  # None: no tracking
    record: bool
    view: bool
    #: The driver runs on another machine (the robot's): the session starts everything but it,
    #: and waits for it to report (docs/design.md §7, across machines).
    remote_driver: bool
    #: How the nodes share processes: 'separate' (one each), 'per_segment' (a segment's
    #: estimator, learner and controllers in one container), 'all' (every node but the recorder).
    compose: str
    #: The SCHED_FIFO priority of the control path (driver, estimators, controllers, and a
    #: container holding any of them); 0: the default scheduler for every process.
    realtime: int
    startup_timeout: float  # s: every node up, the device answering, curvature flowing
    device_timeout: float  # s: the device must answer within this
    seed: int

    def parameters(self, kind: str) -> Mapping[str, Any]:
        return self.nodes[kind].values


def _name(section: Section, key: str, default: str | None = None) -> str:
    value = section.string(key) if default is None else section.string(key, default)
    if not re.fullmatch(r'[a-z][a-z0-9_]*', value):
        raise section.error(key, f'expected a lower-case ROS name, got {value!r}')
    return value


def _parameters(section: Section, key: str, kind: str) -> NodeParameters:
    sub = section.section(key, {}, expected=f'a mapping of {kind} parameters')
    values = dict(sub.data)
    for name in values:
        sub.raw(name, 'a parameter value')
        if not isinstance(name, str) or not re.fullmatch(r'[a-z][a-z0-9_]*', name):
            raise sub.error(str(name), 'expected a parameter name')
        if name in RESERVED.get(kind, ()):
            raise sub.error(name, f'set by the session itself (it gives every {kind} '
                                  f'{", ".join(RESERVED[kind])})')
        value = values[name]
        if isinstance(value, list) and not value:
            # rcl's parameter files cannot hold an empty list: the node's default must stand.
            raise sub.error(name, 'an empty list cannot be passed as a ROS parameter; leave the '
                                  'field out for the default')
        if isinstance(value, dict):
            raise sub.error(name, 'expected a parameter value, got a mapping')
        if isinstance(value, float) and not math.isfinite(value):
            raise sub.error(name, f'expected a finite number, got {value}')
    sub.finish()
    return NodeParameters(values, sub.path)


def _numbers(section: Section, key: str, unit: str, low: float, high: float) -> tuple[float, ...]:
    values = section.raw(key, f'a list of numbers in {unit}', [])
    if not isinstance(values, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        raise section.error(key, f'expected a list of numbers in {unit}, got {values!r}')
    for value in values:
        if not (math.isfinite(value) and low <= value <= high):
            raise section.error(key, f'expected numbers in [{low:g}, {high:g}] {unit}, got '
                                     f'{value!r}')
    return tuple(float(v) for v in values)


def _learning(section: Section, experiment: ExperimentConfig) -> Learning:
    sub = section.section('learn', {}, expected='a mapping (geometry, stiffness, ...)')
    names = [s.name for s in experiment.segments]
    geometry = sub.raw('geometry', 'true or false', True)
    if not isinstance(geometry, bool):
        raise sub.error('geometry', f'expected true or false, got {geometry!r}')
    stiffness = sub.raw('stiffness', "true, false or a list of segments ('seg0', ...)", True)
    if stiffness is True:
        order = tuple(names)  # the base first (2019 §V-C)
    elif stiffness is False:
        order = ()
    elif isinstance(stiffness, list) and all(isinstance(s, str) for s in stiffness):
        for name in stiffness:
            if name not in names:
                raise sub.error('stiffness', f'segment {name!r} is not in the experiment '
                                             f'(segments: {", ".join(names)})')
        if len(set(stiffness)) != len(stiffness):
            raise sub.error('stiffness', f'a segment is named twice in {stiffness}')
        order = tuple(stiffness)
    else:
        raise sub.error('stiffness', f'expected true, false or a list of segment names, got '
                                     f'{stiffness!r}')
    actuators = sub.raw('actuators', 'a list of actuators 1..4', [])
    if not isinstance(actuators, list) or not all(
            isinstance(a, int) and not isinstance(a, bool) and 1 <= a <= 4 for a in actuators):
        raise sub.error('actuators', f'expected a list of actuators 1..4, got {actuators!r}')
    learning = Learning(
        geometry=geometry,
        geometry_duration=sub.number('geometry_duration', 's', 0.0, low=0.0, high=600.0),
        stiffness=order,
        actuators=tuple(actuators),
        pressures=_numbers(sub, 'pressures', 'Pa', 0.0, experiment.max_pressure),
        settle_timeout=sub.number('settle_timeout', 's', 0.0, low=0.0, high=600.0),
        timeout=sub.number('timeout', 's', Learning.timeout, low=1.0, high=7200.0),
    )
    sub.finish()
    return learning


def _controllers(section: Section) -> tuple[ControllerRun, ...]:
    if not section.has('control'):
        return (ControllerRun('ff_fb', 'ff_fb', NodeParameters({}, 'session.control[0]')),)
    value = section.raw('control', 'a list of controllers')
    if value == []:
        return ()
    runs = []
    for item in section.sections('control', 'a list of controllers, each a mapping of name, '
                                            'mode and parameters'):
        mode = item.string('mode', expected=f'one of {", ".join(CONTROL_MODES)}')
        if mode not in CONTROL_MODES:
            raise item.error('mode', f'expected one of {", ".join(CONTROL_MODES)}, got {mode!r}')
        name = _name(item, 'name', mode)
        runs.append(ControllerRun(name, mode, _parameters(item, 'parameters', 'controller')))
        item.finish()
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise section.error('control', f'controller names must be unique, got {names}')
    return tuple(runs)


def parse_session(experiment: ExperimentConfig, path: Path) -> SessionConfig:
    """Read the experiment's ``session`` section (all optional: the defaults run the demo)."""
    section = Section(experiment.session, experiment.source, SESSION_KEY)
    backend = section.string('backend', 'sim', expected=f'one of {", ".join(BACKENDS)}')
    if backend not in BACKENDS:
        raise section.error('backend', f'expected one of {", ".join(BACKENDS)}, got {backend!r}')
    nodes = {kind: _parameters(section, kind, kind) for kind in NODE_SECTIONS}
    reference: NodeParameters | None = None
    if not section.has('reference') or section.data['reference'] is not None:
        reference = _parameters(section, 'reference', 'reference')
    else:
        section.raw('reference', 'a mapping')  # null: no tracking
    controllers = _controllers(section)
    if not controllers:
        reference = None
    record = section.raw('record', 'true or false', True)
    view = section.raw('view', 'true or false', False)
    remote_driver = section.raw('remote_driver', 'true or false', False)
    for key, flag in (('record', record), ('view', view), ('remote_driver', remote_driver)):
        if not isinstance(flag, bool):
            raise section.error(key, f'expected true or false, got {flag!r}')
    compose = section.string('compose', 'separate', expected=f'one of {", ".join(COMPOSE)}')
    if compose not in COMPOSE:
        raise section.error('compose', f'expected one of {", ".join(COMPOSE)}, got {compose!r}')
    output = section.string('output', DEFAULT_OUTPUT, expected='a directory path')
    config = SessionConfig(
        experiment=experiment,
        path=path.resolve(),
        name=_name(section, 'name', _stem(path)),
        output=Path(output).expanduser(),
        backend=backend,
        nodes=nodes,
        learning=_learning(section, experiment),
        controllers=controllers,
        reference=reference,
        record=record,
        view=view,
        remote_driver=remote_driver,
        compose=compose,
        realtime=section.integer('realtime', 0, low=0, high=99,
                                 unit='(0: off, else a SCHED_FIFO priority)'),
        startup_timeout=section.number('startup_timeout', 's', 30.0, low=1.0, high=600.0),
        device_timeout=section.number('device_timeout', 's', 10.0, low=0.5, high=600.0),
        seed=section.integer('seed', 7, low=-1, high=2**31 - 1),
    )
    section.finish()
    return config


def _stem(path: Path) -> str:
    stem = re.sub(r'[^a-z0-9_]', '_', path.stem.lower()).strip('_') or 'session'
    return stem if stem[0].isalpha() else f's_{stem}'


# --- overrides and files ----------------------------------------------------------------------

def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str],
                    source: str) -> dict[str, Any]:
    """
    Return ``data`` with each ``path=value`` set in its session section.

    A path is dotted below ``session`` (``driver.seed=3``, ``reference.dwell=2.0``,
    ``learn.stiffness=[seg0]``); the value is YAML. The checks that follow name the field as the
    file would, so an override that is wrong says so like a wrong file does.
    """
    out = dict(data)
    session = _copy(out.get(SESSION_KEY, {}))
    if not isinstance(session, dict):
        raise ConfigError(source, SESSION_KEY, f'expected a mapping, got {type(session).__name__}')
    for override in overrides:
        key, sep, text = override.partition('=')
        parts = key.strip().split('.')
        if not sep or not all(re.fullmatch(r'[a-z_][a-z0-9_]*', p) for p in parts):
            raise ConfigError(source, '', f'override {override!r}: expected path=value, e.g. '
                                          'driver.seed=3 or reference.dwell=2.0')
        try:
            value = yaml.safe_load(text) if text.strip() else ''
        except yaml.YAMLError:
            raise ConfigError(source, f'{SESSION_KEY}.{key}',
                              f'override {override!r}: the value is not YAML') from None
        node = session
        for index, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                where = '.'.join(parts[:index + 1])
                raise ConfigError(source, f'{SESSION_KEY}.{where}',
                                  f'override {override!r}: not a mapping')
            node = child
        node[parts[-1]] = value
    out[SESSION_KEY] = session
    return out


def _copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


def load_session(path: str | Path, overrides: Sequence[str] = ()) -> SessionConfig:
    """Load and check an experiment file for the session command (ConfigError names the field)."""
    source = str(path)
    data = apply_overrides(load_yaml(path), overrides, source)
    if RUNS_KEY in data:
        raise ConfigError(source, RUNS_KEY, 'a campaign file: load it with load_campaign')
    experiment = parse_experiment(data, source, Path(path).resolve().parent)
    return parse_session(experiment, Path(path))


def check_nodes(config: SessionConfig, checkers: Mapping[str, Checker]) -> None:
    """
    Check every node's parameters as that node will, before any is started.

    ``checkers`` maps a node kind (driver, estimator, learner, controller, reference, recorder,
    viz) to a function that raises ValueError naming the parameter and unit.
    """
    source = config.experiment.source
    given: list[tuple[str, NodeParameters, dict[str, Any]]] = [
        (kind, params, {'backend': config.backend} if kind == 'driver' else {})
        for kind, params in config.nodes.items()]
    for run in config.controllers:
        given.append(('controller', run.parameters, {'mode': run.mode}))
    if config.reference is not None:
        given.append(('reference', config.reference, {}))
    for kind, params, fixed in given:
        checker = checkers.get(kind)
        if checker is None:
            continue
        try:
            checker({**params.values, **fixed})
        except ValueError as error:
            message = str(error)
            name, _, problem = message.partition(': ')
            if name.startswith('parameter '):
                name = name.removeprefix('parameter ')
            if name in params.values:
                raise ConfigError(source, f'{params.where}.{name}', problem) from None
            raise ConfigError(source, params.where or kind, message) from None


# --- campaigns ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Campaign:
    """Experiments run one after the other by one session command (``make paper``)."""

    path: Path
    name: str
    output: Path
    runs: tuple[SessionConfig, ...]
    compare: str  # '' or the paper whose figures the results are set beside (paper_2019)
    #: The seeds each run is run with, one tuple per run (as ``runs``), all of one length;
    #: empty: each run once, with its own seed.
    seeds: tuple[tuple[int, ...], ...] = ()

    def run_seeds(self, index: int) -> tuple[int, ...]:
        """Return the seeds of ``runs[index]``, in the order they run."""
        return self.seeds[index] if self.seeds else (self.runs[index].seed,)

    @property
    def seed_count(self) -> int:
        return len(self.seeds[0]) if self.seeds else 1

    def sessions(self) -> tuple[SessionConfig, ...]:
        """
        Return every session of the campaign, seed by seed.

        Each run with its first seed, then each with its second, and so on: a campaign cut
        short has every run on the seeds it got to.
        """
        return tuple(replace(run, seed=self.run_seeds(index)[k])
                     for k in range(self.seed_count) for index, run in enumerate(self.runs))


COMPARISONS = ('', 'paper_2019')
#: A campaign file's key: the seeds each run is run with (make paper's intervals across seeds).
SEEDS_KEY = 'seeds'
MAX_SEED = 2**31 - 1
MAX_SEEDS = 100
SEEDS_EXPECTED = (f'a count of seeds, 1..{MAX_SEEDS} (5: each run with its own seed and the '
                  f'next 4), or a list of distinct seeds in [0, {MAX_SEED}] (e.g. [7, 8, 9])')


def _is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _seeds(section: Section, runs: Sequence[SessionConfig],
           files: Sequence[str]) -> tuple[tuple[int, ...], ...]:
    """Read ``seeds``: per run, the seeds it runs with (absent: its own seed only)."""
    if not section.has(SEEDS_KEY):
        return tuple((run.seed,) for run in runs)
    value = section.raw(SEEDS_KEY, SEEDS_EXPECTED)
    if _is_integer(value):
        if not 1 <= value <= MAX_SEEDS:
            raise section.error(SEEDS_KEY, f'expected {SEEDS_EXPECTED}, got {value!r}')
        out = []
        for index, run in enumerate(runs):
            if run.seed < 0:
                raise section.error(SEEDS_KEY, f"a count counts up from each run's seed, but "
                                               f'{RUNS_KEY}[{index}] ({files[index]}) has seed '
                                               f"{run.seed} (the experiment's sim.seed): give "
                                               f'the seeds as a list, e.g. [7, 8, 9]')
            if run.seed + value - 1 > MAX_SEED:
                raise section.error(SEEDS_KEY, f"{value} seeds from {RUNS_KEY}[{index}]'s seed "
                                               f'{run.seed} pass {MAX_SEED}')
            out.append(tuple(range(run.seed, run.seed + value)))
        return tuple(out)
    if (not isinstance(value, list) or not value or len(value) > MAX_SEEDS
            or not all(_is_integer(v) and 0 <= v <= MAX_SEED for v in value)):
        raise section.error(SEEDS_KEY, f'expected {SEEDS_EXPECTED}, got {value!r}')
    if len(set(value)) != len(value):
        raise section.error(SEEDS_KEY, f'expected distinct seeds, got {value!r} (a seed run '
                                       'twice is the same session twice)')
    return tuple(tuple(value) for _ in runs)


def is_campaign(path: str | Path) -> bool:
    return RUNS_KEY in load_yaml(path)


def load_campaign(path: str | Path, overrides: Sequence[str] = ()) -> Campaign:
    """
    Load a campaign file: ``runs``, a list of experiment files relative to it, and options.

    ``seeds`` runs every run over several seeds of the simulated plant: a count N (each run with
    its own ``session.seed`` and the N - 1 after it) or a list of seeds (every run with each,
    whatever its own seed). Without it each run runs once, with its own seed.
    """
    source = str(path)
    data = load_yaml(path)
    section = Section(data, source)
    version = section.integer('format', FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise section.error('format', f'this stack reads campaign files of format '
                                      f'{FORMAT_VERSION}, got {version}')
    files = section.raw(RUNS_KEY, 'a list of experiment files')
    if not isinstance(files, list) or not files or not all(
            isinstance(f, str) and f for f in files):
        raise section.error(RUNS_KEY, f'expected a non-empty list of experiment files, got '
                                      f'{files!r}')
    compare = section.string('compare', '', expected=f'one of {COMPARISONS}') if \
        section.has('compare') else ''
    if compare not in COMPARISONS:
        raise section.error('compare', f'expected one of {", ".join(c for c in COMPARISONS if c)}'
                                       f', got {compare!r}')
    base = Path(path).resolve().parent
    runs = []
    for index, name in enumerate(files):
        run_path = Path(name) if Path(name).is_absolute() else base / name
        if not run_path.is_file():
            raise section.error(f'{RUNS_KEY}[{index}]', f'no such file {str(run_path)!r}')
        runs.append(load_session(run_path, overrides))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise section.error(RUNS_KEY, f'the runs need distinct session names, got {names}')
    seeds = _seeds(section, runs, files)
    compose = section.string('compose', 'separate', expected=f'one of {", ".join(COMPOSE)}')
    if compose not in COMPOSE:
        raise section.error('compose', f'expected one of {", ".join(COMPOSE)}, got {compose!r}')
    output = section.string('output', DEFAULT_OUTPUT, expected='a directory path')
    campaign = Campaign(Path(path).resolve(), _name(section, 'name', _stem(Path(path))),
                        Path(output).expanduser(), tuple(runs), compare, seeds)
    section.finish()
    return campaign
