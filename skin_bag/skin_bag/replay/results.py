"""What a replay found: each replayed node against what it published, and the tolerances."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import struct
from typing import Any

from skin_bag.recording import Sample

#: The stated tolerances of a replay against its session (README, CI).
CURVATURE_TOLERANCE = 1e-9  # 1/m: the estimator is deterministic given its inputs and times
COMMAND_TOLERANCE = 1.0  # Pa: feedforward and feedback of each period
STIFFNESS_TOLERANCE = 0.02  # fraction of the recorded K_b
#: s: when each learning step began. The learner takes each sample on its own clock as it
#: arrives, which the bag does not hold: a replay times it by its publish time, and a learner
#: lagging on a loaded machine starts its steps up to a few samples later.
STEP_TIME_TOLERANCE = 0.3


@dataclass
class Comparison:
    """Replayed against recorded values of one stream."""

    matched: int = 0
    max_difference: float = 0.0
    replayed_only: int = 0  # replayed samples with no recorded one
    recorded_only: int = 0  # recorded samples the replay did not give

    def add(self, difference: float) -> None:
        self.matched += 1
        if not math.isfinite(difference):
            difference = math.inf
        self.max_difference = max(self.max_difference, difference)


@dataclass
class EstimatorReplay:
    segment: str
    start_index: int  # the raw sample the recorded estimator began with
    aligned: bool  # its first lengths were reproduced exactly
    samples: int
    curvature: Comparison
    geometry: tuple[float, float] | None  # replayed (radius, length), m
    recorded_geometry: tuple[float, float] | None
    skipped: int  # raw samples the live estimator never took (not replayed either)
    #: Each replayed curvature (kappa_x, kappa_y) 1/m with the sample whose times it carries: the
    #: recorded curvature it matches (when the live estimator published it and when it arrived,
    #: what the controller and learner saw), or, when none matches, one with its raw sample's.
    output: list[tuple[Sample, tuple[float, float]]] = field(default_factory=list, repr=False)


@dataclass
class ControllerReplay:
    node: str
    mode: str
    spans: int
    periods: int
    feedforward: Comparison
    feedback: Comparison
    error: Comparison
    #: Each replayed period: the stamp of its curvature sample, feedforward and feedback (Pa).
    commands: list[tuple[int, tuple[float, ...], tuple[float, ...]]] = field(
        default_factory=list, repr=False)


@dataclass
class LearnerReplay:
    segment: str
    steps: int
    recorded_steps: int
    step_time: Comparison  # s, replayed minus recorded step starts
    stiffness: float  # N m^2 replayed (NaN when it failed)
    recorded_stiffness: float  # N m^2 from the model the learner published (NaN when none)
    message: str

    @property
    def stiffness_error(self) -> float:
        if not (math.isfinite(self.stiffness) and math.isfinite(self.recorded_stiffness)):
            return math.inf
        return abs(self.stiffness - self.recorded_stiffness) / self.recorded_stiffness


@dataclass
class ReplayResult:
    bag: str
    duration: float  # s of session sampled: its first raw sample to its last
    elapsed: float  # s of CPU time the replay took
    estimators: list[EstimatorReplay]
    controllers: list[ControllerReplay]
    learners: list[LearnerReplay]
    notes: list[str] = field(default_factory=list)

    @property
    def speed(self) -> float:
        """Session time replayed per second of replay (a multiple of real time)."""
        return self.duration / self.elapsed if self.elapsed > 0.0 else math.inf

    def failures(self) -> list[str]:
        """List what is outside the stated tolerances ([] when the replay reproduces it)."""
        out = []
        for e in self.estimators:
            c = e.curvature
            if not e.aligned and e.recorded_geometry is None:
                out.append(f'{e.segment}: the recorded estimator start was not found')
            if c.max_difference > CURVATURE_TOLERANCE or c.recorded_only or not c.matched:
                out.append(f'{e.segment}: curvature differs by up to {c.max_difference:.3g} 1/m '
                           f'over {c.matched} samples ({c.recorded_only} recorded samples not '
                           'replayed)')
        for ctl in self.controllers:
            for name, comparison in (('feedforward', ctl.feedforward),
                                     ('feedback', ctl.feedback)):
                if comparison.max_difference > COMMAND_TOLERANCE or comparison.recorded_only:
                    out.append(f'{ctl.node}: {name} differs by up to '
                               f'{comparison.max_difference:.3g} Pa '
                               f'({comparison.recorded_only} recorded periods unmatched)')
        for learner in self.learners:
            if learner.steps != learner.recorded_steps:
                out.append(f'{learner.segment}: {learner.steps} learning steps replayed, '
                           f'{learner.recorded_steps} recorded')
            if learner.step_time.max_difference > STEP_TIME_TOLERANCE:
                out.append(f'{learner.segment}: a learning step began '
                           f'{learner.step_time.max_difference:.3f} s from the recorded one')
            if learner.stiffness_error > STIFFNESS_TOLERANCE:
                out.append(f'{learner.segment}: K_b {learner.stiffness * 1e3:.2f} kN mm^2 '
                           f'replayed, {learner.recorded_stiffness * 1e3:.2f} recorded')
        return out

    def fingerprint(self) -> str:
        """
        Return a SHA-256 of everything replayed, bit for bit.

        Every curvature, every period's commands, each learner's steps and K_b, each
        estimator's geometry. Two replays of one bag that give the same fingerprint computed
        the same numbers (the float64 bytes, not a rounding of them); times and paths are not in
        it.
        """
        import hashlib  # here: the replay command does not pay for OpenSSL unless asked

        digest = hashlib.sha256()

        def add(*values: float | int | str | None) -> None:
            for value in values:
                if isinstance(value, float):
                    digest.update(struct.pack('<d', value))
                else:
                    digest.update(repr(value).encode())

        for e in self.estimators:
            add(e.segment, e.start_index, e.aligned, e.samples, e.skipped,
                *(e.geometry or (None,)))
            for sample, (kx, ky) in e.output:
                add(sample.stamp, kx, ky)
        for c in self.controllers:
            add(c.node, c.mode, c.spans, c.periods)
            for stamp, feedforward, feedback in c.commands:
                add(stamp, *feedforward, *feedback)
        for learner in self.learners:
            add(learner.segment, learner.steps, learner.stiffness, learner.message,
                learner.step_time.matched, learner.step_time.max_difference)
        return digest.hexdigest()

    def figures(self) -> dict[str, Any]:
        """Return the comparison as plain data (``replay --json``)."""
        def comparison(c: Comparison) -> dict[str, Any]:
            return {'matched': c.matched, 'max_difference': c.max_difference,
                    'replayed_only': c.replayed_only, 'recorded_only': c.recorded_only}

        return {
            'bag': self.bag, 'duration': self.duration, 'elapsed': self.elapsed,
            'speed': self.speed,
            'tolerances': {'curvature': CURVATURE_TOLERANCE, 'command': COMMAND_TOLERANCE,
                           'stiffness': STIFFNESS_TOLERANCE, 'step_time': STEP_TIME_TOLERANCE},
            'estimators': [{'segment': e.segment, 'start_index': e.start_index,
                            'aligned': e.aligned, 'samples': e.samples,
                            'curvature': comparison(e.curvature), 'skipped': e.skipped}
                           for e in self.estimators],
            'controllers': [{'node': c.node, 'mode': c.mode, 'spans': c.spans,
                             'periods': c.periods, 'feedforward': comparison(c.feedforward),
                             'feedback': comparison(c.feedback), 'error': comparison(c.error)}
                            for c in self.controllers],
            'learners': [{'segment': learner.segment, 'steps': learner.steps,
                          'recorded_steps': learner.recorded_steps,
                          'step_time': comparison(learner.step_time),
                          'stiffness': learner.stiffness,
                          'recorded_stiffness': learner.recorded_stiffness,
                          'message': learner.message} for learner in self.learners],
            'notes': list(self.notes),
            'failures': self.failures(),
            'fingerprint': self.fingerprint(),
        }

    def describe(self) -> str:
        lines = [f'replay of {self.bag}: {self.duration:.1f} s of samples in {self.elapsed:.2f} s '
                 f'of CPU ({self.speed:.0f}x real time)']
        for e in self.estimators:
            c = e.curvature
            geometry = (f'r {e.geometry[0] * 1e3:.3f} mm, l {e.geometry[1] * 1e3:.2f} mm'
                        if e.geometry else 'no geometry')
            lines.append(f'  estimator {e.segment}: {e.samples} raw samples from #{e.start_index}'
                         f' ({"aligned" if e.aligned else "NOT aligned"}), {geometry}; curvature '
                         f'{c.matched} samples matched, max difference {c.max_difference:.3g} '
                         f'1/m (tolerance {CURVATURE_TOLERANCE:g}), {c.recorded_only} recorded '
                         f'samples not replayed; {e.skipped} raw samples the live estimator '
                         'never took (not replayed)')
        for ctl in self.controllers:
            lines.append(f'  controller {ctl.node} ({ctl.mode}): {ctl.periods} periods in '
                         f'{ctl.spans} enabled spans; feedforward max difference '
                         f'{ctl.feedforward.max_difference:.3g} Pa, feedback '
                         f'{ctl.feedback.max_difference:.3g} Pa (tolerance '
                         f'{COMMAND_TOLERANCE:g} Pa), {ctl.feedback.recorded_only} recorded '
                         'periods unmatched')
        for learner in self.learners:
            lines.append(f'  learner {learner.segment}: {learner.steps} steps '
                         f'({learner.recorded_steps} recorded), step starts within '
                         f'{learner.step_time.max_difference:.3f} s (tolerance '
                         f'{STEP_TIME_TOLERANCE:g} s); K_b {learner.stiffness * 1e3:.2f} kN mm^2, '
                         f'recorded {learner.recorded_stiffness * 1e3:.2f} (tolerance '
                         f'{STIFFNESS_TOLERANCE:.0%}): {learner.message}')
        lines += [f'  note: {n}' for n in self.notes]
        failures = self.failures()
        lines.append('  within the stated tolerances' if not failures else
                     '  OUTSIDE the stated tolerances:\n' + '\n'.join(f'    {f}' for f in
                                                                      failures))
        return '\n'.join(lines)
