import math

import pytest

from skin_model import control, defaults
from skin_model.control import (
    feedforward_forces,
    feedforward_pressures,
    IncrementalPD,
)
from skin_model.pressures import clamp_pressures

PSI = 6894.757
R, L = 0.0175, 0.100
MAX = 25.0 * PSI


def surfaces():
    return defaults.paper_skin().actuators


def hand_feedforward(kx, ky, stiffness, radius, length, surfs):
    # 2019 Eqs 5-7 written out: F = |kappa| K_b / r on the concave-side actuator (3 for
    # kappa_y > 0, 1 for kappa_y < 0, 4 for kappa_x > 0, 2 for kappa_x < 0), at the length Eq 6
    # gives it, then p = (F - b0 - b2 l - b4 l^2) / (b1 + b3 l).
    la = (
        length * (1.0 + ky * radius),
        length * (1.0 + kx * radius),
        length * (1.0 - ky * radius),
        length * (1.0 - kx * radius),
    )
    forces = [0.0, 0.0, 0.0, 0.0]
    if ky > 0:
        forces[2] = ky * stiffness / radius
    if ky < 0:
        forces[0] = -ky * stiffness / radius
    if kx > 0:
        forces[3] = kx * stiffness / radius
    if kx < 0:
        forces[1] = -kx * stiffness / radius
    out = []
    for f, length_i, s in zip(forces, la, surfs, strict=True):
        if f == 0.0:
            out.append(0.0)
            continue
        out.append((f - s.b0 - s.b2 * length_i - s.b4 * length_i**2) / (s.b1 + s.b3 * length_i))
    return tuple(out)


STIFFNESSES = {'generalized': 60.0, 'dragon_skin_10_slow': 65.0, 'smooth_sil_935': 105.0}
DESIRED = [(1.0, 0.0), (0.0, 1.5), (-2.0, 0.0), (0.0, -0.5), (1.5, -1.0), (-0.5, 2.0), (2, 2)]


def test_paper_stiffness_defaults():
    # 2019 §V-B: generalized 60 kN mm^2; learned 65 +/- 4 and 105 +/- 7 kN mm^2.
    assert defaults.GENERALIZED_STIFFNESS == pytest.approx(0.060, rel=1e-12)
    assert defaults.LEARNED_STIFFNESS['dragon_skin_10_slow'] == pytest.approx((0.065, 0.004))
    assert defaults.LEARNED_STIFFNESS['smooth_sil_935'] == pytest.approx((0.105, 0.007))
    assert defaults.default_segment().bending_stiffness == pytest.approx(0.060)


@pytest.mark.parametrize('name', sorted(STIFFNESSES))
@pytest.mark.parametrize('kx, ky', DESIRED)
def test_feedforward_matches_eqs_5_to_7_by_hand(name, kx, ky):
    stiffness = STIFFNESSES[name] * 1e-3
    p = feedforward_pressures(kx, ky, stiffness, R, L, surfaces())
    assert p == pytest.approx(hand_feedforward(kx, ky, stiffness, R, L, surfaces()), rel=1e-12)
    # Only one actuator per bent axis pulls; its antagonist and unbent axes are vented.
    assert (p[0] > 0, p[2] > 0) == (ky < 0, ky > 0)
    assert (p[1] > 0, p[3] > 0) == (kx < 0, kx > 0)
    assert all(value >= 0.0 for value in p)
    # And the forward model at those pressures holds the bend: r F / K_b = |kappa| (Eqs 2, 3).
    lengths = control.line_lengths(kx, ky, L, R)
    for index, kappa in ((0, -ky), (1, -kx), (2, ky), (3, kx)):
        if kappa > 0:
            force = surfaces()[index].force(p[index], lengths[index])
            assert R * force / stiffness == pytest.approx(kappa, rel=1e-9)


@pytest.mark.parametrize('kx, ky', DESIRED)
def test_stiffer_segment_needs_more_pressure(kx, ky):
    p60, p65, p105 = (
        feedforward_pressures(kx, ky, k * 1e-3, R, L, surfaces()) for k in (60.0, 65.0, 105.0)
    )
    for a, b, c in zip(p60, p65, p105, strict=True):
        if a > 0.0:
            assert a < b < c
        else:
            assert a == b == c == 0.0


@pytest.mark.parametrize(
    'name, limit', [('generalized', 2.0), ('dragon_skin_10_slow', 2.0), ('smooth_sil_935', 1.5)]
)
def test_feedforward_pressures_are_plausible_in_psi(name, limit):
    # A few 1/m land in the regulators' 0-25 psi range; the stiffer Smooth-Sil segment reaches
    # 25 psi sooner (2019 §V-C keeps the references within the observed limits).
    stiffness = STIFFNESSES[name] * 1e-3
    steps = [limit * k / 4.0 for k in range(-4, 5)]
    for kx in steps:
        for ky in steps:
            p = feedforward_pressures(kx, ky, stiffness, R, L, surfaces())
            assert all(0.0 <= value / PSI <= 25.0 for value in p), (kx, ky, p)
    # Just past the limit the stiffer segment needs more than the regulators give.
    if name == 'smooth_sil_935':
        assert max(feedforward_pressures(2.0, 2.0, stiffness, R, L, surfaces())) > MAX


def test_feedforward_at_a_few_per_metre_in_psi():
    # kappa_x = 2 1/m on the generalized model: F = 2 * 0.06 / 0.0175 = 6.86 N on actuator 4 at
    # l = 100 mm (1 - 2 * 0.0175) = 96.5 mm.
    p = feedforward_pressures(2.0, 0.0, 0.060, R, L, surfaces())
    s = surfaces()[3]
    force, la = 2.0 * 0.060 / R, L * (1.0 - 2.0 * R)
    assert force == pytest.approx(6.857, abs=1e-3)
    expected = (force - s.b0 - s.b2 * la - s.b4 * la**2) / (s.b1 + s.b3 * la)
    assert p == pytest.approx((0.0, 0.0, 0.0, expected), rel=1e-12)
    assert 10.0 < p[3] / PSI < 25.0


def test_feedforward_forces_is_eq7():
    f = feedforward_forces(1.0, -2.0, 0.065, R)
    assert f == pytest.approx((2.0 * 0.065 / R, 0.0, 0.0, 1.0 * 0.065 / R), rel=1e-12)
    assert feedforward_forces(0.0, 0.0, 0.065, R) == (0.0, 0.0, 0.0, 0.0)
    assert feedforward_pressures(0.0, 0.0, 0.065, R, L, surfaces()) == (0.0, 0.0, 0.0, 0.0)


def test_feedforward_reports_the_actuator_outside_its_fit():
    # kappa_y = -12 1/m shortens actuator 1 to 79 mm, past the 80 mm the fit covers.
    with pytest.raises(ValueError, match=r'actuator 1: length .* outside'):
        feedforward_pressures(0.0, -12.0, 0.06, R, L, surfaces())
    with pytest.raises(ValueError, match='surfaces must hold 4'):
        feedforward_pressures(1.0, 0.0, 0.06, R, L, surfaces()[:3])


@pytest.mark.parametrize(
    'args, name',
    [
        ((math.nan, 0.0, 0.06, R, L), 'kappa_x'),
        ((0.0, math.inf, 0.06, R, L), 'kappa_y'),
        ((1.0, 0.0, 0.0, R, L), 'bending_stiffness'),
        ((1.0, 0.0, 0.06, -R, L), 'radius'),
        ((1.0, 0.0, 0.06, R, 0.0), 'length'),
    ],
)
def test_feedforward_rejects_bad_arguments(args, name):
    with pytest.raises(ValueError, match=name):
        feedforward_pressures(*args, surfaces())


def test_clamp_pressures():
    assert clamp_pressures([-1.0, 5.0, 2.0 * MAX, math.nan], MAX) == (0.0, 5.0, MAX, 0.0)
    with pytest.raises(ValueError, match='4 values'):
        clamp_pressures([1.0, 2.0], MAX)


def test_default_gains_are_the_papers():
    # 2019 §V-B: kp = 0.75 psi per 1/m, kd = 0.005 psi s per 1/m, 10 Hz.
    pd = IncrementalPD()
    assert pd.kp == pytest.approx(0.75 * PSI)
    assert pd.kd == pytest.approx(0.005 * PSI)
    assert pd.max_pressure == pytest.approx(MAX)
    assert control.DEFAULT_RATE == 10.0


def test_pd_increments_follow_eq8_with_the_error_derivative():
    kp, kd, dt = 1000.0, 50.0, 0.1
    pd = IncrementalPD(kp=kp, kd=kd, max_pressure=MAX)
    # kappa_y,d > 0: actuator 3 integrates, actuator 1 vented (Eq 8a). First step: no derivative.
    p = pd.step((0.0, 2.0), (0.0, 0.0), dt)
    assert p == pytest.approx((0.0, 0.0, kp * 2.0, 0.0))
    # Second step: e = 1.5, de/dt = (1.5 - 2.0) / 0.1.
    p = pd.step((0.0, 2.0), (0.0, 0.5), dt)
    expected_3 = kp * 2.0 + kp * 1.5 + kd * (1.5 - 2.0) / dt
    assert p == pytest.approx((0.0, 0.0, expected_3, 0.0))
    # A constant error adds kp e each period; Eq 8 as printed would add kd e / dt as well.
    p = pd.step((0.0, 2.0), (0.0, 0.5), dt)
    assert p[2] == pytest.approx(expected_3 + kp * 1.5)
    assert p[2] != pytest.approx(expected_3 + kp * 1.5 + kd * 1.5 / dt)
    assert pd.accumulated == pytest.approx(p)


def test_pd_x_axis_uses_actuators_4_and_2():
    kp = 1000.0
    pd = IncrementalPD(kp=kp, kd=0.0, max_pressure=MAX)
    assert pd.step((1.0, 0.0), (0.0, 0.0), 0.1) == pytest.approx((0.0, 0.0, 0.0, kp))  # Eq 8b
    pd.reset()
    assert pd.step((-1.0, 0.0), (0.0, 0.0), 0.1) == pytest.approx((0.0, kp, 0.0, 0.0))  # Eq 8d
    pd.reset()
    assert pd.step((0.0, -1.0), (0.0, 0.0), 0.1) == pytest.approx((kp, 0.0, 0.0, 0.0))  # Eq 8c


def test_pd_sign_switch_vents_the_antagonist():
    kp, kd, dt = 1000.0, 20.0, 0.1
    pd = IncrementalPD(kp=kp, kd=kd, max_pressure=MAX)
    for _ in range(5):
        p = pd.step((0.0, 2.0), (0.0, 1.0), dt)
    assert p[2] == pytest.approx(5 * kp * 1.0)
    # The reference flips: actuator 3 is vented at once, actuator 1 takes over (Eq 8c).
    p = pd.step((0.0, -1.0), (0.0, 1.2), dt)
    error = -1.0 - 1.2
    increment = kp * error + kd * (error - 1.0) / dt
    assert p == pytest.approx((-increment, 0.0, 0.0, 0.0))
    # Zero reference vents both sides of that axis.
    p = pd.step((0.0, 0.0), (0.0, 0.4), dt)
    assert p == (0.0, 0.0, 0.0, 0.0)


def test_pd_saturates_without_windup():
    kp, dt, top = 2000.0, 0.1, 10.0 * PSI
    pd = IncrementalPD(kp=kp, kd=0.0, max_pressure=top)
    for _ in range(200):  # a large, lasting error would wind an unbounded integrator far up
        p = pd.step((3.0, 0.0), (0.0, 0.0), dt)
    assert p[3] == top
    # One period of overshoot brings the pressure down from the bound at once.
    p = pd.step((3.0, 0.0), (3.5, 0.0), dt)
    assert p[3] == pytest.approx(top - kp * 0.5)
    # At the lower bound likewise: a long negative error, then a positive one.
    for _ in range(200):
        p = pd.step((3.0, 0.0), (5.0, 0.0), dt)
    assert p[3] == 0.0
    p = pd.step((3.0, 0.0), (2.5, 0.0), dt)
    assert p[3] == pytest.approx(kp * 0.5)


def test_pd_adds_to_feedforward_base_pressures():
    kp, dt = 1000.0, 0.1
    pd = IncrementalPD(kp=kp, kd=0.0, max_pressure=MAX)
    base = feedforward_pressures(0.0, 1.5, 0.065, R, L, surfaces())
    assert base[2] > 0.0
    p = pd.step((0.0, 1.5), (0.0, 1.0), dt, base=base)
    assert p == pytest.approx((0.0, 0.0, base[2] + kp * 0.5, 0.0))
    # Feedback may take the feedforward down to vented but not below.
    for _ in range(500):
        p = pd.step((0.0, 1.5), (0.0, 3.0), dt, base=base)
    assert p == (0.0, 0.0, 0.0, 0.0)
    # The base of a vented antagonist is ignored (Eq 8a: p1 = 0).
    pd.reset()
    p = pd.step((0.0, 1.5), (0.0, 1.5), dt, base=(5e3, 0.0, base[2], 0.0))
    assert p == pytest.approx((0.0, 0.0, base[2], 0.0))
    # A base above the bound is bounded.
    p = pd.step((0.0, 1.5), (0.0, 1.5), dt, base=(0.0, 0.0, 2.0 * MAX, 0.0))
    assert p == (0.0, 0.0, MAX, 0.0)


def test_pd_reset_forgets_the_state():
    pd = IncrementalPD(kp=1000.0, kd=50.0)
    pd.step((1.0, 1.0), (0.0, 0.0), 0.1)
    pd.step((1.0, 1.0), (0.5, 0.5), 0.1)
    pd.reset()
    assert pd.accumulated == (0.0, 0.0, 0.0, 0.0)
    # No derivative kick from the error before the reset.
    assert pd.step((1.0, 0.0), (0.0, 0.0), 0.1) == pytest.approx((0.0, 0.0, 0.0, 1000.0))


@pytest.mark.parametrize(
    'kwargs, name',
    [
        ({'desired': (math.nan, 0.0)}, 'desired'),
        ({'measured': (0.0, math.inf)}, 'measured'),
        ({'dt': 0.0}, 'dt'),
        ({'dt': math.nan}, 'dt'),
        ({'base': (0.0, 0.0, 0.0)}, 'base'),
        ({'base': (0.0, math.nan, 0.0, 0.0)}, 'base'),
        ({'desired': (1.0,)}, 'desired'),
        ({'measured': (1.0, 2.0, 3.0)}, 'measured'),
    ],
)
def test_pd_rejects_bad_arguments(kwargs, name):
    pd = IncrementalPD()
    args = {'desired': (1.0, 0.0), 'measured': (0.0, 0.0), 'dt': 0.1} | kwargs
    with pytest.raises(ValueError, match=name):
        pd.step(**args)
    # A refused step leaves the controller untouched.
    assert pd.accumulated == (0.0, 0.0, 0.0, 0.0)


def test_pd_rejects_bad_gains():
    with pytest.raises(ValueError, match='kp'):
        IncrementalPD(kp=-1.0)
    with pytest.raises(ValueError, match='kd'):
        IncrementalPD(kd=math.nan)
    with pytest.raises(ValueError, match='max_pressure'):
        IncrementalPD(max_pressure=0.0)
