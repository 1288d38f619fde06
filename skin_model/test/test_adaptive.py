import math

import numpy as np
import pytest

from skin_model import defaults
from skin_model.adaptive import AdaptiveSettings, AdaptiveStiffness
from skin_model.kinematics import line_lengths
from skin_model.units import PSI

R, L = 0.0175, 0.100
SURFACES = defaults.paper_skin().actuators
MAX = defaults.MAX_PRESSURE


def equilibrium(pressure, stiffness, actuator=4):
    """The bend one pressurised actuator holds: K kappa = r F(p, l_a(kappa)) (2019 Eq 2)."""
    low, high = 0.0, 5.0
    for _ in range(60):
        kappa = 0.5 * (low + high)
        kx, ky = {4: (kappa, 0.0), 2: (-kappa, 0.0), 3: (0.0, kappa), 1: (0.0, -kappa)}[actuator]
        length = line_lengths(kx, ky, L, R)[actuator - 1]
        if R * SURFACES[actuator - 1].force(pressure, length) > stiffness * kappa:
            low = kappa
        else:
            high = kappa
    return kx, ky


def settle(estimator, t, kappa, pressures, seconds=0.6, noise=0.0, rng=None):
    """Feed a settled state at 100 Hz; return the updates it gave and the time after it."""
    updates = []
    for _ in range(round(seconds * 100)):
        t += 0.01
        k = kappa if rng is None else (kappa[0] + noise * rng.standard_normal(),
                                       kappa[1] + noise * rng.standard_normal())
        update = estimator.add(t, k, pressures)
        if update is not None:
            updates.append(update)
    return updates, t


def command(actuator, pressure):
    values = [0.0] * 4
    values[actuator - 1] = pressure
    return values


def test_a_settled_state_gives_the_stiffness_of_2019_eq_2():
    estimator = AdaptiveStiffness(0.105, R, L, SURFACES, MAX)
    kappa = equilibrium(18.0 * PSI, 0.105)
    updates, _ = settle(estimator, 0.0, kappa, command(4, 18.0 * PSI))
    assert updates and updates[0].accepted
    assert updates[0].sample == pytest.approx(0.105, rel=1e-6)
    assert estimator.stiffness == pytest.approx(0.105, rel=1e-6)


def test_from_the_generalized_60_it_converges_on_smooth_sil_in_bounded_steps():
    rng = np.random.default_rng(3)
    estimator = AdaptiveStiffness(defaults.GENERALIZED_STIFFNESS, R, L, SURFACES, MAX)
    t, history = 0.0, [estimator.stiffness]
    for step in range(40):
        actuator = (4, 2, 3, 1)[step % 4]
        pressure = (12.0 + 2.0 * (step % 5)) * PSI
        kappa = equilibrium(pressure, 0.105, actuator)
        estimator.reset_window()  # a new reference: a new state
        updates, t = settle(estimator, t, kappa, command(actuator, pressure), 1.2, 0.01, rng)
        history += [u.stiffness for u in updates if u.accepted]
    assert estimator.stiffness == pytest.approx(0.105, rel=0.03)
    steps = np.abs(np.diff(history)) / np.array(history[:-1])
    assert np.all(steps <= 0.05 + 1e-12)  # no update moved it more than max_step
    assert np.argmax(np.array(history) > 0.9 * 0.105) < 20  # within 10 % after 20 samples


@pytest.mark.parametrize(('kappa', 'pressures', 'note'), [
    ((math.nan, 0.0), command(4, 15.0 * PSI), None),
    ((1.0, 0.0), [math.nan, 0.0, 0.0, 15.0 * PSI], None),
    ((0.0, 0.0), command(4, 15.0 * PSI), 'below 0.3 1/m'),
    ((0.1, 0.05), command(4, 3.0 * PSI), 'below 0.3 1/m'),
    ((2.0, 0.0), command(4, MAX), 'saturated'),
    ((40.0, 0.0), command(4, 15.0 * PSI), 'outside its fitted force surface'),
    ((0.5, 0.0), command(4, 20.0 * PSI), 'more than a factor 2'),  # far too soft for 20 psi
])
def test_nan_zero_saturated_and_outlying_samples_leave_the_model_unchanged(kappa, pressures,
                                                                          note):
    estimator = AdaptiveStiffness(0.065, R, L, SURFACES, MAX)
    updates, _ = settle(estimator, 0.0, kappa, pressures)
    assert estimator.stiffness == 0.065 and estimator.samples == 0
    if note is None:
        assert updates == []  # not even a state: nothing finite to settle on
    else:
        assert updates and not updates[0].accepted and note in updates[0].note


def test_a_state_that_does_not_settle_gives_no_sample():
    estimator = AdaptiveStiffness(0.065, R, L, SURFACES, MAX)
    t = 0.0
    for index in range(200):  # the bend keeps moving by 0.2 1/m
        t += 0.01
        assert estimator.add(t, (1.0 + 0.1 * math.sin(index / 5.0), 0.0),
                             command(4, 15.0 * PSI)) is None


def test_forgetting_follows_a_change_in_stiffness():
    estimator = AdaptiveStiffness(0.065, R, L, SURFACES, MAX,
                                  AdaptiveSettings(forgetting=0.9, max_step=0.2))
    t = 0.0
    for stiffness in (0.065,) * 10 + (0.080,) * 30:  # the segment stiffens (a load added)
        kappa = equilibrium(18.0 * PSI, stiffness)
        estimator.reset_window()
        _, t = settle(estimator, t, kappa, command(4, 18.0 * PSI))
    assert estimator.stiffness == pytest.approx(0.080, rel=0.01)


def test_settings_refuse_nonsense():
    with pytest.raises(ValueError, match=r'forgetting must lie in \(0, 1\]'):
        AdaptiveSettings(forgetting=0.0)
    with pytest.raises(ValueError, match='outlier must be a factor > 1'):
        AdaptiveSettings(outlier=1.0)
    with pytest.raises(ValueError, match='initial must be > 0 N m\\^2'):
        AdaptiveStiffness(0.0, R, L, SURFACES, MAX)
