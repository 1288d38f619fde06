"""What one session did and measured: the figures of its final table, as data and as files."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
import math
from pathlib import Path
from typing import Any

from skin_model.units import PSI

COMPLETED = 'completed'
INTERRUPTED = 'interrupted'
FAILED = 'failed'


@dataclass
class SegmentFigures:
    """One segment's learned model (2019 §V-A geometry, §V-B stiffness)."""

    name: str
    radius: float = math.nan  # m
    length: float = math.nan  # m
    curvature_offset: float = math.nan  # 1/m
    bending_stiffness: float = math.nan  # N m^2
    std: float = math.nan  # N m^2
    ci95: float = math.nan  # half width, N m^2
    samples: int = 0
    source: str = 'configured'  # or 'learned'
    #: The simulator's K_b as a gravity-free model reads it at rest (what learning should find;
    #: skin_sim Plant.apparent_bending_stiffness) and the material's, N m^2 (sim backend only).
    truth: float = math.nan
    material_truth: float = math.nan
    learning_time: float = math.nan  # s

    @property
    def truth_error(self) -> float:
        """Learned K_b relative to the simulator's truth (0.05 = 5 % high)."""
        return self.bending_stiffness / self.truth - 1.0


@dataclass
class TrackingFigures:
    """One controller on one segment over the profile (skin_model.metrics, via the report)."""

    segment: str
    controller: str
    mode: str
    error_per_second: float = math.nan  # 1/m
    rms_error: float = math.nan  # 1/m
    settling_time: float = math.nan  # s, censored mean: a step that never settled at its dwell
    settling_time_median: float = math.nan  # s
    steady_error: float = math.nan  # 1/m
    steps: int = 0
    settled: int = 0
    truth_error_per_second: float = math.nan  # 1/m, on the simulator's ground truth
    truth_steady_error: float = math.nan  # 1/m
    #: Sample to command per control period (the report's skin_model.metrics.loop_latency), ms.
    latency_median: float = math.nan
    latency_p99: float = math.nan
    latency_max: float = math.nan


@dataclass
class SessionSummary:
    name: str
    experiment: str
    backend: str
    folder: str
    outcome: str = COMPLETED
    reason: str = ''
    exit_code: int = 0
    first_curvature: float = math.nan  # s from the session's start
    wall_time: float = math.nan  # s
    bag: str = ''
    report: str = ''
    plots: list[str] = field(default_factory=list)
    logs: str = ''
    segments: list[SegmentFigures] = field(default_factory=list)
    tracking: list[TrackingFigures] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    peak_applied_pressure: float = math.nan  # Pa, the most the driver ever sent
    final_applied_pressure: float = math.nan  # Pa, the most any actuator had at the end

    def segment(self, name: str) -> SegmentFigures:
        for figures in self.segments:
            if figures.name == name:
                return figures
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_dict(), indent=2, allow_nan=True) + '\n')

    @classmethod
    def read(cls, path: Path) -> SessionSummary:
        data = json.loads(path.read_text())
        data['segments'] = [SegmentFigures(**s) for s in data.get('segments', [])]
        data['tracking'] = [TrackingFigures(**t) for t in data.get('tracking', [])]
        return cls(**data)


def kn_mm2(value: float) -> str:
    return '' if math.isnan(value) else f'{value * 1e3:.1f}'


def figure(value: float, digits: int = 3) -> str:
    return '' if math.isnan(value) else f'{value:.{digits}f}'


def segment_rows(summary: SessionSummary) -> list[list[str]]:
    """Rows of the learned-model table: r, l in mm, K_b +/- CI in kN mm^2 (labelled units)."""
    rows = []
    for s in summary.segments:
        kb = kn_mm2(s.bending_stiffness)
        if s.source == 'learned' and not math.isnan(s.ci95):
            kb = f'{kb} +/- {s.ci95 * 1e3:.1f}'
        truth = kn_mm2(s.truth)
        if truth and s.source == 'learned':
            truth = f'{truth} ({s.truth_error * 100:+.1f} %)'
        rows.append([s.name, figure(s.radius * 1e3, 2), figure(s.length * 1e3, 1), kb,
                     str(s.samples) if s.samples else '', s.source, truth,
                     kn_mm2(s.material_truth)])
    return rows


SEGMENT_HEADER = ['segment', 'r (mm)', 'l (mm)', 'K_b +/- 95 % CI (kN mm^2)', 'samples', 'source',
                  'sim K_b with gravity (kN mm^2)', 'sim material K_b']
TRACKING_HEADER = ['segment', 'controller', 'error/s (1/m)', 'settling (s)', 'steps settled',
                   'truth error/s', 'truth steady error (1/m)', 'latency p99 / max (ms)']


def tracking_rows(summary: SessionSummary) -> list[list[str]]:
    return [[t.segment, t.controller if t.controller == t.mode else f'{t.controller} ({t.mode})',
             figure(t.error_per_second), figure(t.settling_time, 2),
             f'{t.settled}/{t.steps}' if t.steps else '', figure(t.truth_error_per_second),
             figure(t.truth_steady_error),
             '' if math.isnan(t.latency_p99) else f'{t.latency_p99:.1f} / {t.latency_max:.1f}']
            for t in summary.tracking]


def markdown(summary: SessionSummary) -> str:
    """Return the final table as Markdown (summary.md beside the bag)."""
    lines = [f'# Session {summary.name}', '',
             f'Experiment `{summary.experiment}`, {summary.backend} backend: {summary.outcome}'
             + (f' ({summary.reason})' if summary.reason else '') + '.', '']
    for header, rows in ((SEGMENT_HEADER, segment_rows(summary)),
                         (TRACKING_HEADER, tracking_rows(summary))):
        if rows:
            lines += ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
            lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
            lines.append('')
    if not math.isnan(summary.peak_applied_pressure):
        lines.append(f'Highest pressure sent: {summary.peak_applied_pressure / PSI:.2f} psi; at '
                     f'the end: {summary.final_applied_pressure / PSI:.2f} psi.')
        lines.append('')
    lines += [f'- bag: `{summary.bag}`' if summary.bag else '- bag: not recorded',
              f'- report: `{summary.report}`' if summary.report else '- report: none',
              f'- logs: `{summary.logs}`']
    lines += [f'- plot: `{p}`' for p in summary.plots]
    if summary.problems:
        lines += ['', '## Problems', ''] + [f'- {p}' for p in summary.problems]
    return '\n'.join(lines) + '\n'
