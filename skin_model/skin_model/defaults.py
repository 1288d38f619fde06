"""Defaults from the papers (docs/design.md §5): the default skin, materials and segment."""

from __future__ import annotations

from functools import cache
import math

from skin_model.actuator import fit_table_ii, SurfaceFit
from skin_model.calibration import SensorCalibration
from skin_model.geometry import SkinStretch
from skin_model.kinematics import MAP_2018_TO_2019
from skin_model.skin import I2cAddresses, MaterialSpec, SegmentSpec, SkinSpec
from skin_model.units import kn_mm2_to_n_m2, PSI

#: 2018 Table I, in the 2018 numbering: sensor -> (a0 in IC per % strain, a1 in IC).
TABLE_I: dict[int, tuple[float, float]] = {
    1: (101.0, 20400.0),
    2: (100.0, 20900.0),
    3: (65.0, 21300.0),
    4: (97.0, 21600.0),
}
#: 2019 §III-B: 80 mm active gauge, pre-strained by 20 mm onto the 100 mm segment.
VERTICAL_GAUGE_LENGTH = 0.080
#: 2019 §III-B: horizontal sensors carry a 16.5 mm pre-strain on the 35 mm segment, so their gauge
#: is the Eq 4 length there, 2 pi 17.5 mm - c, less 16.5 mm.
TAB_LENGTH = 0.0275
HORIZONTAL_PRESTRAIN = 0.0165
HORIZONTAL_GAUGE_LENGTH = 2.0 * math.pi * 0.0175 - TAB_LENGTH - HORIZONTAL_PRESTRAIN

RADIUS = 0.0175  # m (2019 §III)
LENGTH = 0.100  # m
#: The offset the paper's hardware needed (2019 §V-A): set it as an experiment's curvature_offset.
PAPER_CURVATURE_OFFSET = 1.5  # 1/m
#: The default skin's fabric slack, m: the dead band an elongating vertical sensor takes up before
#: it stretches. Ours derives the offset from it and the learned geometry, e = slack / (l r)
#: (docs/design.md §5): 0.4 1/m on the 100 mm x 17.5 mm segment. A constant 1.5 1/m cannot be a
#: dead band on the paper's own Table I states (they bend 1.4-2.5 1/m, and the paper bounds their
#: error by 0.7 1/m): such a dead band would hide them.
SKIN_SLACK = 0.0007  # m
GENERALIZED_STIFFNESS = kn_mm2_to_n_m2(60.0)  # N m^2 (2019 §V-B)
MAX_PRESSURE = 25.0 * PSI  # Pa
COMMAND_TIMEOUT = 0.5  # s
LEARNING_PRESSURES = (15.0 * PSI, 18.5 * PSI, 22.0 * PSI)  # Pa (2019 §V-B)
#: 2019 Table I: the seven actuation states of the state-estimation test, (p1, p2, p3, p4) in psi.
TABLE_I_STATES_PSI: tuple[tuple[float, float, float, float], ...] = (
    (20, 0, 0, 0), (0, 15, 0, 0), (0, 15, 15, 0), (20, 0, 0, 10), (0, 0, 17, 0), (10, 0, 0, 15),
    (0, 0, 0, 22),
)
#: 2019 §V-B learned K_b of skin and segment, N m^2, as (mean, std).
LEARNED_STIFFNESS = {
    'dragon_skin_10_slow': (kn_mm2_to_n_m2(65.0), kn_mm2_to_n_m2(4.0)),
    'smooth_sil_935': (kn_mm2_to_n_m2(105.0), kn_mm2_to_n_m2(7.0)),
}

MATERIALS: dict[str, MaterialSpec] = {
    # 2019 §III-D moduli; densities from the makers' specific gravities.
    'dragon_skin_10_slow': MaterialSpec('dragon_skin_10_slow', 265e3, 1060.0),
    'smooth_sil_935': MaterialSpec('smooth_sil_935', 536e3, 1240.0),
    # 2018 §IV-C: hollow, 35.0 mm outer and 18 mm inner diameter; modulus not reported.
    'polyethylene_foam': MaterialSpec('polyethylene_foam', 0.0, 30.0, inner_radius=0.009),
}


def vertical_calibration(sensor_2019: int) -> SensorCalibration:
    """2018 Table I fit of the sensor that sits where 2019 sensor ``sensor_2019`` does."""
    sensor_2018 = next(k for k, v in MAP_2018_TO_2019.items() if v == sensor_2019)
    a0, a1 = TABLE_I[sensor_2018]
    return SensorCalibration.from_strain_percent(a0, a1, VERTICAL_GAUGE_LENGTH)


def horizontal_calibration(index: int) -> SensorCalibration:
    """Horizontal sensors were not characterised in 2018; we give them Table I sensors 1 and 2."""
    a0, a1 = TABLE_I[index]
    return SensorCalibration.from_strain_percent(a0, a1, HORIZONTAL_GAUGE_LENGTH)


@cache
def actuator_fit(actuator_2019: int) -> SurfaceFit:
    """2019 Eq 3 surface fitted to the 2018 Table II curves of the matching actuator."""
    actuator_2018 = next(k for k, v in MAP_2018_TO_2019.items() if v == actuator_2019)
    return fit_table_ii(actuator_2018)


@cache
def paper_skin() -> SkinSpec:
    """Build the default skin: 2018 Table I sensors on 2019 gauges, Table II actuators."""
    sensors = tuple(vertical_calibration(i) for i in (1, 2, 3, 4)) + tuple(
        horizontal_calibration(i) for i in (1, 2)
    )
    return SkinSpec(
        name='paper_2019',
        sensors=sensors,
        actuators=tuple(actuator_fit(i).surface for i in (1, 2, 3, 4)),
        tab_length=TAB_LENGTH,
        stretch=SkinStretch(),
        sensor_standoff=0.0,
        slack=SKIN_SLACK,
        i2c=I2cAddresses(
            sensors=(0x10, 0x11, 0x12, 0x13, 0x14, 0x15), regulators=(0x20, 0x21, 0x22, 0x23)
        ),
    )


SKINS = {'paper_2019': paper_skin}


def default_segment(name: str = 'seg0') -> SegmentSpec:
    """Build the default segment: Dragon Skin 10 Slow, r = 17.5 mm, l = 100 mm."""
    return SegmentSpec(
        name=name,
        skin=paper_skin(),
        material=MATERIALS['dragon_skin_10_slow'],
        radius=RADIUS,
        length=LENGTH,
        bending_stiffness=GENERALIZED_STIFFNESS,
    )
