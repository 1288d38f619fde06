"""Workspace-wide pytest set-up: the process-graph harness is a plugin every test tier can use."""

from __future__ import annotations

import pytest

pytest_plugins = ['skin_testing.graph', 'skin_testing.reliability']

#: Why each rerun test failed its first time: pytest-rerunfailures only names it, and a test
#: that passes on its rerun in CI would otherwise leave nothing to find its cause by.
_RERUNS: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.outcome == 'rerun':
        lines = report.longreprtext.strip().splitlines()
        errors = [line[1:].strip() for line in lines if line.startswith('E ')]
        if len(errors) > 8:  # a long message (a log): its head says what, its tail where
            errors = [*errors[:3], '...', *errors[-5:]]
        _RERUNS.append((report.nodeid, ' | '.join(errors or lines[-3:])))


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if _RERUNS:
        terminalreporter.section('why the reruns failed the first time')
        for nodeid, why in _RERUNS:
            terminalreporter.write_line(f'{nodeid}: {why[:2000]}')
