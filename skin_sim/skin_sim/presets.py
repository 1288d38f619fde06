"""The simulator's true materials and skins: YAML presets, loaded and checked field by field."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skin_model import defaults
from skin_model.config import ConfigError, load_yaml, parse_skin, Section, SIM_KEY
from skin_model.skin import SkinSpec
from skin_model.validation import non_negative, positive

#: Packaged presets: presets/materials/<name>.yaml and presets/skins/<name>.yaml.
PRESET_DIR = Path(__file__).resolve().parent / 'presets'
MATERIAL_DIR = PRESET_DIR / 'materials'
SKIN_DIR = PRESET_DIR / 'skins'

#: Defaults of a skin's simulator-only fields (the ``sim`` mapping of a skin file).
DEFAULT_BUCKLE_RATIO = 0.05
DEFAULT_NOISE_STD = 3.0  # IC
DEFAULT_SKIN_MASS = 0.040  # kg


@dataclass(frozen=True)
class MaterialPreset:
    """A true segment material: what the segment really is, which the estimators must learn."""

    name: str
    bending_stiffness: float  # N m^2, skin and segment together (2019 §V-B)
    radius: float  # m
    length: float  # m
    density: float  # kg/m^3
    inner_radius: float = 0.0  # m, 0 for a solid cylinder
    damping_time: float = 0.1  # s, Kelvin-Voigt retardation: damping = damping_time * K_b
    creep_ratio: float = 0.0  # creep branch stiffness over K_b (standard linear solid)
    creep_time: float = 2.0  # s, creep branch time constant
    source: str = '<code>'

    def __post_init__(self) -> None:
        positive('bending_stiffness', self.bending_stiffness, 'N m^2')
        positive('radius', self.radius, 'm')
        positive('length', self.length, 'm')
        positive('density', self.density, 'kg/m^3')
        non_negative('inner_radius', self.inner_radius, 'm')
        if self.inner_radius >= self.radius:
            raise ValueError(
                f'inner_radius ({self.inner_radius:g} m) must be smaller than '
                f'radius ({self.radius:g} m)'
            )
        non_negative('damping_time', self.damping_time, 's')
        non_negative('creep_ratio', self.creep_ratio, '(N m^2 per N m^2)')
        positive('creep_time', self.creep_time, 's')


@dataclass(frozen=True)
class SkinPreset:
    """A true skin: its real calibrations and force surfaces and the simulator-only physics."""

    #: The skin as it really is; its ``slack`` is the fabric dead band a vertical sensor takes up
    #: before it stretches (skin_sim.sensors.fabric_length), the origin of the curvature offset.
    spec: SkinSpec
    #: A compressed (buckled) sensor reads its installed length less this fraction of the
    #: compression.
    buckle_ratio: float = DEFAULT_BUCKLE_RATIO
    noise_std: float = DEFAULT_NOISE_STD  # IC, Gaussian reading noise
    mass: float = DEFAULT_SKIN_MASS  # kg, spread evenly along the segment
    source: str = '<code>'

    def __post_init__(self) -> None:
        non_negative('buckle_ratio', self.buckle_ratio, '(m/m)')
        if self.buckle_ratio >= 1.0:
            raise ValueError(f'buckle_ratio must be < 1 (m/m), got {self.buckle_ratio}')
        non_negative('noise_std', self.noise_std, 'IC')
        non_negative('mass', self.mass, 'kg')

    @property
    def name(self) -> str:
        return self.spec.name


def parse_material_preset(data: Mapping[str, Any], source: str, path: str = '') -> MaterialPreset:
    """Build a MaterialPreset from a material mapping; errors name source, field and unit."""
    section = Section(data, source, path)
    name = section.string('name')
    # A preset named like one of skin_model's materials inherits its density and bore, so the
    # numbers exist once; a new material must give them.
    nominal = defaults.MATERIALS.get(name)
    if nominal is None:
        density = section.number('density', 'kg/m^3', low=0.0, strict_low=True)
        inner_radius = section.number('inner_radius', 'm', 0.0, low=0.0)
    else:
        density = section.number('density', 'kg/m^3', nominal.density, low=0.0, strict_low=True)
        inner_radius = section.number('inner_radius', 'm', nominal.inner_radius, low=0.0)
    stiffness = section.number('bending_stiffness', 'N m^2', low=0.0, strict_low=True)
    radius = section.number('radius', 'm', low=0.0, strict_low=True, high=0.2)
    length = section.number('length', 'm', low=0.0, strict_low=True, high=1.0)
    damping_time = section.number('damping_time', 's', 0.1, low=0.0, high=10.0)
    creep_ratio = section.number('creep_ratio', '(N m^2 per N m^2)', 0.0, low=0.0, high=1.0)
    creep_time = section.number('creep_time', 's', 2.0, low=0.0, strict_low=True, high=100.0)
    section.finish()
    try:
        return MaterialPreset(
            name=name,
            bending_stiffness=stiffness,
            radius=radius,
            length=length,
            density=density,
            inner_radius=inner_radius,
            damping_time=damping_time,
            creep_ratio=creep_ratio,
            creep_time=creep_time,
            source=source,
        )
    except ValueError as error:
        raise ConfigError(source, path, str(error)) from None


def parse_skin_preset(data: Mapping[str, Any], source: str, path: str = '') -> SkinPreset:
    """Build a SkinPreset: a skin_model skin mapping plus its optional ``sim`` mapping."""
    spec = parse_skin(data, source, path)
    sim = Section(data, source, path).section(SIM_KEY, {})
    if sim.has('sensor_slack'):
        # The slack is the skin's, not only the simulator's: the estimator derives the offset
        # from it (docs/design.md §5).
        raise sim.error('sensor_slack', "moved: the fabric slack is the skin's top-level "
                                        '`slack` field now (m), read by the estimator too')
    buckle = sim.number('buckle_ratio', '(m/m)', DEFAULT_BUCKLE_RATIO, low=0.0, high=0.99)
    noise = sim.number('noise_std', 'IC', DEFAULT_NOISE_STD, low=0.0, high=1e4)
    mass = sim.number('mass', 'kg', DEFAULT_SKIN_MASS, low=0.0, high=10.0)
    sim.finish()
    try:
        return SkinPreset(
            spec=spec,
            buckle_ratio=buckle,
            noise_std=noise,
            mass=mass,
            source=source,
        )
    except ValueError as error:
        raise ConfigError(source, sim.path, str(error)) from None


def material_preset_names() -> list[str]:
    """Names of the packaged true materials."""
    return sorted(p.stem for p in MATERIAL_DIR.glob('*.yaml'))


def skin_preset_names() -> list[str]:
    """Names of the packaged true skins."""
    return sorted(p.stem for p in SKIN_DIR.glob('*.yaml'))


def _locate(name_or_path: str | Path, directory: Path, known: list[str], kind: str,
            base: Path | None, field: str, source: str) -> Path:
    value = str(name_or_path)
    if not value:
        raise ConfigError(source, field, f'expected a {kind} preset name or a YAML file path')
    if value in known:
        return directory / f'{value}.yaml'
    path = Path(value)
    if path.suffix not in ('.yaml', '.yml'):
        raise ConfigError(
            source, field, f'unknown {kind} preset {value!r} (known: {", ".join(known)})'
        )
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise ConfigError(source, field, f'no such {kind} file {str(path)!r}')
    return path


def load_material_preset(
    name_or_path: str | Path,
    base: Path | None = None,
    field: str = 'material',
    source: str = '<argument>',
) -> MaterialPreset:
    """
    Load a true material by preset name or YAML path (relative paths are taken from ``base``).

    Raises skin_model.config.ConfigError naming ``source`` and ``field`` for an unknown preset or
    a missing file, and naming the file and field for a malformed or invalid one.
    """
    path = _locate(
        name_or_path, MATERIAL_DIR, material_preset_names(), 'material', base, field, source
    )
    return parse_material_preset(load_yaml(path), str(path))


def load_skin_preset(
    name_or_path: str | Path,
    base: Path | None = None,
    field: str = 'skin',
    source: str = '<argument>',
) -> SkinPreset:
    """Load a true skin by preset name or YAML path, like load_material_preset."""
    path = _locate(name_or_path, SKIN_DIR, skin_preset_names(), 'skin', base, field, source)
    return parse_skin_preset(load_yaml(path), str(path))
