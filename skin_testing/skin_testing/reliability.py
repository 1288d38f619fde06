"""
The reliability table (docs/reliability.md), written by the tests that measure it.

A reliability test asks for the ``reliability`` fixture and, for each fault or bad input it tries,
calls ``reliability.row(...)`` with what it observed and the figure it must reach; the row is
asserted there and then (a missed figure fails the test) and kept. At the end of the test session
the rows of every reliability test that ran replace that test's old rows in docs/reliability.md,
so a partial run (one file, ``-k``) updates its own rows and keeps the others. Rows are keyed by
test id and fault; a test that no longer exists keeps its old rows until the file is regenerated
with SKIN_RELIABILITY_RESET=1 on a full run.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass
import fcntl
import json
import math
import os
import re
from typing import Any

import pytest

from skin_testing.workspace import REPO

TABLE = REPO / 'docs' / 'reliability.md'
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


def _read_rows() -> list[Row]:
    if not TABLE.is_file():
        return []
    text = TABLE.read_text()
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


def _cell(value: float, unit: str) -> str:
    if math.isnan(value):
        return ''
    return f'{value:.3g} {unit}'.strip()


def _render(rows: list[Row]) -> str:
    lines = [
        '# Reliability', '',
        'Written by the reliability tests (`test/reliability.py`), never by hand: each row is a '
        'fault or bad input a test tried, what it observed, and the figure it measured beside the '
        'bound it must meet. A missed bound fails that test. Regenerate with `make test` (or the '
        'test file alone: its rows are replaced, the others kept); the soak rows come from '
        '`make soak`.', '',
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


def write_table() -> None:
    """Merge this session's rows into docs/reliability.md (called at the session's end)."""
    if not _COLLECTED:
        return
    ran = {r.test for r in _COLLECTED}
    TABLE.parent.mkdir(parents=True, exist_ok=True)
    # pytest-xdist workers finish at about the same time: one read-merge-write at a time.
    with open(TABLE.parent / '.reliability.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        kept = [] if os.environ.get('SKIN_RELIABILITY_RESET') else [
            r for r in _read_rows() if r.test not in ran]
        TABLE.write_text(_render(kept + _COLLECTED))


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    write_table()
