"""The exponential filter of 2019 §III-B, one channel."""

import math

import pytest

from skin_model.filters import DEFAULT_ALPHA, ExponentialFilter


def test_paper_alpha():
    # 2019 §III-B: s_f = 0.8 s_r + 0.2 s_f,prev.
    assert DEFAULT_ALPHA == 0.8
    assert ExponentialFilter().alpha == 0.8


def test_step_response_by_hand():
    f = ExponentialFilter()
    assert f.smooth(0.0) == 0.0  # the first sample passes
    out = [f.smooth(1.0) for _ in range(4)]
    for n, value in enumerate(out, start=1):
        assert value == pytest.approx(1.0 - 0.2**n, abs=1e-15)


def test_one_sample_is_the_papers_formula():
    f = ExponentialFilter(alpha=0.8)
    f.smooth(0.100)
    assert f.smooth(0.110) == 0.8 * 0.110 + (1.0 - 0.8) * 0.100  # bit for bit


def test_reset_restarts():
    f = ExponentialFilter(alpha=0.5)
    f.smooth(1.0)
    f.reset()
    assert f.smooth(3.0) == 3.0
    assert f.smooth(1.0) == 2.0
    assert ExponentialFilter(alpha=1.0).smooth(5.0) == 5.0


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_samples_are_refused_and_leave_the_state(bad):
    f = ExponentialFilter(alpha=0.5)
    f.smooth(1.0)
    with pytest.raises(ValueError, match='value must be finite'):
        f.smooth(bad)
    assert f.smooth(3.0) == 2.0


@pytest.mark.parametrize('alpha', [0.0, -0.1, 1.1, math.nan])
def test_bad_alpha(alpha):
    with pytest.raises(ValueError, match='alpha'):
        ExponentialFilter(alpha=alpha)
