"""The whole replay of a session: every segment's estimator, controllers and learner."""

from __future__ import annotations

from collections.abc import Callable
import time

from skin_bag.recording import Session, SessionError, STREAMS
from skin_bag.replay.controller_replay import replay_controller
from skin_bag.replay.estimator_replay import replay_estimator
from skin_bag.replay.learner_replay import replay_learner
from skin_bag.replay.results import ReplayResult
from skin_model.scheduling import NS_PER_S

#: The segment streams a replay reads: all but the ground truth and the applied pressures, which
#: only the report uses.
REPLAY_STREAMS = tuple(s for s in STREAMS if s not in ('truth', 'applied'))


def replay(session: Session, progress: Callable[[str], None] | None = None) -> ReplayResult:
    """Replay every segment's estimator, controllers and learner of ``session``."""
    started = time.process_time()
    estimators, controllers, learners = [], [], []
    notes = []
    if not session.sim_time:
        notes.append('no /clock in the bag: samples are timed by their receive time, so the '
                     "replay approximates the nodes' clocks")
    for segment in session.segments.values():
        if not segment.raw:
            continue
        if progress is not None:
            progress(segment.name)
        estimator = replay_estimator(session, segment)
        estimators.append(estimator)
        if not estimator.aligned and estimator.recorded_geometry is not None:
            notes.append(f'{segment.name}: the raw samples the recorded estimator began with are '
                         'not in the bag; its recorded geometry was set where it published it')
        for node, outputs in sorted(segment.controllers.items()):
            try:
                controllers.append(replay_controller(session, segment, node, outputs,
                                                     estimator.output))
            except SessionError as error:
                notes.append(str(error))
        geometry = estimator.geometry or estimator.recorded_geometry
        learners += replay_learner(session, segment, estimator.output, geometry)
    elapsed = time.process_time() - started
    # The session's sampled span (the first raw sample to the last), not the bag's duration: a
    # recorder started before the driver adds seconds in which there is nothing to replay.
    raws = [segment.raw for segment in session.segments.values() if segment.raw]
    duration = ((max(r[-1].publish_time for r in raws) - min(r[0].publish_time for r in raws))
                / NS_PER_S if raws else 0.0)
    return ReplayResult(str(session.bag.path), duration, elapsed, estimators, controllers,
                        learners, notes)
