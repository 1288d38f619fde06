import math

import pytest

from skin_model import defaults, skin

PSI = 6894.757


def test_default_segment_is_design_section_3():
    # One Dragon Skin 10 Slow segment, r = 17.5 mm, l = 100 mm, named seg0 (docs/design.md §3, 2019
    # §III).
    segment = defaults.default_segment()
    assert segment.name == 'seg0'
    assert segment.radius == pytest.approx(0.0175)
    assert segment.length == pytest.approx(0.100)
    assert segment.material.name == 'dragon_skin_10_slow'
    # No offset is configured: it comes from the default skin's 0.7 mm of fabric slack and the
    # geometry, 0.4 1/m on 100 mm x 17.5 mm (docs/design.md §5). The paper's hardware needed
    # 1.5 1/m (2019 §V-A), kept for an experiment file to set.
    assert segment.curvature_offset is None
    assert segment.skin.slack == 0.0007
    assert segment.offset_at(0.0175, 0.100) == pytest.approx(0.0007 / (0.100 * 0.0175))
    assert defaults.PAPER_CURVATURE_OFFSET == 1.5
    assert segment.skin is defaults.paper_skin()


def test_materials_are_the_papers():
    # 2019 §III-D moduli; 2018 §IV-C foam: 35.0 mm outer, 18 mm inner diameter.
    assert defaults.MATERIALS['dragon_skin_10_slow'].elastic_modulus == pytest.approx(265e3)
    assert defaults.MATERIALS['smooth_sil_935'].elastic_modulus == pytest.approx(536e3)
    assert defaults.MATERIALS['polyethylene_foam'].inner_radius == pytest.approx(0.009)
    solid = defaults.MATERIALS['dragon_skin_10_slow'].second_moment(0.0175)
    assert solid == pytest.approx(math.pi * 0.0175**4 / 4.0)


def test_limits_are_the_designs():
    assert defaults.MAX_PRESSURE == pytest.approx(172.4e3, abs=50.0)  # 25 psi
    assert defaults.COMMAND_TIMEOUT == pytest.approx(0.5)
    assert defaults.LEARNING_PRESSURES == pytest.approx((15.0 * PSI, 18.5 * PSI, 22.0 * PSI))


def test_paper_skin_shape():
    paper = defaults.paper_skin()
    assert len(paper.sensors) == 6 and len(paper.actuators) == 4
    assert paper.vertical == paper.sensors[:4]
    assert paper.horizontal == paper.sensors[4:]
    assert paper.i2c is not None
    assert len(set(paper.i2c.sensors) | set(paper.i2c.regulators)) == 10


def test_specs_refuse_bad_values():
    paper = defaults.paper_skin()
    with pytest.raises(ValueError, match='6 sensors'):
        skin.SkinSpec('x', paper.sensors[:5], paper.actuators)
    with pytest.raises(ValueError, match='4 actuators'):
        skin.SkinSpec('x', paper.sensors, paper.actuators[:3])
    with pytest.raises(ValueError, match='tab_length'):
        skin.SkinSpec('x', paper.sensors, paper.actuators, tab_length=-0.01)
    with pytest.raises(ValueError, match='density'):
        skin.MaterialSpec('m', 1e5, 0.0)
    material = defaults.MATERIALS['smooth_sil_935']
    for field, value in (('radius', -0.01), ('length', 0.0), ('bending_stiffness', math.nan)):
        kwargs = {'radius': 0.0175, 'length': 0.1, 'bending_stiffness': 0.06, field: value}
        with pytest.raises(ValueError, match=field):
            skin.SegmentSpec('s', paper, material, **kwargs)
    with pytest.raises(ValueError, match='outside the 7-bit range'):
        skin.I2cAddresses((0x10, 0x11, 0x12, 0x13, 0x14, 0x78), (0x20, 0x21, 0x22, 0x23))
    with pytest.raises(ValueError, match='distinct'):
        skin.I2cAddresses((0x10, 0x11, 0x12, 0x13, 0x14, 0x20), (0x20, 0x21, 0x22, 0x23))
