import math

import pytest

from skin_model.filters import DEFAULT_ALPHA, ExponentialFilter


def test_paper_alpha():
    # 2019 §III-B: s_f = 0.8 s_r + 0.2 s_f,prev.
    assert DEFAULT_ALPHA == 0.8
    assert ExponentialFilter().alpha == 0.8


def test_step_response_by_hand():
    f = ExponentialFilter()
    assert f.update([0.0, 10.0]) == [0.0, 10.0]  # the first sample passes
    out = [f.update([1.0, 0.0]) for _ in range(4)]
    # Channel 0: 1 - 0.2^n; channel 1: 10 * 0.2^n.
    for n, (a, b) in enumerate(out, start=1):
        assert a == pytest.approx(1.0 - 0.2**n, abs=1e-15)
        assert b == pytest.approx(10.0 * 0.2**n, abs=1e-14)


def test_one_update_is_the_papers_formula():
    f = ExponentialFilter(alpha=0.8)
    f.update([0.100, 0.090])
    assert f.update([0.110, 0.080]) == pytest.approx(
        [0.8 * 0.110 + 0.2 * 0.100, 0.8 * 0.080 + 0.2 * 0.090], abs=1e-15
    )


def test_reset_and_channel_change_restart():
    f = ExponentialFilter(alpha=0.5)
    f.update([1.0])
    f.reset()
    assert f.update([3.0]) == [3.0]
    assert f.update([1.0, 2.0]) == [1.0, 2.0]
    assert f.update([3.0, 4.0]) == [2.0, 3.0]
    assert ExponentialFilter(alpha=1.0).update([5.0]) == [5.0]


def test_non_finite_samples_are_refused_and_leave_the_state():
    f = ExponentialFilter()
    f.update([1.0, 1.0])
    with pytest.raises(ValueError, match=r'values\[1\] must be finite'):
        f.update([2.0, math.nan])
    assert f.update([1.0, 1.0]) == [1.0, 1.0]


@pytest.mark.parametrize('alpha', [0.0, -0.1, 1.1, math.nan])
def test_bad_alpha(alpha):
    with pytest.raises(ValueError, match='alpha'):
        ExponentialFilter(alpha=alpha)


def test_smooth_is_update_of_one_channel():
    f, g = ExponentialFilter(alpha=0.7), ExponentialFilter(alpha=0.7)
    for value in (0.1, 0.13, 0.09, 0.2):
        assert f.smooth(value) == g.update([value])[0]  # bit for bit
    f.reset()
    assert f.smooth(0.5) == 0.5  # restarted: the sample passes
    with pytest.raises(ValueError, match=r'values\[0\] must be finite'):
        f.smooth(math.inf)
    assert f.smooth(0.5) == 0.5  # the refused sample left the state alone
