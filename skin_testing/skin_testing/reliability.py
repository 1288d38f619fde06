"""
The reliability table (docs/reliability.md): rows written by the tests that measure them.

A reliability test asks for the ``reliability`` fixture and, for each fault or bad input it tries,
calls ``reliability.row(...)`` with what it observed and the figure it must reach; the row is
asserted there and then (a missed figure fails the test) and kept. At the end of the test session
the rows of every reliability test that ran replace that test's old rows in the build tree's
build/reliability/rows.json (never a tracked file), so a partial run (one file, ``-k``) updates
its own rows and keeps the others; each row is stamped with the commit it was measured at and
whether the working tree was dirty. Rows are keyed by test id and fault; a build tree without
rows starts from the rows of the committed table, and a test that no longer exists keeps its
old rows until SKIN_RELIABILITY_RESET=1 on a full run starts from none.

``make reliability`` (``python -m skin_testing.reliability``) writes docs/reliability.md from
those rows.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
import fcntl
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys
from typing import Any

import pytest

from skin_testing.workspace import REPO

TABLE = REPO / 'docs' / 'reliability.md'
#: Where the tests keep their rows: the build tree (git-ignored), never a tracked file.
ROWS = REPO / 'build' / 'reliability' / 'rows.json'
_DATA_START = '<!-- reliability rows (JSON, written by the tests; do not edit) -->'
_DATA_END = '<!-- end of reliability rows -->'
_COLLECTED: list[Row] = []


@dataclass(frozen=True)
class Row:
    test: str  # pytest node id
    area: str  # 'process', 'device', 'input', 'thread', 'shutdown', 'soak'
    fault: str  # what was done, e.g. 'SIGKILL the controller during ff_fb tracking (sim)'
    outcome: str  # what was observed, e.g. 'vented, WARN on /diagnostics, control resumed'
    figure: float  # the measured figure (math.nan when the row has none)
    unit: str  # of figure and target, e.g. 's', 'MB', 'Pa'
    target: float  # the bound the figure must stay within (math.nan: no figure)
    passed: bool
    seed: int | None = None  # of a randomised row, printed too
    commit: str | None = None  # git rev-parse --short HEAD when it was measured (None: unknown)
    dirty: bool | None = None  # whether the working tree had changes then


class Reliability:
    """Rows of one test."""

    def __init__(self, test: str) -> None:
        self.test = test

    def row(self, area: str, fault: str, outcome: str, figure: float = math.nan,
            unit: str = '', target: float = math.nan, *, ok: bool | None = None,
            seed: int | None = None) -> None:
        """
        Record one fault and assert its figure.

        ``ok`` None: the row passes when figure <= target (both given) or when there is no
        figure; otherwise ``ok`` says whether the observed outcome is the documented one.
        """
        passed = ok if ok is not None else (
            math.isnan(target) or (not math.isnan(figure) and figure <= target))
        if seed is not None:
            print(f'{fault}: seed {seed}')
        _COLLECTED.append(Row(self.test, area, fault, outcome, figure, unit, target, passed,
                              seed))
        assert passed, (f'{fault}: {outcome}; figure {figure:g} {unit} against the bound '
                        f'{target:g} {unit}')


@pytest.fixture
def reliability(request: pytest.FixtureRequest) -> Iterator[Reliability]:
    yield Reliability(request.node.nodeid)


def stamp() -> tuple[str | None, bool | None]:
    """Return the commit checked out in the repository and whether its working tree is dirty."""
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO, check=True,
                                capture_output=True, text=True).stdout.strip()
        status = subprocess.run(['git', 'status', '--porcelain'], cwd=REPO, check=True,
                                capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None, None  # not a git checkout (an exported tree) or no git
    return commit, bool(status.strip())


def _table_rows(table: Path) -> list[Row]:
    """Return the rows embedded in a written table (its JSON block)."""
    if not table.is_file():
        return []
    text = table.read_text()
    match = re.search(re.escape(_DATA_START) + r'\n(.*?)\n' + re.escape(_DATA_END), text, re.S)
    if not match:
        return []
    rows = []
    for line in match.group(1).splitlines():
        line = line.strip().removeprefix('<!--').removesuffix('-->').strip()
        if line:
            data: dict[str, Any] = json.loads(line)
            rows.append(Row(**data))
    return rows


def read_rows(path: Path | None = None) -> list[Row]:
    """Return the rows kept in the build tree (``path``, default ROWS)."""
    path = ROWS if path is None else path
    if not path.is_file():
        return []
    return [Row(**data) for data in json.loads(path.read_text())]


def _cell(value: float, unit: str) -> str:
    if math.isnan(value):
        return ''
    return f'{value:.3g} {unit}'.strip()


def _stamp_text(commit: str | None, dirty: bool | None) -> str:
    if commit is None:
        return 'a commit not recorded'
    return f'commit `{commit}` (working tree {"dirty" if dirty else "clean"})'


def render(rows: list[Row], generated: tuple[str | None, bool | None]) -> str:
    """Return the table's Markdown: its rows, where they were measured, their JSON block."""
    measured = Counter((r.commit, r.dirty) for r in rows)
    origins = ', '.join(
        f'{count} at {_stamp_text(commit, dirty)}'
        for (commit, dirty), count in sorted(measured.items(), key=lambda item: -item[1]))
    lines = [
        '# Reliability', '',
        'Written by the reliability tests (`skin_testing.reliability`), never by hand: each row '
        'is a fault or bad input a test tried, what it observed, and the figure it measured '
        'beside the '
        'bound it must meet. A missed bound fails that test. The tests keep their rows in the '
        'build tree (`build/reliability/rows.json`; a test file run alone replaces its rows, the '
        'others are kept) and `make reliability` writes this file from them; the soak rows come '
        'from `make soak`.', '',
        f'Written at {_stamp_text(*generated)}; rows measured: {origins or "none"}.', '',
        '| area | fault or input | outcome | measured | bound | seed | test |',
        '|---|---|---|---|---|---|---|',
    ]
    order = ['process', 'device', 'input', 'thread', 'shutdown', 'soak']
    for row in sorted(rows, key=lambda r: (order.index(r.area) if r.area in order else 99,
                                           r.test, r.fault)):
        status = '' if row.passed else ' **MISSED**'
        test = row.test.split('::', 1)[-1]
        lines.append(f'| {row.area} | {row.fault} | {row.outcome}{status} | '
                     f'{_cell(row.figure, row.unit)} | {_cell(row.target, row.unit)} | '
                     f'{"" if row.seed is None else row.seed} | `{test}` |')
    lines += ['', _DATA_START]
    lines += [f'<!-- {json.dumps(asdict(r), allow_nan=True)} -->' for r in rows]
    lines += [_DATA_END, '']
    return '\n'.join(lines)


@contextmanager
def _locked(rows: Path) -> Iterator[None]:
    """One read-merge-write of ``rows`` at a time (pytest-xdist workers end together)."""
    rows.parent.mkdir(parents=True, exist_ok=True)
    with open(rows.parent / '.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _write(rows: Path, content: list[Row]) -> None:
    partial = rows.with_suffix('.partial')
    partial.write_text(json.dumps([asdict(r) for r in content], allow_nan=True, indent=1))
    partial.replace(rows)  # a reader never sees half a file


def write_rows(rows: Path | None = None, table: Path | None = None) -> None:
    """
    Merge this session's rows into the build tree's rows (called at the session's end).

    Rows of a test that ran replace that test's old rows; a build tree without rows starts from
    the committed table's.
    """
    if not _COLLECTED:
        return
    rows = ROWS if rows is None else rows
    table = TABLE if table is None else table
    commit, dirty = stamp()
    ran = {r.test for r in _COLLECTED}
    with _locked(rows):
        old = read_rows(rows) if rows.is_file() else _table_rows(table)
        _write(rows, [r for r in old if r.test not in ran]
               + [replace(r, commit=commit, dirty=dirty) for r in _COLLECTED])


def reset_rows(rows: Path | None = None) -> None:
    """Start the build tree's rows from none (SKIN_RELIABILITY_RESET=1, at the session's start)."""
    rows = ROWS if rows is None else rows
    with _locked(rows):
        _write(rows, [])


def write_table(rows: Path | None = None, table: Path | None = None) -> None:
    """Write docs/reliability.md (``table``) from the build tree's rows, stamped."""
    rows = ROWS if rows is None else rows
    table = TABLE if table is None else table
    if not rows.is_file():
        raise FileNotFoundError(f'{rows}: no rows; run the reliability tests first')
    with _locked(rows):
        content = read_rows(rows)
    table.write_text(render(content, stamp()))


def pytest_sessionstart(session: pytest.Session) -> None:
    # The controller alone (not each pytest-xdist worker): a reset once, before any rows.
    if os.environ.get('SKIN_RELIABILITY_RESET') and not hasattr(session.config, 'workerinput'):
        reset_rows()


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    write_rows()


if __name__ == '__main__':
    write_table()
    print(f'{TABLE.relative_to(REPO)} written from {ROWS.relative_to(REPO)}', file=sys.stderr)
