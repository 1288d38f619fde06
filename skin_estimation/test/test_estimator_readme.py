"""The figures the estimator's README states are the ones the code computes."""

from pathlib import Path
import re

import pytest

from skin_model import defaults
from skin_model.estimation import SegmentEstimator
from skin_model.geometry import RestGeometry

README = Path(__file__).resolve().parent.parent / 'README.md'


def default_estimator():
    segment = defaults.default_segment()
    estimator = SegmentEstimator(segment.skin, segment.curvature_offset)
    estimator.geometry = RestGeometry(segment.radius, segment.length, (segment.length,) * 4)
    return estimator


def stated(pattern):
    match = re.search(pattern, ' '.join(README.read_text().split()))
    assert match, f'{pattern!r} not in {README}'
    return float(match.group(1))


def test_the_smallest_bend_an_axis_shows_is_the_one_the_code_computes():
    estimator = default_estimator()
    smallest = estimator.smallest_bend
    # offset + stretch threshold / r: 0.4 1/m + 0.0015 / 17.5 mm.
    assert smallest == pytest.approx(0.4 + 0.0015 / 0.0175, rel=1e-9)
    assert stated(r'smallest_bend_per_m`: ([\d.]+) 1/m on the default skin and segment') == \
        pytest.approx(smallest, abs=0.005)


def test_the_default_offset_is_the_one_the_code_derives():
    assert stated(r'= ([\d.]+) 1/m for the default skin and segment') == \
        pytest.approx(default_estimator().curvature_offset, abs=0.005)
