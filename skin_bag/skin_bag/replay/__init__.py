"""
``replay``: the estimator, learner and controller code over a bag's streams, offline.

It runs the skin_model objects the nodes run, fed what the nodes were fed and configured as the
bag's /parameter_events say the nodes were, as fast as the CPU allows, and compares what they
give with what the nodes published in the session:

- estimator (per segment): ``SegmentEstimator`` and ``RestMeasurements`` on sensors/raw and
  pressure/measured, each sample at its sample time (skin_bag.recording), from the raw sample the
  recorded estimator began with (found by its first sensors/length, which a restarted filter
  gives from one sample alone); the curvature is compared with the recorded curvature, sample by
  sample (by stamp);
- controller (per controller node whose outputs are in the bag, while it was enabled): a
  ``CurvatureController`` on the replayed curvature, the recorded curvature/reference and model,
  periods scheduled by ``PeriodSchedule`` on each curvature sample at the controller's clock (a
  sample after a reference step runs one, unless the node ran none there: then it had not taken
  the step yet); its feedforward and feedback are compared with the recorded ones, period by
  period (the error output's stamp names the sample). The controller's clock is an input the
  bag does not hold outright: where the node ran a period on a sample, its clock and the moment
  it ran are its outputs' stamp and publish time (the reference and model it had are the last
  published before that moment); on the other samples, the /clock before the last one
  published before the sample (the node may not have taken the last yet);
- learner (per segment, for each time the learner held the actuators, actuation/owner): a
  ``LearningSequence`` with the learner's settings and the default goal, started at its first
  command, on the replayed curvature (timed by its stamps, as the learner times it) and the
  recorded pressures (timed by the /clock before them), in publish order, ticked at its check
  rate; its steps and learned K_b are compared with the recorded commands and model.

A learn_geometry request during the session (a service call, not in the bag) is not replayed;
the start-up geometry is. When the bag lacks the raw samples the recorded estimator began with
(a recorder started after it), its recorded geometry is set where it published it instead, and
the replay says so: the filters forget their start within a few samples, the window cannot be
measured again.
"""

from __future__ import annotations

from skin_bag.replay.controller_replay import REFERENCE_LOOKBACK, replay_controller
from skin_bag.replay.estimator_replay import ALIGNMENT_SAMPLES, replay_estimator
from skin_bag.replay.learner_replay import replay_learner
from skin_bag.replay.results import (
    COMMAND_TOLERANCE,
    Comparison,
    ControllerReplay,
    CURVATURE_TOLERANCE,
    EstimatorReplay,
    LearnerReplay,
    ReplayResult,
    STEP_TIME_TOLERANCE,
    STIFFNESS_TOLERANCE,
)
from skin_bag.replay.run import replay, REPLAY_STREAMS

__all__ = [
    'ALIGNMENT_SAMPLES',
    'COMMAND_TOLERANCE',
    'Comparison',
    'ControllerReplay',
    'CURVATURE_TOLERANCE',
    'EstimatorReplay',
    'LearnerReplay',
    'REFERENCE_LOOKBACK',
    'replay',
    'REPLAY_STREAMS',
    'replay_controller',
    'replay_estimator',
    'replay_learner',
    'ReplayResult',
    'STEP_TIME_TOLERANCE',
    'STIFFNESS_TOLERANCE',
]
