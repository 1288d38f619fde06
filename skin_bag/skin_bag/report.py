"""
``report``: a session's metrics as a Markdown summary and 2019 Fig 5 style plots.

From a bag: per controller and tracking span, the control metrics of skin_model.metrics on the
estimated curvature (error per second, RMS, settling time, overshoot, steady error) and, where the
simulator recorded it, on the ground truth; per segment, the learned bending stiffness with its
standard deviation, 95 % confidence interval and sample count (the latched model); the recorder's
drops. The tracking spans are the session's phases when a session.yaml sidecar lies in the bag
directory (what the recording tool did, in sample time), otherwise the spans in which a
controller published its outputs. Plots, one PNG per segment: reference, estimated and true
curvature per axis, the applied pressures in psi, and the error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from skin_bag.recorder import DropCounts
from skin_bag.recording import Sample, SegmentStreams, Session, SessionError
from skin_model import metrics
from skin_model.scheduling import NS_PER_S
from skin_model.stiffness import ci95_half_width
from skin_model.units import PSI
from skin_ros import names
from skin_ros.names import CONTROLLER_ERROR

SIDECAR = names.SESSION_SIDECAR
#: Controller outputs further apart than this (s) belong to different enabled spans.
SPAN_GAP = 0.5


@dataclass(frozen=True)
class Phase:
    """One phase of a session: what ran, on which segment, between two sample times (s)."""

    kind: str  # 'learning' or 'tracking'
    segment: str
    start: float
    end: float
    controller: str = ''  # the controller node of a tracking phase


@dataclass(frozen=True)
class Figures:
    """The control metrics of one run (skin_model.metrics.ControlMetrics, flattened)."""

    duration: float  # s
    samples: int
    error_per_second: float  # 1/m
    rms_error: float  # 1/m
    settling_time: float  # s, censored mean: a step that never settled at its dwell
    settling_time_median: float  # s
    overshoot: float  # fraction of the step
    steady_error: float  # 1/m
    steps: int
    settled: int

    @classmethod
    def of(cls, result: metrics.ControlMetrics, samples: int) -> Figures:
        return cls(result.duration, samples, result.error_per_second, result.rms_error,
                   result.settling_time, result.settling_time_median, result.overshoot,
                   result.steady_error, len(result.steps), len(result.settled))


@dataclass(frozen=True)
class Tracking:
    segment: str
    controller: str
    start: float  # s, sample time
    end: float
    estimated: Figures
    truth: Figures | None
    #: Sample-to-command latency (skin_model.metrics.loop_latency), ms; None without outputs.
    latency: metrics.Latency | None = None


@dataclass(frozen=True)
class Learned:
    segment: str
    bending_stiffness: float  # N m^2
    std: float
    ci95: float  # half width, N m^2
    samples: int
    source: str  # 'learned' or 'configured'


@dataclass
class Report:
    bag: str
    duration: float  # s
    messages: int
    tracking: list[Tracking]
    learned: list[Learned]
    drops: int
    drops_by_topic: dict[str, dict[str, int]] = field(default_factory=dict)
    plots: list[str] = field(default_factory=list)

    def figures(self) -> dict[str, Any]:
        """Return the metrics as plain data (what report.json holds and the CI test compares)."""
        return {
            'tracking': [asdict(t) for t in self.tracking],
            'learned': [asdict(item) for item in self.learned],
            'drops': self.drops,
        }

    def markdown(self) -> str:
        lines = [f'# Session report: {Path(self.bag).name}', '',
                 f'{self.duration:.1f} s, {self.messages} messages; recorder drops: '
                 f'{self.drops}', '']
        if self.learned:
            lines += ['## Learned bending stiffness (2019 §V-B)', '',
                      '| segment | K_b (kN mm^2) | std | 95 % CI | samples | source |',
                      '|---|---|---|---|---|---|']
            for item in self.learned:
                lines.append(f'| {item.segment} | {item.bending_stiffness * 1e3:.2f} | '
                             f'{item.std * 1e3:.2f} | +/- {item.ci95 * 1e3:.2f} | '
                             f'{item.samples} | {item.source} |')
            lines.append('')
        if self.tracking:
            lines += ['## Tracking (2019 Fig 5e, Table II)', '',
                      '| segment | controller | span (s) | error/s (1/m) | RMS (1/m) | settling '
                      '(s) | overshoot | steady error (1/m) | steps settled | truth error/s | '
                      'latency median / p99 / max (ms) |',
                      '|---|---|---|---|---|---|---|---|---|---|---|']
            for t in self.tracking:
                e = t.estimated
                truth = f'{t.truth.error_per_second:.3f}' if t.truth else ''
                late = t.latency
                latency = (f'{late.median:.2f} / {late.p99:.2f} / {late.maximum:.2f}' if late
                           else '')
                lines.append(
                    f'| {t.segment} | {t.controller} | {t.start:.1f}-{t.end:.1f} | '
                    f'{e.error_per_second:.3f} | {e.rms_error:.3f} | {e.settling_time:.2f} | '
                    f'{e.overshoot:.2f} | {e.steady_error:.3f} | {e.settled}/{e.steps} | '
                    f'{truth} | {latency} |')
            lines.append('')
        if self.drops_by_topic:
            lines += ['## Drops', '']
            lines += [f'- {topic}: {counts.get("gaps", 0)} sequence gaps, '
                      f'{counts.get("lost", 0)} lost' for topic, counts in
                      sorted(self.drops_by_topic.items())]
            lines.append('')
        for plot in self.plots:
            lines += [f'![{Path(plot).stem}]({Path(plot).name})', '']
        return '\n'.join(lines)


def tracking_metrics(curvature: Sequence[Sample], reference: Sequence[Sample], start: int,
                     end: int) -> Figures | None:
    """
    Metrics of a stamped curvature stream against the reference held at its stamps (ns window).

    The samples with stamps in [start, end] are judged; the reference is the last one stamped at
    or before each (zero-order hold); times count from the first sample. None with fewer than
    two samples or no reference.
    """
    measured = sorted((s for s in curvature if start <= s.stamp <= end), key=lambda s: s.stamp)
    references = sorted((s for s in reference if s.stamp <= end), key=lambda s: s.stamp)
    if len(measured) < 2 or not references:
        return None
    t = np.array([s.stamp for s in measured], dtype=np.int64)
    keep = np.concatenate(([True], np.diff(t) > 0))  # one sample per stamp
    t = t[keep]
    rows = np.array([s.values[:2] for s in measured])[keep]
    ref_t = np.array([s.stamp for s in references], dtype=np.int64)
    ref_keep = np.concatenate((ref_t[1:] != ref_t[:-1], [True]))  # the last of equal stamps
    ref_rows = np.array([s.values[:2] for s in references])[ref_keep]
    held = metrics.hold((ref_t[ref_keep] - t[0]) * 1e-9, ref_rows, (t - t[0]) * 1e-9)
    return Figures.of(metrics.control_metrics((t - t[0]) * 1e-9, held, rows), len(t))


def read_phases(directory: Path) -> list[Phase] | None:
    """Read the phases of a bag directory's session.yaml sidecar (None when there is none)."""
    path = directory / SIDECAR
    if not path.is_file():
        return None
    try:
        data = yaml.safe_load(path.read_text()) or {}
        if 'phases' not in data:
            return None  # a sidecar of other facts: the spans are inferred
        return [Phase(str(p['kind']), str(p['segment']), float(p['start']), float(p['end']),
                      str(p.get('controller', ''))) for p in data.get('phases', [])]
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as error:
        raise SessionError(f'{path}: phases must be a list of {{kind, segment, start (s), '
                           f'end (s), controller}} ({type(error).__name__}: {error})') from None


def inferred_phases(segment: SegmentStreams) -> list[Phase]:
    """Tracking phases from the controller outputs: each span a controller published."""
    phases = []
    for node, outputs in sorted(segment.controllers.items()):
        stamps = sorted(s.stamp for s in outputs.get('reference', []))
        span_start = None
        previous = None
        for stamp in stamps:
            if previous is None or stamp - previous > SPAN_GAP * NS_PER_S:
                if span_start is not None and previous is not None:
                    phases.append(Phase('tracking', segment.name, span_start / NS_PER_S,
                                        previous / NS_PER_S, node))
                span_start = stamp
            previous = stamp
        if span_start is not None and previous is not None:
            phases.append(Phase('tracking', segment.name, span_start / NS_PER_S,
                                previous / NS_PER_S, node))
    return phases


def learned_figures(segment: SegmentStreams) -> Learned | None:
    """Return the last model latched: K_b, std, n and its 95 % CI (None without one)."""
    if not segment.model:
        return None
    radius, length, stiffness, std, count, source = segment.model[-1].values
    _ = radius, length
    samples = int(count)
    ci95 = ci95_half_width(std, samples) if samples >= 1 else math.nan
    return Learned(segment.name, stiffness, std, ci95, samples,
                   'learned' if source == 1.0 else 'configured')


def run_latency(segment: SegmentStreams, controller: str, start: int,
                end: int) -> metrics.Latency | None:
    """
    Return the loop latency of ``controller``'s run on ``segment`` between two sample times.

    Its error carries the stamp of the curvature sample it was computed from and is published
    right after the command of that period: from the sample's publication to the error's.
    """
    # A phase names its controller by node (the sidecar's) or by its name in the namespace.
    outputs = (segment.controllers.get(controller)
               or segment.controllers.get(f'{segment.namespace}/{controller}', {}))
    errors = outputs.get(CONTROLLER_ERROR, [])
    samples = {s.stamp: s.publish_time for s in segment.curvature if start <= s.stamp <= end}
    return metrics.loop_latency(samples, ((e.stamp, e.publish_time) for e in errors))


def make_report(session: Session, phases: list[Phase] | None = None) -> Report:
    """Every figure of the session (phases: the sidecar's, else inferred)."""
    tracking = []
    learned = []
    for segment in session.segments.values():
        chosen = ([p for p in phases if p.segment == segment.name] if phases is not None
                  else inferred_phases(segment))
        for phase in chosen:
            if phase.kind != 'tracking':
                continue
            start, end = round(phase.start * NS_PER_S), round(phase.end * NS_PER_S)
            estimated = tracking_metrics(segment.curvature, segment.reference, start, end)
            if estimated is None:
                continue
            truth = tracking_metrics(segment.truth, segment.reference, start, end)
            tracking.append(Tracking(segment.name, phase.controller, phase.start, phase.end,
                                     estimated, truth,
                                     run_latency(segment, phase.controller, start, end)))
        item = learned_figures(segment)
        if item is not None:
            learned.append(item)
    drops = DropCounts.from_custom_data(session.bag.custom_data)
    total = int(session.bag.custom_data.get('skin_bag.drops', drops.total) or 0)
    return Report(str(session.bag.path), session.bag.duration / NS_PER_S, session.bag.count,
                  tracking, learned, total, drops.topics)


def plot_segment(session: Session, segment: SegmentStreams, path: Path,
                 span: tuple[float, float] | None = None) -> Path:
    """Plot one segment as 2019 Fig 5: curvature per axis, pressures and error; write a PNG."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    def series(samples: Sequence[Sample], stamped: bool = True) -> tuple[Any, Any]:
        if stamped:
            times = [s.stamp for s in samples]
        else:
            times = [session.time_of(s.publish_time, s.log_time) or 0 for s in samples]
        t = np.array(times, dtype=np.float64) * 1e-9
        values = np.array([s.values for s in samples]) if samples else np.zeros((0, 4))
        if span is not None and len(t):
            keep = (t >= span[0]) & (t <= span[1])
            return t[keep], values[keep]
        return t, values

    figure, axes = plt.subplots(4, 1, sharex=True, figsize=(9.0, 9.0))
    t_ref, ref = series(segment.reference)
    t_meas, meas = series(segment.curvature)
    t_true, true = series(segment.truth)
    for index, axis in enumerate(('x', 'y')):
        ax = axes[index]
        if len(t_ref):
            ax.step(t_ref, ref[:, index], where='post', label='reference', color='black')
        if len(t_meas):
            ax.plot(t_meas, meas[:, index], label='estimated', color='tab:blue', lw=1.0)
        if len(t_true):
            ax.plot(t_true, true[:, index], label='ground truth', color='tab:green', lw=0.8,
                    ls='--')
        ax.set_ylabel(f'kappa_{axis} (1/m)')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize='small')
    t_p, pressures = series(segment.applied or segment.command, stamped=False)
    for index in range(pressures.shape[1] if len(t_p) else 0):
        axes[2].plot(t_p, pressures[:, index] / PSI, label=f'p{index + 1}', lw=1.0)
    axes[2].set_ylabel('pressure (psi)')
    axes[2].grid(True, alpha=0.3)
    if len(t_p):
        axes[2].legend(loc='upper right', fontsize='small', ncol=4)
    if len(t_meas) and len(t_ref):
        held = metrics.hold(t_ref, ref[:, :2], t_meas) if len(t_ref) >= 2 else \
            np.repeat(ref[:1, :2], len(t_meas), axis=0)
        axes[3].plot(t_meas, np.hypot(*(held - meas[:, :2]).T), color='tab:red', lw=1.0)
    axes[3].set_ylabel('|error| (1/m)')
    axes[3].set_xlabel('time (s)')
    axes[3].grid(True, alpha=0.3)
    figure.suptitle(f'{segment.namespace}: reference, estimated and true curvature, pressures, '
                    'error')
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def write_report(session: Session, directory: Path, phases: list[Phase] | None = None,
                 plots: bool = True) -> Report:
    """Write report.md, report.json and one PNG per segment into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    report = make_report(session, phases)
    if plots:
        for segment in session.segments.values():
            if segment.curvature or segment.raw:
                path = plot_segment(session, segment, directory / f'{segment.name}.png')
                report.plots.append(str(path))
    (directory / 'report.md').write_text(report.markdown())
    (directory / 'report.json').write_text(json.dumps(report.figures(), indent=2,
                                                      sort_keys=True, allow_nan=True))
    return report
