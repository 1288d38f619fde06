import math

import numpy as np
import pytest

from skin_model import metrics
from skin_model.metrics import control_metrics, error_per_second, hold, rms_error


def first_order(t, start, size, tau, delay=0.0):
    """A first-order response to a step of ``size`` at ``start``."""
    return np.where(t < start + delay, 0.0, size * (1.0 - np.exp(-(t - start - delay) / tau)))


def test_error_per_second_is_the_time_average_of_the_error():
    t = np.linspace(0.0, 10.0, 1001)
    reference = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    measured = np.column_stack([np.full_like(t, 0.7), np.full_like(t, 0.4)])
    assert error_per_second(t, reference, measured) == pytest.approx(0.5)
    assert rms_error(reference, measured) == pytest.approx(0.5)
    # Uneven sampling does not bias it: the integral is over time, not samples.
    uneven = np.concatenate([np.linspace(0, 1, 500, endpoint=False), np.linspace(1, 10, 50)])
    errors = np.where(uneven < 1.0, 1.0, 0.0)
    ref = np.column_stack([errors, np.zeros_like(uneven)])
    zero = np.zeros((len(uneven), 2))
    assert error_per_second(uneven, ref, zero) == pytest.approx(0.1, abs=0.02)


def test_settling_time_of_a_first_order_response_is_tau_ln_10():
    t = np.arange(0.0, 8.0, 0.01)
    tau = 0.3
    reference = np.column_stack([np.where(t >= 2.0, 1.0, 0.0), np.zeros_like(t)])
    measured = np.column_stack([first_order(t, 2.0, 0.9, tau), np.zeros_like(t)])
    result = control_metrics(t, reference, measured)
    (step,) = result.steps
    assert step.start == pytest.approx(2.0) and step.size == pytest.approx(1.0)
    # Settled within 10 % of the step (0.1) of its final value 0.9: at tau ln(9) from the step.
    assert step.settling_time == pytest.approx(tau * math.log(9.0), abs=0.011)
    assert step.final[0] == pytest.approx(0.9, abs=1e-3)
    assert step.steady_error == pytest.approx(0.1, abs=1e-3) and step.overshoot < 1e-6
    assert result.settling_time == step.settling_time


def test_overshoot_and_a_response_that_never_settles():
    t = np.arange(0.0, 6.0, 0.01)
    reference = np.column_stack([np.zeros_like(t), np.where(t >= 1.0, -2.0, 0.0)])
    ringing = -2.0 * (1.0 - np.exp(-(t - 1.0) / 0.2) * np.cos(8.0 * (t - 1.0)))
    measured = np.column_stack([np.zeros_like(t), np.where(t >= 1.0, ringing, 0.0)])
    (step,) = metrics.step_responses(t, reference, measured)
    # The first peak past -2 1/m, in the step's direction, as a fraction of the 2 1/m step.
    after = t >= 1.0
    assert step.overshoot == pytest.approx(np.max(-(ringing[after] - step.final[1])) / 2.0)
    assert step.overshoot > 0.1
    assert 0.0 < step.settling_time < 2.0
    oscillating = np.column_stack([np.zeros_like(t), np.where(t >= 1.0, -2.0 + np.sin(20 * t), 0)])
    (never,) = metrics.step_responses(t, reference, oscillating)
    assert math.isnan(never.settling_time) and not never.settled
    # Censored at its dwell, from the step at 1 s to the run's end.
    assert never.dwell == pytest.approx(t[-1] - 1.0)
    assert never.censored_settling_time == never.dwell
    result = control_metrics(t, reference, oscillating)
    assert result.settled == () and len(result.steps) == 1
    assert result.settling_time == result.settling_time_median == pytest.approx(t[-1] - 1.0)


def test_a_step_that_never_settles_counts_at_its_dwell():
    # Two steps of 1 1/m held 3 s each (1-4 s in x, 4-7 s in y): the first settles 0.5 s after
    # it, the second rings about its target until the run ends.
    t = np.round(np.arange(0.0, 7.0 + 1e-9, 0.01), 10)
    reference = np.column_stack([np.where(t >= 1.0, 1.0, 0.0), np.where(t >= 4.0, 1.0, 0.0)])
    x = np.where(t >= 1.5, 1.0, 0.0)
    y = np.where(t >= 4.0, 1.0 + 0.5 * np.cos(4.0 * np.pi * (t - 4.0)), 0.0)
    result = control_metrics(t, reference, np.column_stack([x, y]))
    first, second = result.steps
    assert first.settling_time == pytest.approx(0.5) and first.dwell == pytest.approx(3.0)
    assert math.isnan(second.settling_time) and second.dwell == pytest.approx(3.0)
    # The censored mean: (0.5 + 3.0) / 2, not 0.5 over the one that settled; 1 of 2 settled.
    assert result.settling_time == pytest.approx(1.75)
    assert result.settling_time_median == pytest.approx(1.75)
    assert result.censored_settling_times == pytest.approx((0.5, 3.0))
    assert len(result.settled) == 1 and len(result.steps) == 2
    assert result.settling_time_std == pytest.approx(np.std([0.5, 3.0], ddof=1))


def test_a_controller_that_never_settles_looks_no_faster_than_a_slow_one():
    t = np.round(np.arange(0.0, 7.0 + 1e-9, 0.01), 10)
    reference = np.column_stack([np.where(t >= 1.0, 1.0, 0.0), np.where(t >= 4.0, 1.0, 0.0)])
    fast = np.column_stack([np.where(t >= 1.5, 1.0, 0.0), np.where(t >= 4.5, 1.0, 0.0)])
    slow = np.column_stack([np.where(t >= 2.5, 1.0, 0.0), np.where(t >= 5.5, 1.0, 0.0)])
    never = fast.copy()
    never[:, 1] = np.where(t >= 4.0, 1.0 + 0.5 * np.cos(4.0 * np.pi * (t - 4.0)), 0.0)
    times = {name: control_metrics(t, reference, measured).settling_time
             for name, measured in (('fast', fast), ('slow', slow), ('never', never))}
    assert times['fast'] == pytest.approx(0.5) and times['slow'] == pytest.approx(1.5)
    # 0.5 and 3.0 (censored): slower than the one that settles in 1.5 s each time.
    assert times['never'] > times['slow']


def test_small_or_short_steps_are_not_judged():
    t = np.arange(0.0, 4.0, 0.01)
    small = np.column_stack([np.where(t >= 1.0, 0.01, 0.0), np.zeros_like(t)])
    assert metrics.step_responses(t, small, np.zeros_like(small)) == []
    short = np.column_stack([np.where(t >= 3.7, 1.0, 0.0), np.zeros_like(t)])  # 0.3 s held
    assert metrics.step_responses(t, short, np.zeros_like(short)) == []


def test_hold_puts_a_series_on_other_times():
    values = hold([0.0, 1.0, 2.0], [(0, 0), (1, 1), (2, 2)], [0.5, 1.0, 1.9, 5.0, -1.0])
    assert values.tolist() == [[0, 0], [1, 1], [1, 1], [2, 2], [0, 0]]


@pytest.mark.parametrize(('args', 'message'), [
    (([0.0, 1.0], [(0, 0)], [(0, 0), (0, 0)]), r'reference must be 2 rows'),
    (([0.0, 0.0], [(0, 0)] * 2, [(0, 0)] * 2), 't must increase'),
    (([0.0, 1.0], [(0, math.nan)] * 2, [(0, 0)] * 2), r'reference must be finite \(1/m\)'),
])
def test_bad_series_are_refused_by_name(args, message):
    with pytest.raises(ValueError, match=message):
        control_metrics(*args)


def test_loop_latency_pairs_each_output_with_its_sample_by_stamp():
    ms = 1_000_000
    samples = {stamp * 10 * ms: stamp * 10 * ms + 1 * ms for stamp in range(200)}
    # Each output 2 ms after its sample, but the last one 15 ms (a late command); one output
    # whose sample the bag lacks is not paired.
    outputs = [(s, p + 2 * ms) for s, p in list(samples.items())[:-1]]
    outputs += [(199 * 10 * ms, samples[199 * 10 * ms] + 15 * ms), (5 * ms, 6 * ms)]
    latency = metrics.loop_latency(samples, outputs)
    assert latency is not None and latency.count == 200
    assert latency.median == pytest.approx(2.0) and latency.maximum == pytest.approx(15.0)
    assert latency.p99 == pytest.approx(2.0)  # one late period of 200 is not the 99th percentile
    assert metrics.loop_latency(samples, [(5 * ms, 6 * ms)]) is None


def test_percentile_is_the_nearest_rank_and_refuses_a_fraction_outside_0_1():
    assert metrics.percentile([3.0, 1.0, 2.0, 4.0], 0.5) == 2.0
    assert metrics.percentile([3.0, 1.0, 2.0, 4.0], 1.0) == 4.0
    assert math.isnan(metrics.percentile([], 0.99))
    with pytest.raises(ValueError, match=r'fraction must lie in \[0, 1\], got 99'):
        metrics.percentile([1.0], 99)
