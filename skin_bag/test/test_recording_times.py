"""Session.times_of: the sample times time_of gives, in one pass over /clock."""

from __future__ import annotations

from pathlib import Path
import random

from skin_bag.recording import Sample, Session

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'dragon'


def test_times_of_is_time_of_of_each_sample_in_any_order():
    session = Session.load(BAG)
    segment = next(iter(session.segments.values()))
    before = Sample(session.clock[0][0] - 1, 0, ())  # published before the first /clock
    shuffled = list(segment.pressure[:300])
    random.Random(4).shuffle(shuffled)
    for samples in ([before, *segment.raw], segment.pressure, shuffled, []):
        assert session.times_of(samples) == [session.time_of(s.publish_time, s.log_time)
                                             for s in samples]
    assert session.times_of([before])[0] is None


def test_a_lag_gives_the_clock_that_many_ticks_before():
    session = Session.load(BAG)
    ticks = [time for _, time in session.clock]
    samples = [Sample(published, 0, ()) for published, _ in session.clock[:50]]  # at a tick
    assert session.times_of(samples) == ticks[:50]
    assert session.times_of(samples, lag=1) == [None, *ticks[:49]]
    assert session.times_of(samples, lag=2) == [None, None, *ticks[:48]]
