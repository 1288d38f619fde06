"""The reliability table's own mechanics: rows asserted, merged by test, read back, written out."""

import math

import pytest

from skin_testing import reliability


@pytest.fixture
def rows(tmp_path, monkeypatch):
    """The build tree's rows and the table in tmp_path; a fixed commit stamp."""
    monkeypatch.setattr(reliability, 'ROWS', tmp_path / 'build' / 'rows.json')
    monkeypatch.setattr(reliability, 'TABLE', tmp_path / 'reliability.md')
    monkeypatch.setattr(reliability, '_COLLECTED', [])
    monkeypatch.setattr(reliability, 'stamp', lambda: ('abc1234', False))
    return tmp_path / 'build' / 'rows.json'


def test_rows_are_asserted_merged_and_read_back(rows, monkeypatch):
    first = reliability.Reliability('test/test_a.py::test_one')
    first.row('process', 'SIGKILL the controller', 'vented', 0.31, 's', 0.6)
    with pytest.raises(AssertionError, match='against the bound 0.6 s'):
        first.row('process', 'SIGKILL the estimator', 'vented late', 0.9, 's', 0.6)
    reliability.Reliability('test/test_b.py::test_two').row('input', 'NaN on pressure/command',
                                                            'refused', ok=True, seed=3)
    reliability.write_rows()
    assert [(r.test, r.passed) for r in reliability.read_rows()] == [
        ('test/test_a.py::test_one', True), ('test/test_a.py::test_one', False),
        ('test/test_b.py::test_two', True)]
    reliability.write_table()
    text = reliability.TABLE.read_text()
    assert '| process | SIGKILL the estimator | vented late **MISSED** | 0.9 s | 0.6 s |' in text
    # A later run of test_a alone replaces its rows and keeps test_b's.
    monkeypatch.setattr(reliability, '_COLLECTED', [])
    monkeypatch.setattr(reliability, 'stamp', lambda: ('def5678', True))
    reliability.Reliability('test/test_a.py::test_one').row('process', 'SIGKILL the driver',
                                                            'twin vented', 0.2, 's', 0.6)
    reliability.write_rows()
    assert [(r.fault, r.commit, r.dirty) for r in reliability.read_rows()] == [
        ('NaN on pressure/command', 'abc1234', False), ('SIGKILL the driver', 'def5678', True)]
    assert math.isnan(reliability.read_rows()[0].figure)


def test_the_table_is_written_from_the_rows_and_stamped(rows, monkeypatch):
    recorder = reliability.Reliability('test/test_a.py::test_one')
    recorder.row('shutdown', 'SIGINT the driver', 'vented, exit 0', 0.05, 's', 1.0)
    recorder.row('process', 'SIGKILL the learner', 'goal aborted', ok=True, seed=11)
    reliability.write_rows()
    monkeypatch.setattr(reliability, 'stamp', lambda: ('fff0000', True))
    reliability.write_table(rows, reliability.TABLE)
    lines = reliability.TABLE.read_text().splitlines()
    assert lines[0] == '# Reliability'
    assert ('Written at commit `fff0000` (working tree dirty); rows measured: 2 at commit '
            '`abc1234` (working tree clean).') in lines
    header = lines.index('| area | fault or input | outcome | measured | bound | seed | test |')
    assert lines[header + 1:header + 4] == [
        '|---|---|---|---|---|---|---|',
        '| process | SIGKILL the learner | goal aborted |  |  | 11 | `test_one` |',
        '| shutdown | SIGINT the driver | vented, exit 0 | 0.05 s | 1 s |  | `test_one` |']
    # The table keeps its rows: a build tree without rows starts from them.
    rows.unlink()
    monkeypatch.setattr(reliability, '_COLLECTED', [])
    monkeypatch.setattr(reliability, 'stamp', lambda: ('def5678', True))
    reliability.Reliability('test/test_b.py::test_two').row('input', 'NaN on sensors/raw',
                                                            'dropped', ok=True)
    reliability.write_rows()
    assert [r.fault for r in reliability.read_rows()] == [
        'SIGINT the driver', 'SIGKILL the learner', 'NaN on sensors/raw']
    reliability.write_table()
    assert ('Written at commit `def5678` (working tree dirty); rows measured: 2 at commit '
            '`abc1234` (working tree clean), 1 at commit `def5678` (working tree dirty).'
            ) in reliability.TABLE.read_text().splitlines()
    # SKIN_RELIABILITY_RESET starts from none, not from the table.
    reliability.reset_rows()
    reliability.write_rows()
    assert [r.fault for r in reliability.read_rows()] == ['NaN on sensors/raw']


def test_writing_the_table_without_rows_says_so(rows):
    with pytest.raises(FileNotFoundError, match='no rows; run the reliability tests first'):
        reliability.write_table()
    assert not reliability.TABLE.exists()
