"""The benchmark runner (bench/run.py) on fake benchmarks: a missed figure fails it, named."""

from __future__ import annotations

import importlib.util
import math
import sys
import textwrap

import pytest

from skin_testing.workspace import REPO

BENCH = REPO / 'bench'


@pytest.fixture
def bench(monkeypatch):
    """bench/run.py and bench/figures.py as modules; sys.path as it was afterwards."""
    monkeypatch.setattr(sys, 'path', list(sys.path))
    had_figures = 'figures' in sys.modules
    spec = importlib.util.spec_from_file_location('bench_run', BENCH / 'run.py')
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    yield run
    if not had_figures:
        sys.modules.pop('figures', None)


def fake(directory, name, body):
    """A benchmark bench_<name>.py in ``directory`` that reports through bench/figures.py."""
    (directory / f'bench_{name}.py').write_text(
        f'import sys\nsys.path.insert(0, {str(BENCH)!r})\n'
        'from figures import exit_status, report\n' + textwrap.dedent(body)
        + 'sys.exit(exit_status())\n')


def test_a_missed_figure_fails_the_run_and_is_named(bench, tmp_path, capfd):
    fake(tmp_path, 'meets', """
        report('fake.meets.latency', 1.5, 'ms', 2.0)
        report('fake.meets.speed', 1200.0, 'x real time', 1000.0, 'higher')
        """)
    fake(tmp_path, 'misses', """
        report('fake.misses.info', 7.0, 'ms')
        report('fake.misses.speed', 900.0, 'x real time', 1000.0, 'higher')
        report('fake.misses.latency', 1.0, 'ms', 2.0)
        """)
    assert bench.main([], tmp_path) == 1
    out = capfd.readouterr().out
    # The benchmark itself: one line per figure, then it names what it missed.
    assert 'fake.misses.speed  900 x real time  (target >= 1000 x real time)  MISSED' in out
    assert 'fake.misses.latency  1 ms  (target <= 2 ms)  ok' in out
    assert '\nMISSED: fake.misses.speed\n' in out
    # The runner's summary names the benchmark and its missed figure, and nothing else.
    summary = out.split('== benchmarks that missed\n', 1)[1].splitlines()
    assert summary == ['bench_misses: MISSED fake.misses.speed  900 x real time  (target >= '
                       '1000 x real time)  MISSED']
    # The benchmark that met its targets alone passes.
    assert bench.main(['meets'], tmp_path) == 0
    assert 'benchmarks that missed' not in capfd.readouterr().out


def test_a_benchmark_that_fails_without_a_figure_is_named(bench, tmp_path, capfd):
    fake(tmp_path, 'crashes', "raise RuntimeError('the plant never started')\n")
    fake(tmp_path, 'silent', "report('fake.silent.speed', 1.0, 'x', 2.0, 'higher')\n"
                             'sys.exit(0)\n')
    assert bench.main([], tmp_path) == 1
    summary = capfd.readouterr().out.split('== benchmarks that missed\n', 1)[1].splitlines()
    assert summary == [
        'bench_crashes: failed with exit code 1 (no figure missed)',
        'bench_silent: MISSED fake.silent.speed  1 x  (target >= 2 x)  MISSED',
        'bench_silent: exited 0 despite its missed figures']


def test_a_figure_meets_its_bound_as_it_is_stated(bench):
    figure = sys.modules['figures'].Figure
    assert not figure('a', 2.0, 'ms', 2.0, 'lower', strict=False).missed
    assert figure('a', 2.0, 'ms', 2.0, 'lower', strict=True).missed
    assert figure('a', 2.5, 'ms', 2.0, 'lower', strict=False).missed
    assert not figure('a', 1000.0, 'x', 1000.0, 'higher', strict=False).missed
    assert figure('a', 1000.0, 'x', 1000.0, 'higher', strict=True).missed
    assert figure('a', math.nan, 'ms', 2.0, 'lower', strict=False).missed
    assert not figure('a', math.nan, 'ms', None, 'lower', strict=False).missed
