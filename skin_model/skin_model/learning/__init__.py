"""
The stiffness learning sequence: plan, settle detection, per-step K_b and the result (2019 §V-B).

2019 §V-B: each actuator in turn is pressurised to 15.0, 18.5 and 22.0 psi; at each condition the
settled curvature (the bend the held state converges to, SettleCriteria) gives one K_b = r F /
kappa (2019 Eq 2), F from the actuator's force surface (2019 Eq 3) at the length 2019 Eq 6 gives
it at the measured curvature; the 12 samples are averaged. E = K_b / I (2018 Eq 4) when the
section's second moment is known.

``LearningSequence`` is the whole sequence as a state machine (streams and ticks in, the command
to hold and events out), so the learner node and an offline replay of a bag run the same code.
Everything here is pure: time is the caller's stamp in s.
"""

from __future__ import annotations

from skin_model.learning.fit import (
    Convergence,
    creep_convergence,
    fit_line,
    LineFit,
    WindowLines,
)
from skin_model.learning.plan import (
    ACTUATORS,
    DEFAULT_SETTLE_TIMEOUT,
    GoalError,
    MAX_SETTLE_TIMEOUT,
    plan_steps,
    settle_timeout,
    Step,
)
from skin_model.learning.samples import (
    bend_direction,
    LearningResult,
    MIN_ALIGNMENT,
    same_segment,
    step_sample,
    StepSample,
    summarize,
    unsettled_sample,
)
from skin_model.learning.sequence import (
    DEFAULT_STALE_TIMEOUT,
    DEFAULT_VENT_PRESSURE,
    Detector,
    DetectorFactory,
    Event,
    Finished,
    LearningSequence,
    Outcome,
    Readings,
    RestIncomplete,
    Resting,
    SequenceSettings,
    StepFinished,
    StepStarted,
)
from skin_model.learning.settle import (
    SettleCriteria,
    Settled,
    SettleDetector,
)

__all__ = [
    'ACTUATORS',
    'bend_direction',
    'Convergence',
    'creep_convergence',
    'DEFAULT_SETTLE_TIMEOUT',
    'DEFAULT_STALE_TIMEOUT',
    'DEFAULT_VENT_PRESSURE',
    'Detector',
    'DetectorFactory',
    'Event',
    'Finished',
    'fit_line',
    'GoalError',
    'LearningResult',
    'LearningSequence',
    'LineFit',
    'MAX_SETTLE_TIMEOUT',
    'MIN_ALIGNMENT',
    'Outcome',
    'plan_steps',
    'Readings',
    'RestIncomplete',
    'Resting',
    'same_segment',
    'SequenceSettings',
    'settle_timeout',
    'SettleCriteria',
    'Settled',
    'SettleDetector',
    'Step',
    'step_sample',
    'StepFinished',
    'StepSample',
    'StepStarted',
    'summarize',
    'unsettled_sample',
    'WindowLines',
]
