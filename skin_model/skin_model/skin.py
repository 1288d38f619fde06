"""What the stack knows about a skin, a material and a segment: small immutable specs."""

from __future__ import annotations

from dataclasses import dataclass, field
import math

from skin_model.actuator import ForceSurface
from skin_model.calibration import SensorCalibration
from skin_model.geometry import SkinStretch
from skin_model.kinematics import slack_curvature_offset
from skin_model.stiffness import second_moment_hollow, second_moment_solid
from skin_model.validation import non_negative, positive

#: Names of the six sensors in the order of sensors/raw (docs/design.md §3).
SENSOR_NAMES = ('v1', 'v2', 'v3', 'v4', 'h1', 'h2')
ACTUATOR_NAMES = ('a1', 'a2', 'a3', 'a4')


@dataclass(frozen=True)
class I2cAddresses:
    """7-bit I2C addresses of a skin's six sensor boards and four pressure regulators."""

    sensors: tuple[int, ...]
    regulators: tuple[int, ...]

    def __post_init__(self) -> None:
        if len(self.sensors) != 6 or len(self.regulators) != 4:
            raise ValueError('i2c needs 6 sensor and 4 regulator addresses')
        for address in (*self.sensors, *self.regulators):
            if not 0x08 <= address <= 0x77:
                raise ValueError(f'i2c address {address:#x} is outside the 7-bit range 0x08-0x77')
        if len(set(self.sensors) | set(self.regulators)) != 10:
            raise ValueError('i2c addresses of one skin must be distinct')


@dataclass(frozen=True)
class SkinSpec:
    """A characterised skin: six sensor calibrations, four actuator surfaces, fabric geometry."""

    name: str
    sensors: tuple[SensorCalibration, ...]  # v1..v4, h1, h2
    actuators: tuple[ForceSurface, ...]  # a1..a4
    tab_length: float = 0.0275  # m, inextensible polystyrene tabs c (2019 Eq 4)
    stretch: SkinStretch = field(default_factory=SkinStretch)
    #: Radial distance of the vertical sensors' neutral line outside the segment surface, m.
    sensor_standoff: float = 0.0
    i2c: I2cAddresses | None = None
    #: Fabric dead band an elongating vertical sensor takes up before it stretches, m; the origin
    #: of the curvature offset, slack / (l r) on a segment of length l (docs/design.md §5). 0:
    #: none.
    slack: float = 0.0

    def __post_init__(self) -> None:
        if len(self.sensors) != 6:
            raise ValueError(f'a skin has 6 sensors (v1-v4, h1, h2), got {len(self.sensors)}')
        if len(self.actuators) != 4:
            raise ValueError(f'a skin has 4 actuators, got {len(self.actuators)}')
        non_negative('tab_length', self.tab_length, 'm')
        non_negative('sensor_standoff', self.sensor_standoff, 'm')
        non_negative('slack', self.slack, 'm')

    @property
    def vertical(self) -> tuple[SensorCalibration, ...]:
        return self.sensors[:4]

    @property
    def horizontal(self) -> tuple[SensorCalibration, ...]:
        return self.sensors[4:]


@dataclass(frozen=True)
class MaterialSpec:
    """Nominal properties of a segment material, as a user would know them."""

    name: str
    elastic_modulus: float  # Pa, of the bare material (0 = unknown)
    density: float  # kg/m^3
    inner_radius: float = 0.0  # m, 0 for a solid cylinder

    def __post_init__(self) -> None:
        non_negative('elastic_modulus', self.elastic_modulus, 'Pa')
        positive('density', self.density, 'kg/m^3')
        non_negative('inner_radius', self.inner_radius, 'm')

    def second_moment(self, radius: float) -> float:
        """I (m^4) of this material's section at outer ``radius``."""
        if self.inner_radius > 0.0:
            return second_moment_hollow(radius, self.inner_radius)
        return second_moment_solid(radius)


@dataclass(frozen=True)
class SegmentSpec:
    """One segment of a stack as configured: nominal geometry, skin, material and stiffness."""

    name: str
    skin: SkinSpec
    material: MaterialSpec
    radius: float  # m, nominal; the estimator learns the real one
    length: float  # m, nominal
    bending_stiffness: float  # N m^2, configured K_b (skin and segment)
    #: An explicit curvature offset e (1/m), e.g. 1.5 for the paper's hardware (2019 §V-A); None:
    #: derived from the skin's slack and the learned geometry (``offset_at``).
    curvature_offset: float | None = None

    def __post_init__(self) -> None:
        positive('radius', self.radius, 'm')
        positive('length', self.length, 'm')
        positive('bending_stiffness', self.bending_stiffness, 'N m^2')
        if self.curvature_offset is not None and not math.isfinite(self.curvature_offset):
            raise ValueError('curvature_offset must be finite (1/m)')

    def offset_at(self, radius: float, length: float) -> float:
        """
        Return the curvature offset e (1/m) at a learned ``radius`` and ``length`` (m).

        The configured one when the experiment sets it, otherwise the skin's slack over l r, r
        the sensor line's radius (learned radius plus the skin's standoff; docs/design.md §5).
        """
        if self.curvature_offset is not None:
            return self.curvature_offset
        return slack_curvature_offset(
            self.skin.slack, length, radius + self.skin.sensor_standoff
        )
