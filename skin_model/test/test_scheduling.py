"""PeriodSchedule: the controller's period schedule, on samples and on the periodic check."""

import pytest

from skin_model.scheduling import PeriodSchedule

MS = 1_000_000  # ns


def run_samples(schedule, times_ms):
    return [(t, schedule.on_sample(t * MS)) for t in times_ms]


def test_a_period_runs_on_the_sample_that_makes_it_due():
    schedule = PeriodSchedule(10.0)
    ran = [(t, dt) for t, dt in run_samples(schedule, range(0, 400, 10)) if dt is not None]
    # Half a period early is on time: every 100 ms from the first sample, at 10 Hz.
    assert [t for t, _ in ran] == [0, 50, 150, 250, 350]
    assert ran[0][1] == pytest.approx(0.1)  # the first period's dt is one period
    assert [dt for _, dt in ran[1:]] == pytest.approx([0.05, 0.1, 0.1, 0.1])


def test_jittered_samples_keep_the_rate():
    schedule = PeriodSchedule(10.0)
    times = [0, 96, 203, 297, 405, 499, 601]
    ran = [t for t, dt in run_samples(schedule, times) if dt is not None]
    assert ran == times


def test_a_late_period_restarts_the_schedule_instead_of_catching_up():
    schedule = PeriodSchedule(10.0)
    assert schedule.on_sample(0) is not None
    assert schedule.on_sample(350 * MS) == pytest.approx(0.35)  # far late: runs, restarts
    assert schedule.on_sample(360 * MS) is None  # due again at 450 ms, not at once
    assert schedule.on_sample(400 * MS - 1) is None
    assert schedule.on_sample(400 * MS) is not None  # half a period early counts


def test_the_check_runs_a_period_only_when_samples_are_half_a_period_late():
    schedule = PeriodSchedule(10.0)
    assert schedule.on_check(0) is not None
    assert schedule.on_check(140 * MS) is None
    assert schedule.on_check(150 * MS) == pytest.approx(0.15)


def test_a_clock_that_does_not_move_runs_nothing_and_reset_starts_afresh():
    schedule = PeriodSchedule(10.0)
    assert schedule.on_sample(5 * MS) is not None
    schedule._next_due = None  # due, but the clock stands still (a paused bag)
    assert schedule.run(5 * MS) is None
    schedule.reset()
    assert schedule.on_sample(5 * MS) == pytest.approx(0.1)


def test_the_rate_is_checked_with_its_unit():
    with pytest.raises(ValueError, match='rate.*Hz'):
        PeriodSchedule(0.0)


def test_a_step_of_a_held_reference_runs_a_period_on_the_next_sample_and_keeps_the_grid():
    schedule = PeriodSchedule(10.0)
    ran = []
    for t in range(0, 400, 10):
        reference = (0.0, 0.0) if t < 170 else (1.0, 0.0)  # steps between two periods
        if schedule.on_sample(t * MS, reference) is not None:
            ran.append(t)
    # 0, 50, 150 on the grid; 170 for the step; then the grid again, not restarted from 170.
    assert ran == [0, 50, 150, 170, 250, 350]


def test_a_reference_that_moves_every_period_is_taken_on_the_grid():
    schedule = PeriodSchedule(10.0)
    ran = []
    for t in range(0, 600, 10):
        ramp = (t * 1e-3, 0.0)  # a new value on every sample: never held, never a step
        if schedule.on_sample(t * MS, ramp) is not None:
            ran.append(t)
    assert ran == [0, 50, 150, 250, 350, 450, 550]


def test_a_step_is_judged_against_the_reference_the_last_two_periods_used():
    schedule = PeriodSchedule(10.0)
    assert not schedule.steps((1.0, 0.0))  # nothing ran yet
    schedule.on_sample(0, (0.0, 0.0))
    assert not schedule.steps((1.0, 0.0))  # one period is no hold
    schedule.on_sample(50 * MS, (0.0, 0.0))
    assert schedule.steps((1.0, 0.0)) and not schedule.steps((0.0, 0.0))
    assert not schedule.steps(None)
    assert schedule.on_sample(60 * MS, (1.0, 0.0)) == pytest.approx(0.01)
    assert not schedule.steps((0.0, 0.0))  # stepping back at once is no step of a held value
    schedule.reset()
    assert not schedule.steps((5.0, 0.0))
