"""
Reading experiment and skin files: every field is checked, and errors name file, field and unit.

An experiment file describes the robot (namespace, safety limits) and its stack of segments, each
with the skin wrapped around it and the material it is made of, as the user knows them. Skins and
materials are named presets (skin_model.defaults) or paths to YAML files, relative to the file
that names them. A ``sim`` section, if present, belongs to the simulator and is passed on as is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
import math
from pathlib import Path
import re
from typing import Any, TypeVar

import yaml

from skin_model import defaults
from skin_model.actuator import ForceSurface
from skin_model.calibration import SensorCalibration
from skin_model.geometry import SkinStretch
from skin_model.skin import (
    ACTUATOR_NAMES,
    I2cAddresses,
    MaterialSpec,
    SegmentSpec,
    SENSOR_NAMES,
    SkinSpec,
)

T = TypeVar('T')
_MISSING: Any = object()


class ConfigError(ValueError):
    """A file that does not describe what it should; the message names file, field and unit."""

    def __init__(self, source: str, field_path: str, problem: str) -> None:
        self.source = source
        self.field = field_path
        super().__init__(
            f'{source}: {field_path}: {problem}' if field_path else f'{source}: {problem}'
        )


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 6e-2 and 1.0e3 as floats (YAML 1.2); YAML 1.1 needs 6.0e-2."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$'),
    list('-+.0123456789'),
)


def read_text(path: str | Path) -> str:
    """Return the UTF-8 text of ``path`` (a byte-order mark dropped); else raise a ConfigError."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ConfigError(source, '', f'cannot read file ({error.strerror})') from None
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as error:
        raise ConfigError(source, '', f'not UTF-8 text (byte {error.start + 1})') from None


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML mapping from ``path``; a missing, unreadable or other file is a ConfigError."""
    source = str(path)
    text = read_text(path)
    try:
        data = yaml.load(text, Loader=_Loader)  # _Loader is a SafeLoader
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise ConfigError(source, '', f'malformed YAML{where}') from None
    if not isinstance(data, dict):
        raise ConfigError(source, '', 'expected a YAML mapping at the top level')
    return data


class Section:
    """A mapping from a file, read field by field; unknown keys are errors (typos must fail)."""

    def __init__(self, data: Mapping[str, Any], source: str, path: str = '') -> None:
        self.data = data
        self.source = source
        self.path = path
        self._read: set[str] = set()

    def _where(self, key: str) -> str:
        if not key:
            return self.path
        return f'{self.path}.{key}' if self.path else key

    def error(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.source, self._where(key), problem)

    def has(self, key: str) -> bool:
        return key in self.data

    def _raw(self, key: str, default: Any, expected: str) -> Any:
        """Return the value at ``key``; a required one that is absent says the form expected."""
        self._read.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise self.error(key, f'missing, expected {expected}')
            return default
        return self.data[key]

    def number(
        self,
        key: str,
        unit: str,
        default: float = _MISSING,
        low: float | None = None,
        high: float | None = None,
        strict_low: bool = False,
    ) -> float:
        """Read a finite number in ``unit``, optionally bounded; refuse booleans and strings."""
        value = self._raw(key, default, f'a number in {unit}')
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f'expected a number in {unit}, got {value!r}')
        number = float(value)
        if not math.isfinite(number):
            raise self.error(key, f'expected a finite number in {unit}, got {number}')
        if low is not None and (number <= low if strict_low else number < low):
            bound = '>' if strict_low else '>='
            raise self.error(key, f'expected {bound} {low:g} {unit}, got {number:g}')
        if high is not None and number > high:
            raise self.error(key, f'expected <= {high:g} {unit}, got {number:g}')
        return number

    def integer(
        self,
        key: str,
        default: int = _MISSING,
        low: int | None = None,
        high: int | None = None,
        unit: str = '',
    ) -> int:
        """Read an integer, optionally bounded; ``unit`` says what it counts, for the errors."""
        bounds = f' in [{low}, {high}]' if low is not None or high is not None else ''
        what = f'an integer{bounds}{f" {unit}" if unit else ""}'
        value = self._raw(key, default, what)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f'expected {what}, got {value!r}')
        if (low is not None and value < low) or (high is not None and value > high):
            raise self.error(key, f'expected {what}, got {value}')
        return value

    def string(
        self, key: str, default: str = _MISSING, expected: str = 'a non-empty string'
    ) -> str:
        """Read a non-empty string; ``expected`` describes it when it is missing."""
        value = self._raw(key, default, expected)
        if not isinstance(value, str) or not value:
            raise self.error(key, f'expected {expected}, got {value!r}')
        return value

    def section(
        self, key: str, default: Mapping[str, Any] | None = _MISSING, expected: str = 'a mapping'
    ) -> Section:
        """Read a nested mapping; ``expected`` describes it (e.g. its keys) when it is missing."""
        value = self._raw(key, default, expected)
        if not isinstance(value, Mapping):
            raise self.error(key, f'expected {expected}, got {type(value).__name__}')
        return Section(value, self.source, self._where(key))

    def raw(self, key: str, expected: str, default: Any = _MISSING) -> Any:
        """Read a value of any form; ``expected`` says which form, for a missing one."""
        return self._raw(key, default, expected)

    def sections(self, key: str, expected: str = 'a non-empty list of mappings') -> list[Section]:
        """Read a non-empty list of mappings; ``expected`` describes it when it is missing."""
        value = self._raw(key, _MISSING, expected)
        if not isinstance(value, list) or not value:
            raise self.error(key, f'expected {expected}')
        out = []
        for index, item in enumerate(value):
            if not isinstance(item, Mapping):
                raise self.error(
                    f'{key}[{index}]', f'expected a mapping, got {type(item).__name__}'
                )
            out.append(Section(item, self.source, self._where(f'{key}[{index}]')))
        return out

    def finish(self) -> None:
        """Refuse keys nobody read: a misspelt field would otherwise silently keep its default."""
        unknown = sorted(set(self.data) - self._read)
        if unknown:
            raise self.error(unknown[0], 'unknown field')

    def build(self, key: str, factory: Callable[..., T], **kwargs: Any) -> T:
        """Call a spec constructor, turning its ValueError into a ConfigError at ``key``."""
        try:
            return factory(**kwargs)
        except ValueError as error:
            raise self.error(key, str(error)) from None


def _calibration(section: Section) -> SensorCalibration:
    result = section.build(
        '',
        SensorCalibration,
        a0=section.number('a0', 'IC/m', strict_low=True, low=0.0),
        a1=section.number('a1', 'IC'),
        gauge_length=section.number('gauge_length', 'm', strict_low=True, low=0.0),
        linear_min=section.number('linear_min', 'm', strict_low=True, low=0.0),
        linear_max=section.number('linear_max', 'm', strict_low=True, low=0.0),
    )
    section.finish()
    return result


def _surface(section: Section) -> ForceSurface:
    result = section.build(
        '',
        ForceSurface,
        b0=section.number('b0', 'N'),
        b1=section.number('b1', 'N/Pa'),
        b2=section.number('b2', 'N/m'),
        b3=section.number('b3', 'N/(Pa m)'),
        b4=section.number('b4', 'N/m^2'),
        length_min=section.number('length_min', 'm', 0.080, strict_low=True, low=0.0),
        length_max=section.number('length_max', 'm', 0.120, strict_low=True, low=0.0),
    )
    section.finish()
    return result


def _addresses(section: Section, key: str, count: int) -> tuple[int, ...]:
    values = section.raw(key, f'a list of {count} integer I2C addresses (7-bit, 0x08-0x77)')
    if (
        not isinstance(values, list)
        or len(values) != count
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in values)
    ):
        raise section.error(key, f'expected a list of {count} integer I2C addresses')
    return tuple(values)


#: The key of a skin file (and of an experiment) that holds what only the simulator reads.
SIM_KEY = 'sim'
#: The key of an experiment that holds what the session command runs (skin_bringup.session_config).
SESSION_KEY = 'session'
#: The experiment file format this stack reads; a file may say so with ``format: 1``.
FORMAT_VERSION = 1


def parse_skin(data: Mapping[str, Any], source: str, path: str = '') -> SkinSpec:
    """
    Build a SkinSpec from a skin mapping (a skin file, or a skin inlined in an experiment).

    One format serves the stack and the simulator: a ``sim`` mapping, if present, is the
    simulator's (skin_sim.presets) and passed over here, so any skin file, the simulator's
    packaged ones too, can be named as a configured skin.
    """
    section = Section(data, source, path)
    section.section(SIM_KEY, {})  # checked to be a mapping; its fields are the simulator's
    name = section.string('name')
    sensors_section = section.section('sensors', expected=f'a mapping of {", ".join(SENSOR_NAMES)}'
                                      ' to calibrations')
    calibration = 'a mapping of a0, a1, gauge_length, linear_min, linear_max (IC/m, IC, m, m, m)'
    sensors = tuple(_calibration(sensors_section.section(n, expected=calibration))
                    for n in SENSOR_NAMES)
    sensors_section.finish()
    actuators_section = section.section(
        'actuators', expected=f'a mapping of {", ".join(ACTUATOR_NAMES)} to force surfaces')
    surface = 'a mapping of b0..b4 (2019 Eq 3: N, N/Pa, N/m, N/(Pa m), N/m^2)'
    actuators = tuple(_surface(actuators_section.section(n, expected=surface))
                      for n in ACTUATOR_NAMES)
    actuators_section.finish()
    stretch_section = section.section('stretch', {})
    stretch = stretch_section.build(
        '',
        SkinStretch,
        ratio=stretch_section.number('ratio', 'm/m', SkinStretch().ratio, low=0.0, high=0.99),
        reference_circumference=stretch_section.number(
            'reference_circumference',
            'm',
            SkinStretch().reference_circumference,
            strict_low=True,
            low=0.0,
        ),
    )
    stretch_section.finish()
    i2c = None
    if section.has('i2c'):
        i2c_section = section.section('i2c')
        i2c = i2c_section.build(
            '',
            I2cAddresses,
            sensors=_addresses(i2c_section, 'sensors', 6),
            regulators=_addresses(i2c_section, 'regulators', 4),
        )
        i2c_section.finish()
    skin = section.build(
        '',
        SkinSpec,
        name=name,
        sensors=sensors,
        actuators=actuators,
        tab_length=section.number('tab_length', 'm', defaults.TAB_LENGTH, low=0.0),
        stretch=stretch,
        sensor_standoff=section.number('sensor_standoff', 'm', 0.0, low=0.0, high=0.02),
        i2c=i2c,
        slack=section.number('slack', 'm', 0.0, low=0.0, high=0.02),
    )
    section.finish()
    return skin


def skin_to_dict(skin: SkinSpec) -> dict[str, Any]:
    """Return the YAML form of a skin, as parse_skin reads it."""
    out: dict[str, Any] = {
        'name': skin.name,
        'tab_length': skin.tab_length,
        'sensor_standoff': skin.sensor_standoff,
        'slack': skin.slack,
        'stretch': {
            'ratio': skin.stretch.ratio,
            'reference_circumference': skin.stretch.reference_circumference,
        },
        'sensors': {
            n: {
                'a0': c.a0,
                'a1': c.a1,
                'gauge_length': c.gauge_length,
                'linear_min': c.linear_min,
                'linear_max': c.linear_max,
            }
            for n, c in zip(SENSOR_NAMES, skin.sensors, strict=True)
        },
        'actuators': {
            n: {
                'b0': s.b0,
                'b1': s.b1,
                'b2': s.b2,
                'b3': s.b3,
                'b4': s.b4,
                'length_min': s.length_min,
                'length_max': s.length_max,
            }
            for n, s in zip(ACTUATOR_NAMES, skin.actuators, strict=True)
        },
    }
    if skin.i2c is not None:
        out['i2c'] = {'sensors': list(skin.i2c.sensors), 'regulators': list(skin.i2c.regulators)}
    return out


def load_skin(
    name_or_path: str, base: Path | None = None, source: str = '<argument>', field: str = 'skin'
) -> SkinSpec:
    """
    Load a skin by preset name (defaults.SKINS) or YAML file path, as an experiment names one.

    A relative path is taken from ``base`` (default: the working directory). Errors are
    ConfigErrors naming ``source`` and ``field`` (unknown preset, no such file) or the skin file
    and its field.
    """
    section = Section({field: name_or_path}, source)
    base = Path.cwd() if base is None else base
    return _resolve(section, field, defaults.SKINS, parse_skin, base)


def parse_material(data: Mapping[str, Any], source: str, path: str = '') -> MaterialSpec:
    section = Section(data, source, path)
    material = section.build(
        '',
        MaterialSpec,
        name=section.string('name'),
        elastic_modulus=section.number('elastic_modulus', 'Pa', 0.0, low=0.0),
        density=section.number('density', 'kg/m^3', strict_low=True, low=0.0),
        inner_radius=section.number('inner_radius', 'm', 0.0, low=0.0),
    )
    section.finish()
    return material


def _resolve(
    section: Section,
    key: str,
    presets: Mapping[str, Callable[[], T]],
    parse: Callable[[Mapping[str, Any], str, str], T],
    base: Path,
) -> T:
    """Resolve a preset name, a YAML file path (relative to ``base``) or an inline mapping."""
    value = section.raw(
        key, f'a {key} preset name ({", ".join(sorted(presets))}), a {key} YAML file path or a '
        'mapping')
    if isinstance(value, Mapping):
        return parse(value, section.source, section._where(key))
    if not isinstance(value, str) or not value:
        raise section.error(key, 'expected a preset name, a file path or a mapping')
    if value in presets:
        return presets[value]()
    path = Path(value) if Path(value).is_absolute() else base / value
    if path.suffix not in ('.yaml', '.yml'):
        raise section.error(key, f'unknown preset {value!r} (known: {", ".join(sorted(presets))})')
    if not path.is_file():
        raise section.error(key, f'no such file {str(path)!r}')
    return parse(load_yaml(path), str(path), '')


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole experiment: robot namespace, safety limits and the stack, base segment first."""

    robot: str = 'skin'
    segments: tuple[SegmentSpec, ...] = field(
        default_factory=lambda: (defaults.default_segment(),)
    )
    max_pressure: float = defaults.MAX_PRESSURE  # Pa
    command_timeout: float = defaults.COMMAND_TIMEOUT  # s
    #: The simulator's section, untouched: only the sim backend reads the plant's truth.
    sim: Mapping[str, Any] = field(default_factory=dict)
    #: What the session command runs (skin_bringup.session_config), untouched by the nodes.
    session: Mapping[str, Any] = field(default_factory=dict)
    source: str = '<default>'

    def segment(self, name: str) -> SegmentSpec:
        for segment in self.segments:
            if segment.name == name:
                return segment
        known = ', '.join(s.name for s in self.segments)
        raise ValueError(f'segment {name!r} is not in {self.source} (segments: {known})')


def _material_preset(material: MaterialSpec) -> Callable[[], MaterialSpec]:
    return lambda: material


MATERIAL_PRESETS: dict[str, Callable[[], MaterialSpec]] = {
    name: _material_preset(material) for name, material in defaults.MATERIALS.items()
}


def _is_name(value: str) -> bool:
    return value.isidentifier() and value.lower() == value


def parse_experiment(data: Mapping[str, Any], source: str, base: Path) -> ExperimentConfig:
    section = Section(data, source)
    version = section.integer('format', FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise section.error('format', f'this stack reads experiment files of format '
                                      f'{FORMAT_VERSION}, got {version}')
    robot = section.string('robot', 'skin')
    if not _is_name(robot):
        raise section.error('robot', f'expected a lower-case ROS name, got {robot!r}')
    max_pressure = section.number(
        'max_pressure', 'Pa', defaults.MAX_PRESSURE, low=0.0, strict_low=True, high=700e3
    )
    command_timeout = section.number(
        'command_timeout', 's', defaults.COMMAND_TIMEOUT, low=0.0, strict_low=True, high=10.0
    )
    segments = []
    for segment_section in section.sections(
        'segments', 'a non-empty list of mappings, one per segment, base first'
    ):
        name = segment_section.string('name', expected='a lower-case ROS name (seg0)')
        if not _is_name(name):
            raise segment_section.error('name', f'expected a lower-case ROS name, got {name!r}')
        segments.append(
            segment_section.build(
                '',
                SegmentSpec,
                name=name,
                skin=_resolve(segment_section, 'skin', defaults.SKINS, parse_skin, base),
                material=_resolve(
                    segment_section, 'material', MATERIAL_PRESETS, parse_material, base
                ),
                radius=segment_section.number(
                    'radius', 'm', defaults.RADIUS, low=0.0, strict_low=True, high=0.2
                ),
                length=segment_section.number(
                    'length', 'm', defaults.LENGTH, low=0.0, strict_low=True, high=1.0
                ),
                bending_stiffness=segment_section.number(
                    'bending_stiffness',
                    'N m^2',
                    defaults.GENERALIZED_STIFFNESS,
                    low=0.0,
                    strict_low=True,
                ),
                # Absent: derived from the skin's slack and the learned geometry (docs/design.md
                # §5).
                curvature_offset=(
                    segment_section.number('curvature_offset', '1/m', low=0.0, high=20.0)
                    if segment_section.has('curvature_offset') else None
                ),
            )
        )
        segment_section.finish()
    names = [s.name for s in segments]
    if len(set(names)) != len(names):
        raise section.error('segments', f'segment names must be unique, got {names}')
    sim = section.section(SIM_KEY, {}).data
    session = section.section(SESSION_KEY, {}).data
    section.finish()
    return ExperimentConfig(
        robot=robot,
        segments=tuple(segments),
        max_pressure=max_pressure,
        command_timeout=command_timeout,
        sim=sim,
        session=session,
        source=source,
    )


def load_experiment(path: str | Path | None) -> ExperimentConfig:
    """Load the experiment in ``path``; with no path (or ''), the packaged default one."""
    if path is None or str(path) == '':
        return ExperimentConfig()
    return parse_experiment(load_yaml(path), str(path), Path(path).resolve().parent)
