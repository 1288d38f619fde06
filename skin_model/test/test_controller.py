import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from skin_model import defaults
from skin_model.control import (
    ControlModel,
    CurvatureController,
    feedforward_pressures,
    reachable_set,
)

R, L = 0.0175, 0.100
SURFACES = defaults.paper_skin().actuators
MAX = defaults.MAX_PRESSURE


def model(stiffness=0.065):
    return ControlModel(R, L, stiffness, SURFACES)


def test_reachable_set_at_25_psi():
    smooth = reachable_set(model(0.105), MAX)
    # The figure: Smooth-Sil reaches about 2 1/m at 25 psi.
    for value in (smooth.x_positive, smooth.x_negative, smooth.y_positive, smooth.y_negative):
        assert 1.7 < value < 2.2
    # At its edge the feedforward pressure is max_pressure, just inside it below.
    edge = smooth.x_positive
    assert feedforward_pressures(edge, 0.0, 0.105, R, L, SURFACES)[3] == pytest.approx(MAX)
    dragon = reachable_set(model(0.065), MAX)
    assert dragon.x_positive > smooth.x_positive  # a softer segment bends further


def test_ff_commands_the_model_and_clamps_an_unreachable_reference():
    controller = CurvatureController('ff', MAX, model=model(0.105))
    out = controller.step((1.0, 0.0), None, 0.1)
    assert out.pressures == pytest.approx(feedforward_pressures(1.0, 0.0, 0.105, R, L, SURFACES))
    assert out.feedback == (0.0, 0.0, 0.0, 0.0) and not out.clamped
    far = controller.step((5.0, -5.0), None, 0.1)
    assert far.clamped and far.reference[0] == pytest.approx(controller.reachable.x_positive)
    assert far.pressures[3] == pytest.approx(MAX) and far.pressures[0] == pytest.approx(MAX)


def test_fb_integrates_from_zero_and_ff_fb_on_top_of_the_model():
    fb = CurvatureController('fb', MAX)
    first = fb.step((1.0, 0.0), (0.0, 0.0), 0.1)
    assert first.pressures == pytest.approx((0.0, 0.0, 0.0, 0.75 * 6894.757))
    assert first.error == (1.0, 0.0)
    both = CurvatureController('ff_fb', MAX, model=model())
    out = both.step((1.0, 0.0), (0.5, 0.0), 0.1)
    assert out.feedforward[3] > 0.0
    assert out.pressures[3] == pytest.approx(out.feedforward[3] + 0.75 * 6894.757 * 0.5)
    assert out.feedback[3] == pytest.approx(out.pressures[3] - out.feedforward[3])


def test_the_pd_law_is_rate_independent_per_second_of_error():
    slow, fast = CurvatureController('fb', MAX), CurvatureController('fb', MAX)
    for _ in range(10):
        p_slow = slow.step((1.0, 0.0), (0.0, 0.0), 0.1).pressures
    for _ in range(100):
        p_fast = fast.step((1.0, 0.0), (0.0, 0.0), 0.01).pressures
    assert p_fast == pytest.approx(p_slow)


def test_anti_windup_the_increment_stops_while_clamped():
    controller = CurvatureController('fb', MAX)
    for _ in range(500):  # a large error for 50 s: the pressure sits at max_pressure
        out = controller.step((1.5, 0.0), (0.0, 0.0), 0.1)
    assert out.pressures[3] == pytest.approx(MAX)
    # Once the bend overshoots, the pressure comes down at once instead of unwinding 50 s.
    out = controller.step((1.5, 0.0), (2.0, 0.0), 0.1)
    assert out.pressures[3] < MAX


def test_model_may_change_and_modes_need_what_they_need():
    controller = CurvatureController('ff', MAX, model=model(0.060))
    generalized = controller.step((1.0, 0.0), None, 0.1).pressures[3]
    controller.model = model(0.105)
    learned = controller.step((1.0, 0.0), None, 0.1).pressures[3]
    assert learned > generalized
    with pytest.raises(ValueError, match='mode ff needs a segment model'):
        CurvatureController('ff', MAX).step((1.0, 0.0), None, 0.1)
    with pytest.raises(ValueError, match='mode fb needs a measured curvature'):
        CurvatureController('fb', MAX).step((1.0, 0.0), None, 0.1)
    with pytest.raises(ValueError, match='mode must be one of ff, fb, ff_fb'):
        CurvatureController('pid', MAX)
    with pytest.raises(ValueError, match=r'reference\[0\] must be finite'):
        controller.step((math.nan, 0.0), None, 0.1)


references = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.floats(min_value=-1e9, max_value=1e9), st.sampled_from([0.0, -0.0]))


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(['ff', 'fb', 'ff_fb']),
       st.lists(st.tuples(references, references, st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
                min_size=1, max_size=60),
       st.booleans())
def test_no_reference_ever_commands_outside_the_bounds(mode, sequence, flip):
    """Any references (NaN, inf, huge, flipping sign every period): outputs stay in bounds."""
    controller = CurvatureController(mode, MAX, model=model())
    last_good = None
    for index, (rx, ry, mx, my) in enumerate(sequence):
        if flip and index % 2:
            rx, ry = -rx, -ry
        try:
            out = controller.step((rx, ry), (mx, my), 0.1)
        except ValueError:
            assert not (math.isfinite(rx) and math.isfinite(ry))
            continue
        last_good = out
        assert all(0.0 <= p <= MAX for p in out.pressures)
        assert all(math.isfinite(v) for v in (*out.feedforward, *out.feedback, *out.error))
    assert last_good is None or len(last_good.pressures) == 4


def test_ff_fb_hold_waits_out_the_transient_then_corrects():
    controller = CurvatureController('ff_fb', MAX, model=model(), hold=0.3)
    ff = controller.step((1.0, 0.0), (0.0, 0.0), 0.1).pressures
    assert ff == pytest.approx(controller.feedforward(1.0, 0.0))  # the step: feedforward only
    assert controller.step((1.0, 0.0), (0.5, 0.0), 0.1).pressures == ff
    assert controller.step((1.0, 0.0), (0.9, 0.0), 0.1).pressures == ff
    corrected = controller.step((1.0, 0.0), (0.9, 0.0), 0.1).pressures  # 0.3 s after the step
    assert corrected[3] == pytest.approx(ff[3] + 0.75 * 6894.757 * 0.1)
    # A new reference starts over: feedforward again, the correction forgotten.
    assert controller.step((1.2, 0.0), (0.9, 0.0), 0.1).pressures == pytest.approx(
        controller.feedforward(1.2, 0.0))
    paper = CurvatureController('ff_fb', MAX, model=model())  # hold 0: 2019 Eq 8 at once
    assert paper.step((1.0, 0.0), (0.0, 0.0), 0.1).pressures[3] > ff[3]
