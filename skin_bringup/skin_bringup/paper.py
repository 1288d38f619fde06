"""The 2019 comparison rerun (`make paper`): a campaign of sessions, set beside the paper."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import json
import math
from pathlib import Path
import threading

from rich.console import Console
from rich.table import Table

from skin_bringup import summary as summaries
from skin_bringup.session_config import Campaign, SessionConfig
from skin_bringup.summary import SessionSummary

DRAGON = 'dragon_skin_10_slow'
SMOOTH = 'smooth_sil_935'
MATERIAL_TITLES = {DRAGON: 'Dragon Skin 10 Slow', SMOOTH: 'Smooth-Sil 935'}

#: 2019 Table II, settling time mean and standard deviation, s, by material and controller.
PAPER_SETTLING: dict[tuple[str, str], tuple[float, float]] = {
    (DRAGON, 'ff'): (0.4, 0.5), (DRAGON, 'fb'): (1.9, 0.6), (DRAGON, 'ff_fb'): (1.0, 1.5),
    (SMOOTH, 'ff'): (0.4, 0.6), (SMOOTH, 'fb'): (2.1, 1.1), (SMOOTH, 'ff_fb'): (1.0, 1.8),
}
#: 2019 §V-B/§V-C learned K_b, kN mm^2 (mean, sd) by material and place in the stack; the
#: single segments were learned twice (before the feedforward runs and before the feedback ones).
PAPER_STIFFNESS: dict[tuple[str, str], tuple[tuple[float, float], ...]] = {
    (DRAGON, 'single'): ((65.0, 4.0), (69.0, 2.0)),
    (SMOOTH, 'single'): ((105.0, 7.0), (100.0, 5.0)),
    (DRAGON, 'top'): ((55.0, 3.0),),
    (SMOOTH, 'base'): ((140.0, 10.0),),
}
#: 2019 Fig 5e and §V-B's reading of it, as (better, worse, material or '' for both): the
#: controller with the lower error/s first.
PAPER_ORDER: tuple[tuple[str, str, str], ...] = (
    ('ff', 'ff_generalized', SMOOTH),  # learning helped on the material far from 60 kN mm^2
    ('ff_generalized', 'ff', DRAGON),  # and not on the one near it ("slight error")
    ('fb', 'ff', ''),  # feedback "better controlled than the feedforward alone"
    ('ff_fb', 'fb', ''),  # "an additional improvement"
)


@dataclass(frozen=True)
class Comparison:
    """Rows of the three tables, as text, and the same figures as data (paper.json)."""

    stiffness: list[list[str]]
    settling: list[list[str]]
    order: list[list[str]]
    stack: list[list[str]]
    data: dict[str, list[dict[str, object]]]


STIFFNESS_HEADER = ['run', 'segment', 'material', 'place', 'learned K_b (kN mm^2)',
                    'sim with gravity', 'sim material', 'paper K_b']
SETTLING_HEADER = ['material', 'controller', 'settling mean (s)', 'median (s)', 'settled',
                   'paper (Table II)']
ORDER_HEADER = ['material', 'paper: lower error/s', 'than', 'ours (error/s, 1/m)', 'holds']
STACK_HEADER = ['run', 'segment', 'material', 'place', 'controller', 'error/s (1/m)',
                'settling mean (s)', 'settled', 'truth steady error (1/m)']


def _number(value: float, digits: int = 1) -> str:
    return '' if math.isnan(value) else f'{value:.{digits}f}'


def _place(index: int, count: int) -> str:
    if count == 1:
        return 'single'
    return 'base' if index == 0 else ('top' if index == count - 1 else 'middle')


def _paper_stiffness(key: tuple[str, str]) -> str:
    return ', '.join(f'{m:.0f} +/- {s:.0f}' for m, s in PAPER_STIFFNESS.get(key, ()))


def compare_2019(runs: Sequence[tuple[SessionConfig, SessionSummary]]) -> Comparison:
    """Set each run's learned K_b, settling times and error/s order beside 2019's."""
    stiffness: list[list[str]] = []
    settling: list[list[str]] = []
    order: list[list[str]] = []
    stack: list[list[str]] = []
    data: dict[str, list[dict[str, object]]] = {'stiffness': [], 'settling': [], 'order': [],
                                               'stack': []}
    for config, summary in runs:
        segments = config.experiment.segments
        for index, spec in enumerate(segments):
            figures = summary.segment(spec.name)
            if figures.source != 'learned':
                continue
            key = (spec.material.name, _place(index, len(segments)))
            learned = _number(figures.bending_stiffness * 1e3)
            if not math.isnan(figures.ci95):
                learned += f' +/- {figures.ci95 * 1e3:.1f}'
            stiffness.append([summary.name, spec.name, MATERIAL_TITLES.get(key[0], key[0]),
                              key[1], learned, _number(figures.truth * 1e3),
                              _number(figures.material_truth * 1e3), _paper_stiffness(key)])
            data['stiffness'].append({
                'run': summary.name, 'segment': spec.name, 'material': key[0], 'place': key[1],
                'learned': figures.bending_stiffness, 'ci95': figures.ci95,
                'sim_with_gravity': figures.truth, 'sim_material': figures.material_truth,
                'paper': [list(p) for p in PAPER_STIFFNESS.get(key, ())]})
        if len(segments) != 1:
            # 2019 Fig 5f: the paper shows the stack's tracking, without figures to set beside.
            for t in summary.tracking:
                index = next(i for i, s in enumerate(segments) if s.name == t.segment)
                material = segments[index].material.name
                place = _place(index, len(segments))
                stack.append([summary.name, t.segment, MATERIAL_TITLES.get(material, material),
                              place, t.controller, _number(t.error_per_second, 3),
                              _number(t.settling_time, 2),
                              f'{t.settled}/{t.steps}' if t.steps else '',
                              _number(t.truth_steady_error, 3)])
                data['stack'].append({
                    'run': summary.name, 'segment': t.segment, 'material': material,
                    'place': place, 'controller': t.controller,
                    'error_per_second': t.error_per_second, 'settling_time': t.settling_time,
                    'settled': t.settled, 'steps': t.steps,
                    'truth_steady_error': t.truth_steady_error})
            continue  # Table II and Fig 5e are the single-segment tests
        material = segments[0].material.name
        title = MATERIAL_TITLES.get(material, material)
        errors: dict[str, float] = {}
        for t in summary.tracking:
            errors[t.controller] = t.error_per_second
            paper = PAPER_SETTLING.get((material, t.controller))
            settling.append([title, t.controller, _number(t.settling_time, 2),
                             _number(t.settling_time_median, 2),
                             f'{t.settled}/{t.steps}' if t.steps else '',
                             f'{paper[0]:.1f} +/- {paper[1]:.1f}' if paper else ''])
            data['settling'].append({
                'material': material, 'controller': t.controller,
                'settling_time': t.settling_time, 'settling_time_median': t.settling_time_median,
                'settled': t.settled, 'steps': t.steps, 'error_per_second': t.error_per_second,
                'paper': list(paper) if paper else None})
        for better, worse, which in PAPER_ORDER:
            if which not in ('', material) or better not in errors or worse not in errors:
                continue
            ours_better, ours_worse = errors[better], errors[worse]
            holds = (not math.isnan(ours_better) and not math.isnan(ours_worse)
                     and ours_better < ours_worse)
            order.append([title, better, worse,
                          f'{_number(ours_better, 3)} vs {_number(ours_worse, 3)}',
                          'yes' if holds else 'no'])
            data['order'].append({'material': material, 'better': better, 'worse': worse,
                                  'ours': [ours_better, ours_worse], 'holds': holds})
    return Comparison(stiffness, settling, order, stack, data)


def markdown(comparison: Comparison, runs: Sequence[SessionSummary]) -> str:
    """Return paper.md: the three tables and where each run's bag, report and plots are."""
    lines = ['# The 2019 comparison on the simulator', '',
             "Ours are the simulator's, measured by `skin_bag report` on each run's bag "
             "(skin_model.metrics on the estimated curvature); the paper's are 2019 Table II, "
             '§V-B, §V-C and Fig 5e. "sim with gravity" is the K_b a gravity-free model reads '
             'on the simulated plant (what learning should find), "sim material" the '
             "material's.", '']
    for title, header, rows in (
            ('Learned bending stiffness', STIFFNESS_HEADER, comparison.stiffness),
            ('Settling time (2019 Table II)', SETTLING_HEADER, comparison.settling),
            ('Order of the error per second (2019 Fig 5e)', ORDER_HEADER, comparison.order),
            ('The two-segment stack (2019 Fig 5f)', STACK_HEADER, comparison.stack)):
        lines += [f'## {title}', '', '| ' + ' | '.join(header) + ' |',
                  '|' + '---|' * len(header)]
        lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
        lines.append('')
    lines += ['## Runs', '']
    for s in runs:
        lines.append(f'- {s.name}: {s.outcome}{": " + s.reason if s.reason else ""}; '
                     f'bag `{s.bag or "none"}`, report `{s.report or "none"}`')
    return '\n'.join(lines) + '\n'


def plot_errors(comparison: Comparison, path: Path) -> Path | None:
    """Bar chart of error/s per controller and material (our Fig 5e); None without data."""
    rows = comparison.data['settling']
    if not rows:
        return None
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    materials = sorted({str(r['material']) for r in rows})
    controllers = list(dict.fromkeys(str(r['controller']) for r in rows))
    figure, axes = plt.subplots(figsize=(7.0, 3.5))
    width = 0.8 / max(len(controllers), 1)
    for i, controller in enumerate(controllers):
        values = [next((float(r['error_per_second']) for r in rows  # type: ignore[arg-type]
                        if r['material'] == m and r['controller'] == controller), math.nan)
                  for m in materials]
        axes.bar([j + i * width for j in range(len(materials))], values, width,
                 label=controller)
    axes.set_xticks([j + 0.4 - width / 2 for j in range(len(materials))],
                    [MATERIAL_TITLES.get(m, m) for m in materials])
    axes.set_ylabel('error per second (1/m)')
    axes.set_title('Tracking error per controller (cf. 2019 Fig 5e), simulator')
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def _print(console: Console, comparison: Comparison) -> None:
    for title, header, rows in (
            ('learned stiffness beside 2019 §V-B, §V-C', STIFFNESS_HEADER, comparison.stiffness),
            ('settling beside 2019 Table II', SETTLING_HEADER, comparison.settling),
            ('error/s order of 2019 Fig 5e', ORDER_HEADER, comparison.order),
            ('the stack, 2019 Fig 5f', STACK_HEADER, comparison.stack)):
        if not rows:
            continue
        table = Table(title=title, title_justify='left')
        for column in header:
            table.add_column(column)
        for row in rows:
            table.add_row(*row)
        console.print(table)


def run_campaign(campaign: Campaign, console: Console, stop: threading.Event,
                 started: float) -> int:
    """Run every experiment of ``campaign`` in turn and write the comparison; the exit code."""
    from skin_bringup.session import EXIT_FAILED, EXIT_OK, run_session, session_folder

    folder = session_folder(campaign.output, campaign.name)
    done: list[tuple[SessionConfig, SessionSummary]] = []
    for index, config in enumerate(campaign.runs):
        if stop.is_set():
            break
        console.rule(f'run {index + 1}/{len(campaign.runs)}: {config.name} ({config.path.name})')
        summary = run_session(config, console, stop, started, folder / config.name)
        done.append((config, summary))
        if summary.outcome == summaries.FAILED:
            console.print(f'[bold red]campaign stopped:[/] {config.name} failed', highlight=False)
            break
    comparison = compare_2019(done)
    (folder / 'paper.md').write_text(markdown(comparison, [s for _, s in done]))
    (folder / 'paper.json').write_text(json.dumps(comparison.data, indent=2) + '\n')
    plot = plot_errors(comparison, folder / 'error_per_second.png')
    if campaign.compare == 'paper_2019':
        _print(console, comparison)
    console.print(f'comparison: {folder / "paper.md"}', highlight=False)
    if plot is not None:
        console.print(f'plot:       {plot}', highlight=False)
    failed = any(s.outcome == summaries.FAILED for _, s in done)
    return EXIT_FAILED if failed else EXIT_OK
