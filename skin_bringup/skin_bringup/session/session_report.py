"""What a session leaves beside its bag: the phases' sidecar, the report and its figures."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import json
import math
from pathlib import Path
import subprocess

import yaml

from skin_bringup.processes import executable_path
from skin_bringup.session.session_display import Display
from skin_bringup.session_config import SessionConfig
from skin_bringup.summary import SessionSummary, TrackingFigures
from skin_ros import names

#: Longest a report may take, s (a few seconds for the demo's bag).
REPORT_TIMEOUT = 300.0
SIDECAR = names.SESSION_SIDECAR


@dataclass(frozen=True)
class Phase:
    """What ran when, in the stamps' time (the report's spans)."""

    kind: str  # 'geometry', 'learning' or 'tracking'
    segment: str
    start: float  # s
    end: float  # s
    controller: str = ''


def write_sidecar(bag: Path | None, config: SessionConfig, summary: SessionSummary,
                  phases: Sequence[Phase]) -> None:
    """Write the session's outcome and phases beside the bag's own files (none without a bag)."""
    if bag is None or not bag.is_dir():
        return
    data = {
        'session': summary.name,
        'experiment': str(config.path),
        'outcome': summary.outcome,
        'reason': summary.reason,
        'phases': [{'kind': p.kind, 'segment': p.segment, 'start': p.start, 'end': p.end,
                    **({'controller': p.controller} if p.controller else {})}
                   for p in phases],
    }
    (bag / SIDECAR).write_text(yaml.safe_dump(data, sort_keys=False))


def report(bag: Path | None, folder: Path, config: SessionConfig, summary: SessionSummary,
           display: Display) -> None:
    """Run ``skin_bag report`` on the bag into ``<folder>/report`` and take in its figures."""
    if bag is None:
        return
    if not (bag / 'metadata.yaml').is_file():
        summary.problems.append(f'no bag was written at {bag}')
        return
    summary.bag = str(bag)
    directory = folder / 'report'
    display.address('report on', str(bag))
    try:
        command = [str(executable_path('skin_bag', 'report')), str(bag), '--output',
                   str(directory)]
        done = subprocess.run(command, capture_output=True, text=True,
                              timeout=REPORT_TIMEOUT, check=False)
    except (OSError, subprocess.TimeoutExpired) as error:
        summary.problems.append(f'report failed: {error}')
        return
    if done.returncode != 0:
        summary.problems.append(f'report exited with {done.returncode}: '
                                f'{done.stderr.strip()[-500:]}')
        return
    summary.report = str(directory / 'report.md')
    summary.plots = sorted(str(p) for p in directory.glob('*.png'))
    read_figures(directory / 'report.json', config, summary)


def read_figures(path: Path, config: SessionConfig, summary: SessionSummary) -> None:
    """Add the tracking figures of a report's JSON to the summary."""
    figures = json.loads(path.read_text())
    modes = {run.name: run.mode for run in config.controllers}
    for item in figures.get('tracking', []):
        estimated = item['estimated']
        truth = item.get('truth') or {}
        latency = item.get('latency') or {}
        summary.tracking.append(TrackingFigures(
            segment=item['segment'], controller=item['controller'],
            mode=modes.get(item['controller'], ''),
            error_per_second=estimated['error_per_second'],
            rms_error=estimated['rms_error'], settling_time=estimated['settling_time'],
            settling_time_median=estimated['settling_time_median'],
            steady_error=estimated['steady_error'], steps=estimated['steps'],
            settled=estimated['settled'],
            truth_error_per_second=truth.get('error_per_second', math.nan),
            truth_steady_error=truth.get('steady_error', math.nan),
            latency_median=latency.get('median', math.nan),
            latency_p99=latency.get('p99', math.nan),
            latency_max=latency.get('maximum', math.nan)))
