"""What the user sees of a session: its steps, progress bars and the closing summary."""

from __future__ import annotations

import math
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from skin_bringup import summary as summaries
from skin_bringup.summary import SessionSummary
from skin_model.units import PSI


class Display:
    """What the user sees: rich lines and progress bars on the terminal, plain lines elsewhere."""

    def __init__(self, console: Console) -> None:
        self.console = console

    def step(self, text: str) -> None:
        self.console.print(f'[bold cyan]>[/] {text}', highlight=False)

    def note(self, text: str) -> None:
        self.console.print(f'  {text}', highlight=False)

    def address(self, text: str, url: str) -> None:
        """Print a line ending in an address, never wrapped (it is copied whole)."""
        self.console.print(f'[bold cyan]>[/] {text} {url}', highlight=False, soft_wrap=True)

    def warn(self, text: str) -> None:
        self.console.print(f'[bold yellow]![/] {text}', highlight=False)

    def error(self, text: str) -> None:
        self.console.print(f'[bold red]x[/] {text}', highlight=False)

    def progress(self) -> Progress:
        return Progress(TextColumn('  {task.description}'), BarColumn(), TextColumn(
            '{task.completed:.0f}/{task.total:.0f}'), TimeRemainingColumn(),
            console=self.console, transient=True)


def print_summary(console: Console, summary: SessionSummary) -> None:
    style = {summaries.COMPLETED: 'bold green', summaries.INTERRUPTED: 'bold yellow',
             summaries.FAILED: 'bold red'}[summary.outcome]
    console.print(f'\n[{style}]session {summary.outcome}[/]'
                  + (f': {summary.reason}' if summary.reason else ''), highlight=False)
    for title, header, rows in (
            ('learned model', summaries.SEGMENT_HEADER, summaries.segment_rows(summary)),
            ('tracking (skin_model.metrics on the estimated curvature)',
             summaries.TRACKING_HEADER, summaries.tracking_rows(summary))):
        if not rows:
            continue
        table = Table(title=title, title_justify='left')
        for column in header:
            table.add_column(column, justify='left' if column in ('segment', 'controller',
                                                                  'source') else 'right')
        for row in rows:
            table.add_row(*row)
        console.print(table)
    if not math.isnan(summary.peak_applied_pressure):
        console.print(f'highest pressure sent {summary.peak_applied_pressure / PSI:.2f} psi; '
                      f'at the end {summary.final_applied_pressure / PSI:.2f} psi',
                      highlight=False)
    console.print(f'first curvature {summary.first_curvature:.1f} s after the start; '
                  f'{summary.wall_time:.0f} s in all', highlight=False)
    for problem in summary.problems:
        console.print(f'[yellow]problem:[/] {problem}', highlight=False)
    console.print(f'bag:     {summary.bag or "not recorded"}', highlight=False, soft_wrap=True)
    console.print(f'report:  {summary.report or "none"}', highlight=False, soft_wrap=True)
    for plot in summary.plots:
        console.print(f'plot:    {plot}', highlight=False, soft_wrap=True)
    console.print(f'summary: {Path(summary.folder) / "summary.md"}', highlight=False,
                  soft_wrap=True)
    console.print(f'logs:    {summary.logs}', highlight=False, soft_wrap=True)

