"""replay_estimator skips the raw samples the live estimator never took, and only those."""

from __future__ import annotations

from pathlib import Path

from skin_bag.recording import Session
from skin_bag.replay import replay_estimator

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'dragon'


def test_raw_samples_without_a_recorded_curvature_are_skipped_and_counted():
    session = Session.load(BAG)
    segment = next(s for s in session.segments.values() if s.raw)
    whole = replay_estimator(session, segment)
    assert whole.skipped == 0 and whole.curvature.recorded_only == 0
    # As if the live estimator's queue had overflowed: five samples mid-session, never taken.
    curvature = segment.curvature
    dropped = {curvature[k].stamp for k in (400, 401, 900, 1500, 1501)}
    segment.curvature = [c for c in curvature if c.stamp not in dropped]
    replayed = replay_estimator(session, segment)
    assert replayed.skipped == len(dropped)
    assert replayed.samples == whole.samples - len(dropped)
    assert replayed.curvature.matched == len(segment.curvature)
    assert replayed.curvature.recorded_only == 0 and replayed.curvature.replayed_only == 0
    # Up to the first of them the replay is the same sample for sample.
    first = min(dropped)
    before = [kappa for sample, kappa in whole.output if sample.stamp < first]
    assert [kappa for sample, kappa in replayed.output if sample.stamp < first] == before
