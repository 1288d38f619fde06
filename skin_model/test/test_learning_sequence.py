import math

import numpy as np
import pytest
from scipy import optimize

from skin_model import defaults
from skin_model.learning import (
    bend_direction,
    DEFAULT_SETTLE_TIMEOUT,
    fit_line,
    GoalError,
    plan_steps,
    same_segment,
    settle_timeout,
    SettleCriteria,
    Settled,
    SettleDetector,
    Step,
    step_sample,
    summarize,
    unsettled_sample,
    WindowLines,
)
from skin_model.stiffness import MIN_CURVATURE, second_moment_solid
from skin_model.units import PSI

R = 0.0175
L = 0.100
MAX_P = 25.0 * PSI
SKIN = defaults.paper_skin()


def test_default_plan_is_2019_sequence():
    # 2019 §V-B: each actuator in turn at 15.0, 18.5 and 22.0 psi, 12 samples.
    steps = plan_steps([], [], MAX_P)
    assert len(steps) == 12
    assert [s.index for s in steps] == list(range(1, 13))
    assert [s.actuator for s in steps] == [1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4]
    assert [s.pressure / PSI for s in steps] == pytest.approx([15.0, 18.5, 22.0] * 4)
    assert steps[4].command == (0.0, 18.5 * PSI, 0.0, 0.0)


def test_plan_keeps_the_order_asked_for():
    steps = plan_steps(bytes([3, 1]), [100e3], MAX_P)
    assert [(s.actuator, s.pressure) for s in steps] == [(3, 100e3), (1, 100e3)]


@pytest.mark.parametrize(
    'actuators, pressures, match',
    [
        ([0], [], r'actuators\[0\] = 0: actuators are numbered 1..4'),
        ([1, 5], [], r'actuators\[1\] = 5'),
        ([2, 2], [], r'name an actuator twice'),
        ([], [-1.0], r'pressures\[0\] = -1 Pa .* outside \[0, 172369\] Pa'),
        ([], [100e3, 200e3], r'pressures\[1\] = 200000 Pa \(29.0 psi\) is outside'),
        ([], [math.nan], r'pressures\[0\] = nan must be a finite gauge pressure \(Pa\)'),
        ([], [math.inf], r'pressures\[0\] = inf'),
    ],
)
def test_bad_goals_are_refused_naming_field_and_unit(actuators, pressures, match):
    with pytest.raises(GoalError, match=match):
        plan_steps(actuators, pressures, 172369.0)


def test_settle_timeout_defaults_and_bounds():
    assert settle_timeout(0.0) == DEFAULT_SETTLE_TIMEOUT
    assert settle_timeout(1.5) == 1.5
    for bad in (-1.0, math.nan, math.inf, 1e6):
        with pytest.raises(GoalError, match='settle_timeout'):
            settle_timeout(bad)


# --- settle detection -------------------------------------------------------------------------


def feed(detector, t0, t1, kappa, pressure, rate=100.0, rng=None, noise=0.02, stop=False):
    """Stream curvature and pressures to ``detector``; return the first time it settled.

    ``stop``: stop streaming there, so the detector's state is the one it settled with.
    """
    settled_at = None
    for t in np.arange(t0, t1, 1.0 / rate):
        kx, ky = kappa(t)
        p = pressure(t)
        if rng is not None:
            kx += rng.normal(0.0, noise)
            p = [v + rng.normal(0.0, 0.05 * PSI) for v in p]
        detector.add_pressures(t, p)
        detector.add_curvature(t, kx, ky)
        if settled_at is None and detector.settled:
            settled_at = t
            if stop:
                break
    return settled_at


TARGET = 18.5 * PSI


def filling(t):
    """The regulator fills in 0.3 s from 0.05 s on (18.5 psi on actuator 2)."""
    return [0.0, TARGET * min(1.0, max(0.0, (t - 0.05) / 0.3)), 0.0, 0.0]


def creeping(t, final=-2.0, creep=0.04, creep_time=2.1, lag=0.1):
    """The segment follows with a 0.1 s lag, then creeps the last ``creep`` of the way."""
    t = max(0.0, t - 0.1)
    return (final * (1.0 - (1.0 - creep) * math.exp(-t / lag) - creep * math.exp(-t / creep_time)),
            0.0)


def test_settles_at_the_extrapolated_final_bend_once_the_fast_response_is_over():
    det = SettleDetector((0.0, TARGET, 0.0, 0.0), SettleCriteria(), started_at=0.0)
    settled_at = feed(det, 0.0, 3.0, creeping, filling, stop=True)
    assert settled_at is not None
    # Not before the pressure is in band for a full window and the lag's response is over (its
    # slope, extrapolated as creep, would overshoot), and not waiting for the 2 s creep: the
    # bend is still 2-3 % short, where a quiet spell took it as settled.
    assert 0.6 < settled_at < 1.3
    assert -1.96 < creeping(settled_at)[0] < -1.94
    # The final bend to within 1 % (0.5 % here: what is left of the lag's slope is extrapolated
    # as if it were creep).
    state = det.state()
    assert state.kappa_x == pytest.approx(-2.0, rel=0.01)
    assert state.remaining == pytest.approx(creeping(settled_at)[0] - state.kappa_x, abs=0.002)
    assert state.pressures[1] == pytest.approx(TARGET, abs=1e-6)


def test_the_extrapolation_is_unbiased_under_noise():
    # 3 IC of sensor noise is about 0.01 1/m of curvature (skin_sim). The extrapolation alone
    # would carry creep_time times the slope's standard error over the 0.3 s window (0.04 1/m),
    # but a step settles at the first window whose slope puts the bend within the tolerance of
    # where it goes, which bounds what is extrapolated: over 40 runs the settled bend is right on
    # average and each within 2.5 % of it.
    errors = []
    for seed in range(40):
        det = SettleDetector((0.0, TARGET, 0.0, 0.0), SettleCriteria(), started_at=0.0)
        assert feed(det, 0.0, 3.0, creeping, filling, rng=np.random.default_rng(seed),
                    noise=0.01, stop=True) is not None
        errors.append(det.state().kappa_x + 2.0)
    assert abs(np.mean(errors)) < 0.01
    assert np.std(errors) < 0.02
    assert max(abs(e) for e in errors) < 0.05


def test_the_state_before_the_command_does_not_pass_for_settled():
    # Right after a new command everything is still and flat: the old state must not count.
    det = SettleDetector((15.0 * PSI, 0.0, 0.0, 0.0), SettleCriteria(), started_at=1.0)
    feed(det, 0.0, 1.0, lambda t: (0.0, 0.0), lambda t: [0.0] * 4)
    assert not det.settled
    assert det.state() is None
    feed(det, 1.0, 2.0, lambda t: (0.0, 0.0), lambda t: [0.0] * 4)
    assert not det.settled
    assert 'actuator 1 measured 0.00 psi, not within 2.00 psi of 15.00 psi' in det.problem()


def test_a_bend_still_on_its_way_is_not_settled():
    # A steady 0.5 1/m/s: the first-order extrapolation puts it 2 s x 0.5 1/m/s further on.
    det = SettleDetector((0.0, 0.0, 20.0 * PSI, 0.0), SettleCriteria(), 0.0)
    feed(det, 0.0, 2.0, lambda t: (0.0, 1.0 + 0.5 * t), lambda t: [0.0, 0.0, 20.0 * PSI, 0.0])
    assert not det.settled
    convergence = det.convergence()
    assert convergence.slope == pytest.approx((0.0, 0.5), abs=1e-9)
    assert convergence.band == pytest.approx(0.0, abs=1e-9)
    # From the window's centre (t = 1.84 s) 2 s of the slope on: 1.92 + 1.0 1/m; the last sample
    # (1.995 1/m) is 0.925 1/m short of it.
    assert convergence.final == pytest.approx((0.0, 2.92), abs=0.003)
    assert convergence.remaining == pytest.approx(0.925, abs=0.003)
    problem = det.problem()
    assert problem.startswith('curvature still converging: 0.92')
    assert 'more than 0.088 1/m (creep_time 2 s, tolerance 3.0%)' in problem


def test_an_oscillating_bend_is_not_settled():
    # No net slope over the window, but the samples leave the band around its line.
    det = SettleDetector((0.0, 0.0, 20.0 * PSI, 0.0), SettleCriteria(), 0.0)
    feed(det, 0.0, 2.0, lambda t: (0.0, 2.0 + 0.2 * math.sin(2 * math.pi * 10.0 * t)),
         lambda t: [0.0, 0.0, 20.0 * PSI, 0.0])
    assert not det.settled
    assert 'curvature not steady: a sample 0.' in det.problem()
    assert "off the window's line (band 0.1 1/m)" in det.problem()


def test_a_bend_at_rest_settles_on_the_floor():
    # Nothing to be a fraction of: a remaining distance below the floor counts as arrived.
    det = SettleDetector((0.0,) * 4, SettleCriteria(), 0.0)
    feed(det, 0.0, 1.0, lambda t: (0.0, 0.004 * t), lambda t: [0.0] * 4)
    assert det.settled
    assert det.allowed_remaining(det.convergence()) == SettleCriteria().floor


def test_a_drifting_pressure_is_not_settled():
    crit = SettleCriteria(pressure_rate=1.0 * PSI, pressure_tolerance=3.0 * PSI)
    det = SettleDetector((0.0, 0.0, 20.0 * PSI, 0.0), crit, 0.0)
    feed(det, 0.0, 1.0, lambda t: (0.0, 2.0), lambda t: [0.0, 0.0, (19.0 + 2.0 * t) * PSI, 0.0])
    assert 'actuator 3 pressure still changing at 2.00 psi/s' in det.problem()


def test_without_curvature_nothing_settles():
    det = SettleDetector((0.0,) * 4, SettleCriteria(), 0.0)
    for t in np.arange(0.0, 1.0, 0.01):
        det.add_pressures(t, [0.0] * 4)
    assert det.problem() == 'no curvature received'


def test_a_line_fit_by_hand():
    fit = fit_line([0.0, 1.0, 2.0, 3.0], [1.0, 3.0, 5.0, 8.0])
    assert fit.slope == pytest.approx(2.3)
    assert fit.mean_time == 1.5 and fit.mean == 4.25
    assert fit.band == pytest.approx(0.4)
    assert fit.at(0.0) == pytest.approx(0.8)
    with pytest.raises(ValueError, match='equally long'):
        fit_line([0.0], [1.0, 2.0])


@pytest.mark.parametrize('case', ['creeping', 'oscillating', 'drifting', 'failed sensor'])
def test_settled_is_exactly_no_problem_on_every_sample(case):
    # settled judges the criteria cheapest first, problem() in the documented order: the same
    # verdict on every sample of every kind of stream.
    rng = np.random.default_rng(7)
    det = SettleDetector((0.0, TARGET, 0.0, 0.0), SettleCriteria(), started_at=0.0)
    verdicts = set()
    for t in np.arange(0.0, 2.5, 0.01):
        kx, ky = creeping(t)
        p = filling(t)
        if case == 'oscillating':
            kx += 0.2 * math.sin(2 * math.pi * 10.0 * t)
        elif case == 'drifting':
            p[1] += 3.0 * PSI * t
        elif case == 'failed sensor' and 1.0 < t < 1.2:
            p[3] = math.nan
        det.add_pressures(t, [v + rng.normal(0.0, 0.05 * PSI) for v in p])
        det.add_curvature(t, kx + rng.normal(0.0, 0.005), ky)
        problem = det.problem()
        assert det.settled == (problem == ''), (t, problem)
        verdicts.add(' '.join(problem.split()[:3]))
    # Each stream went through several criteria, and the last one it is judged on.
    assert {'measured pressures not', 'actuator 2 measured'} <= verdicts
    assert {'creeping': '', 'oscillating': 'curvature not steady:', 'drifting':
            'actuator 2 measured', 'failed sensor': 'actuator 4 measured'}[case] in verdicts


@pytest.mark.parametrize('clock', [0.0, 1.7e9])  # sim time, and a wall clock's seconds
def test_a_sliding_window_keeps_the_least_squares_lines(clock):
    # Samples come and go for 3 s; at every step the running sums give numpy's fit of what
    # is in the window, also on a wall clock, whose t^2 a plain sum would lose in rounding.
    rng = np.random.default_rng(3)
    lines = WindowLines(clock, (5.0, -1.0))
    for k in range(300):
        t = clock + 0.01 * k + rng.uniform(0.0, 0.004)
        lines.add(t, (5.0 + 2.0 * (t - clock) + rng.normal(0.0, 0.1), -1.0 + rng.normal(0.0, 0.1)))
        before = len(lines.samples)
        dropped = lines.trim(t - 0.3)
        assert dropped == before - len(lines.samples) and lines.count == len(lines.samples)
        assert lines.samples[0][0] >= t - 0.3
        if len(lines.samples) < 3:
            continue
        tau = np.array([s[0] - clock for s in lines.samples])
        for channel in (0, 1):
            values = np.array([s[1][channel] for s in lines.samples])
            slope, _ = np.polyfit(tau, values, 1)
            assert lines.slope(channel) == pytest.approx(slope, rel=1e-9, abs=1e-9)
            assert lines.mean(channel) == pytest.approx(values.mean(), rel=1e-12)
        assert lines.mean_offset() == pytest.approx(tau.mean(), rel=1e-12)
    assert lines.trim(math.inf) > 0 and lines.count == 0  # emptied: the sums restart from zero
    lines.add(clock + 1.0, (1.0, 2.0))
    assert (lines.mean(0), lines.mean(1), lines.slope(0)) == (1.0, 2.0, 0.0)
    with pytest.raises(ValueError, match=r'must have 2 values \(one per channel\), got 1'):
        lines.add(clock + 2.0, (1.0,))


def test_a_value_that_is_not_finite_spoils_its_channel_only_while_in_the_window():
    lines = WindowLines(0.0)  # offsets from the first sample
    lines.add(0.0, (1.0, 1.0))
    lines.add(0.1, (math.nan, 2.0))
    lines.add(0.2, (3.0, 3.0))
    lines.add(0.3, (5.0, 4.0))
    assert lines.offsets == (1.0, 1.0)
    assert math.isnan(lines.mean(0)) and math.isnan(lines.slope(0))
    assert lines.slope(1) == pytest.approx(10.0) and lines.mean(1) == pytest.approx(2.5)
    assert lines.trim(0.15) == 2  # the NaN left with the sample before it
    assert lines.mean(0) == pytest.approx(4.0) and lines.slope(0) == pytest.approx(20.0)


def test_settle_criteria_are_validated():
    with pytest.raises(ValueError, match=r'window must be > 0 s'):
        SettleCriteria(window=0.0)
    with pytest.raises(ValueError, match=r'creep_time must be > 0 s'):
        SettleCriteria(creep_time=-1.0)
    with pytest.raises(ValueError, match=r'tolerance must be > 0 \(of the final curvature\)'):
        SettleCriteria(tolerance=0.0)
    with pytest.raises(ValueError, match=r'floor must be > 0 1/m'):
        SettleCriteria(floor=0.0)
    with pytest.raises(ValueError, match=r'band must be > 0 1/m'):
        SettleCriteria(band=-0.1)
    with pytest.raises(ValueError, match=r'target must have 4 pressures in Pa'):
        SettleDetector((0.0,), SettleCriteria(), 0.0)


# --- samples ------------------------------------------------------------------------------------


@pytest.mark.parametrize('actuator, direction', [(1, (0, -1)), (2, (-1, 0)), (3, (0, 1)),
                                                 (4, (1, 0))])
def test_bend_direction_follows_2019_eq7(actuator, direction):
    # 2019 Eq 7: kappa_y > 0 is made by actuator 3, kappa_y < 0 by 1, kappa_x > 0 by 4, < 0 by 2.
    assert bend_direction(actuator) == pytest.approx(direction)


def test_step_sample_by_hand():
    surface = SKIN.actuators[0]
    step = Step(1, 1, 18.5 * PSI)
    settled = Settled(0.1, -2.0, (18.4 * PSI, 0.0, 0.0, 0.0))
    sample = step_sample(step, settled, R, L, surface)
    kappa = math.hypot(0.1, -2.0)
    # 2019 Eq 6a: l_a,1 = l_seg (1 + kappa_y r).
    l_a = L * (1.0 - 2.0 * R)
    force = surface.force(18.4 * PSI, l_a)
    assert sample.accepted and sample.note == ''
    assert sample.curvature == pytest.approx(kappa)
    assert sample.pressure == 18.4 * PSI  # the measured pressure, not the command
    assert sample.actuator_length == pytest.approx(l_a, abs=1e-15)
    assert sample.force == pytest.approx(force, rel=1e-12)
    assert sample.stiffness == pytest.approx(R * force / kappa, rel=1e-12)  # 2019 Eq 2


def test_small_curvature_is_excluded():
    sample = step_sample(
        Step(2, 2, 15.0 * PSI), Settled(-0.2, 0.0, (0.0, 15 * PSI, 0.0, 0.0)), R, L,
        SKIN.actuators[1],
    )
    assert not sample.accepted and math.isnan(sample.stiffness)
    assert f'below {MIN_CURVATURE:g} 1/m' in sample.note


def test_bend_the_wrong_way_is_excluded():
    # Actuator 3 makes kappa_y > 0; a settled kappa_y < 0 means a numbering mistake.
    sample = step_sample(
        Step(1, 3, 20.0 * PSI), Settled(0.0, -2.0, (0.0, 0.0, 20 * PSI, 0.0)), R, L,
        SKIN.actuators[2],
    )
    assert not sample.accepted
    assert 'does not point the way actuator 3 bends' in sample.note


def test_unsettled_step_is_reported_not_averaged():
    sample = unsettled_sample(Step(3, 1, 22 * PSI), None, 3.0, 'curvature still changing')
    assert not sample.accepted
    assert sample.note == 'did not settle within 3 s: curvature still changing'
    result = summarize([sample], defaults.MATERIALS['dragon_skin_10_slow'], R)
    assert not result.success and result.samples == ()
    assert 'no valid sample in 1 steps' in result.message


def _equilibrium(surface, pressure, stiffness):
    def balance(kappa):
        return R * surface.force(pressure, L * (1.0 - kappa * R)) - stiffness * kappa

    return optimize.brentq(balance, 1e-6, 20.0, xtol=1e-14)


@pytest.mark.parametrize('stiffness', [0.065, 0.105, 0.085])
def test_sequence_on_the_static_model_recovers_stiffness_and_modulus(stiffness):
    samples = []
    for step in plan_steps([], [], MAX_P):
        surface = SKIN.actuators[step.actuator - 1]
        kappa = _equilibrium(surface, step.pressure, stiffness)
        dx, dy = bend_direction(step.actuator)
        settled = Settled(kappa * dx, kappa * dy, step.command)
        samples.append(step_sample(step, settled, R, L, surface))
    assert all(s.accepted for s in samples)
    material = defaults.MATERIALS['smooth_sil_935']
    result = summarize(samples, material, R)
    assert result.success
    assert len(result.samples) == 12
    assert result.statistics.mean == pytest.approx(stiffness, rel=1e-9)
    # 2018 Eq 4: E = K_b / I for the solid section at the learned radius.
    assert result.elastic_modulus == pytest.approx(stiffness / second_moment_solid(R), rel=1e-9)
    assert '12 of 12 steps' in result.message


def test_summary_statistics_and_exclusions():
    step = Step(1, 1, 1.0)
    good = [
        step_sample(step, Settled(0.0, -k, (p, 0.0, 0.0, 0.0)), R, L, SKIN.actuators[0])
        for k, p in ((2.0, 120e3), (2.1, 125e3), (1.9, 118e3))
    ]
    bad = unsettled_sample(step, None, 3.0, 'x')
    result = summarize([*good, bad], None, R)
    values = [g.stiffness for g in good]
    assert result.statistics.mean == pytest.approx(np.mean(values))
    assert result.statistics.std == pytest.approx(np.std(values, ddof=1))
    assert result.statistics.count == 3
    assert result.elastic_modulus == 0.0  # no material: I unknown
    assert '(1 excluded)' in result.message
    # A tube wider than the segment has no section: I unknown, E = 0.
    foam = defaults.MATERIALS['polyethylene_foam']
    assert summarize(good, foam, 0.005).elastic_modulus == 0.0


def test_same_segment_tolerances():
    assert same_segment(0.0175, 0.100, 0.0178, 0.1015)
    assert not same_segment(0.0175, 0.100, 0.0200, 0.100)
    assert not same_segment(0.0175, 0.100, 0.0175, 0.120)

