"""The reliability table's own mechanics: rows asserted, merged by test, read back."""

import math

import pytest

from skin_testing import reliability


def test_rows_are_asserted_merged_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setattr(reliability, 'TABLE', tmp_path / 'reliability.md')
    monkeypatch.setattr(reliability, '_COLLECTED', [])
    first = reliability.Reliability('test/test_a.py::test_one')
    first.row('process', 'SIGKILL the controller', 'vented', 0.31, 's', 0.6)
    with pytest.raises(AssertionError, match='against the bound 0.6 s'):
        first.row('process', 'SIGKILL the estimator', 'vented late', 0.9, 's', 0.6)
    reliability.Reliability('test/test_b.py::test_two').row('input', 'NaN on pressure/command',
                                                            'refused', ok=True, seed=3)
    reliability.write_table()
    rows = reliability._read_rows()
    assert [(r.test, r.passed) for r in rows] == [('test/test_a.py::test_one', True),
                                                 ('test/test_a.py::test_one', False),
                                                 ('test/test_b.py::test_two', True)]
    text = (tmp_path / 'reliability.md').read_text()
    assert '| process | SIGKILL the estimator | vented late **MISSED** | 0.9 s | 0.6 s |' in text
    # A later run of test_a alone replaces its rows and keeps test_b's.
    monkeypatch.setattr(reliability, '_COLLECTED', [])
    reliability.Reliability('test/test_a.py::test_one').row('process', 'SIGKILL the driver',
                                                            'twin vented', 0.2, 's', 0.6)
    reliability.write_table()
    assert [r.fault for r in reliability._read_rows()] == ['NaN on pressure/command',
                                                          'SIGKILL the driver']
    assert math.isnan(reliability._read_rows()[0].figure)
