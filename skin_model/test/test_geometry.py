import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.geometry import (
    horizontal_length,
    radius_from_horizontal,
    rest_geometry,
    SkinStretch,
)

C = 0.0275  # m, tab length c (2019 Eq 4)
#: 2019 §V-A: Delta_skin measured on 35, 40 and 45 mm diameter segments.
PAPER_DELTA = {0.035: 0.0, 0.040: 0.008, 0.045: 0.016}


@pytest.mark.parametrize('diameter, delta', sorted(PAPER_DELTA.items()))
def test_skin_stretch_matches_the_paper(diameter, delta):
    assert SkinStretch().delta(diameter / 2.0) == pytest.approx(delta, abs=1e-12)


def test_skin_stretch_is_a_spring_of_about_half_the_circumference_growth():
    # docs/design.md §5: about 0.51 of the circumference growth; 16 mm over pi * 10 mm.
    assert SkinStretch().ratio == pytest.approx(16.0 / (math.pi * 10.0), rel=1e-12)
    assert SkinStretch().ratio == pytest.approx(0.51, abs=0.005)
    # Thinner than the reference segment, the skin is not stretched beyond the sensors.
    assert SkinStretch().delta(0.015) == 0.0
    with pytest.raises(ValueError, match='radius'):
        SkinStretch().delta(-0.01)
    with pytest.raises(ValueError, match='ratio'):
        SkinStretch(ratio=1.0)


@pytest.mark.parametrize('diameter', [0.035, 0.040, 0.045])
def test_horizontal_length_is_2019_eq4_solved_for_l(diameter):
    radius = diameter / 2.0
    by_hand = 2.0 * math.pi * radius - C - PAPER_DELTA[diameter]
    assert horizontal_length(radius, C, SkinStretch()) == pytest.approx(by_hand, abs=1e-12)


@pytest.mark.parametrize('diameter', [0.035, 0.040, 0.045])
def test_radius_from_horizontal_inverts_eq4(diameter):
    radius = diameter / 2.0
    stretch = SkinStretch()
    lh = 2.0 * math.pi * radius - C - PAPER_DELTA[diameter]
    assert radius_from_horizontal([lh, lh], C, stretch) == pytest.approx(radius, abs=1e-12)
    # The two sensors are averaged (2019 Eq 4: l_s,h is their mean).
    pair = [lh - 0.002, lh + 0.002]
    assert radius_from_horizontal(pair, C, stretch) == pytest.approx(radius, abs=1e-12)
    # And Eq 4 with the paper's Delta_skin gives the same radius.
    assert (lh + C + PAPER_DELTA[diameter]) / (2.0 * math.pi) == pytest.approx(radius, abs=1e-12)


@pytest.mark.parametrize('radius', np.linspace(0.010, 0.040, 31))
def test_radius_round_trip_over_sizes(radius):
    stretch = SkinStretch()
    lh = horizontal_length(radius, C, stretch)
    assert radius_from_horizontal([lh, lh], C, stretch) == pytest.approx(radius, abs=1e-12)


def test_radius_rejects_bad_lengths():
    stretch = SkinStretch()
    with pytest.raises(ValueError, match=r'horizontal_lengths\[1\] must be > 0'):
        radius_from_horizontal([0.08, -0.08], C, stretch)
    with pytest.raises(ValueError, match='horizontal_lengths must be one-dimensional'):
        radius_from_horizontal([[0.08, 0.08]], C, stretch)
    with pytest.raises(ValueError, match='horizontal_lengths must be finite'):
        radius_from_horizontal([0.08, math.nan], C, stretch)
    with pytest.raises(ValueError, match='tab_length'):
        radius_from_horizontal([0.08, 0.08], -C, stretch)


def test_rest_geometry_with_the_paper_rest_lengths():
    # 2019 §V-A: l_s1..4 = 100.4, 103.3, 101.7, 98.4 mm, overall average l_seg = 100.9 mm.
    rest = np.array([0.1004, 0.1033, 0.1017, 0.0984])
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-4, (50, 4))
    vertical = rest + noise - noise.mean(axis=0)
    lh = horizontal_length(0.0186, C, SkinStretch())  # r = 18.6 mm measured in 2019 §V-A
    horizontal = np.full((50, 2), lh) + np.array([-0.001, 0.001])
    geometry = rest_geometry(vertical, horizontal, C, SkinStretch())
    assert geometry.rest_lengths == pytest.approx(tuple(rest), abs=1e-12)
    assert geometry.length == pytest.approx(0.1009, abs=0.0001)
    assert geometry.radius == pytest.approx(0.0186, abs=1e-12)


def test_rest_geometry_rejects_wrong_shapes():
    good_v, good_h = np.full((3, 4), 0.1), np.full((3, 2), 0.09)
    with pytest.raises(ValueError, match=r'vertical_samples must have shape \(n, 4\)'):
        rest_geometry(np.full((3, 3), 0.1), good_h, C, SkinStretch())
    with pytest.raises(ValueError, match=r'horizontal_samples must have shape \(n, 2\)'):
        rest_geometry(good_v, np.full(2, 0.09), C, SkinStretch())
    with pytest.raises(ValueError, match='finite'):
        rest_geometry(np.full((3, 4), math.nan), good_h, C, SkinStretch())
    with pytest.raises(ValueError, match=r'rest_lengths\[0\]'):
        rest_geometry(np.zeros((3, 4)), good_h, C, SkinStretch())


def test_default_skin_geometry():
    skin = defaults.paper_skin()
    assert skin.tab_length == pytest.approx(C)
    assert skin.stretch == SkinStretch()
    # On the default 35 mm segment the horizontal sensors carry their 16.5 mm pre-strain.
    lh = horizontal_length(0.0175, C, skin.stretch)
    assert lh - skin.horizontal[0].gauge_length == pytest.approx(0.0165, abs=1e-12)
