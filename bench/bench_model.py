"""
Time the skin_model hot paths; each must stay under 20 us per call (issue 2, Performance).

Run as a plain script (``python bench/bench_model.py``; ``make bench`` runs it through
bench/run.py). It times the working tree's skin_model sources, best of several repeats of many
calls each, reports one figure per path (bench/figures.py) and exits 1 if any of the three
required paths (curvature from six counts, feedforward for one segment, one PD step) misses the
target. Reference figures (the filter alone, and the estimator's whole per-sample pipeline) are
reported without a target.
"""

from __future__ import annotations

from collections.abc import Callable
import sys
import timeit

from figures import exit_status, report

from skin_model import control, defaults, kinematics
from skin_model.estimation import SegmentEstimator
from skin_model.filters import ExponentialFilter
from skin_model.geometry import RestGeometry

TARGET_US = 20.0
REPEATS = 7


def best_us_per_call(function: Callable[[], object]) -> float:
    """Best per-call time in microseconds over REPEATS runs of at least 0.2 s each."""
    timer = timeit.Timer(function)
    number, _ = timer.autorange()
    number = max(number, 10_000)
    return min(timer.repeat(repeat=REPEATS, number=number)) / number * 1e6


def curvature_from_counts_path() -> Callable[[], object]:
    """Six raw counts -> lengths -> validity -> curvature (2019 Eq 1, 2018 Eqs 1-2) -> offset."""
    segment = defaults.default_segment()
    skin = segment.skin
    sensors = skin.sensors
    rest = (segment.length,) * 4
    sensor_radius = segment.radius + skin.sensor_standoff
    offset = segment.offset_at(segment.radius, segment.length)
    # A bend of (2, -1) 1/m on the default segment, and its horizontal sensors at rest.
    vertical = kinematics.line_lengths(2.0, -1.0, segment.length, sensor_radius)
    horizontal = (0.0825, 0.0825)
    counts = [c.counts(length) for c, length in zip(sensors, vertical + horizontal, strict=True)]

    def run() -> tuple[float, float]:
        lengths = [c.length(x) for c, x in zip(sensors, counts, strict=True)]
        valid = [c.in_range(length) for c, length in zip(sensors, lengths, strict=True)]
        estimate = kinematics.estimate_curvature(lengths[:4], rest, sensor_radius, valid[:4])
        return kinematics.apply_curvature_offset(estimate.kappa_x, estimate.kappa_y, offset)

    kx, ky = run()
    # Per axis the offset adds to each measured bend's magnitude (2018 Eq 5, per axis).
    assert abs(kx - (2.0 + offset)) < 1e-9 and abs(ky + (1.0 + offset)) < 1e-9, (kx, ky)
    return run


def feedforward_path() -> Callable[[], object]:
    """Feedforward pressures of one segment (2019 Eqs 5-7) at the learned 65 kN mm^2."""
    segment = defaults.default_segment()
    surfaces = segment.skin.actuators
    stiffness = defaults.LEARNED_STIFFNESS['dragon_skin_10_slow'][0]

    def run() -> control.Pressures:
        return control.feedforward_pressures(
            2.0, -1.0, stiffness, segment.radius, segment.length, surfaces
        )

    run()
    return run


def pd_step_path() -> Callable[[], object]:
    """One incremental PD period (2019 Eq 8) with feedforward base pressures."""
    pd = control.IncrementalPD()
    base = feedforward_path()()

    def run() -> control.Pressures:
        return pd.step((2.0, -1.0), (1.8, -0.9), 0.1, base=base)

    run()
    return run


def filter_path() -> Callable[[], object]:
    """The exponential filter of 2019 §III-B on the six sensor lengths (not a required path)."""
    smoothers = [ExponentialFilter() for _ in range(6)]
    sample = [0.1035, 0.1017, 0.0965, 0.0983, 0.0825, 0.0826]

    def run() -> list[float]:
        return [f.smooth(v) for f, v in zip(smoothers, sample, strict=True)]

    run()
    return run


def estimator_path() -> Callable[[], object]:
    """SegmentEstimator.update: sanity, filter, curvature and offset of one raw sample."""
    segment = defaults.default_segment()
    skin = segment.skin
    estimator = SegmentEstimator(skin, segment.curvature_offset)
    estimator.geometry = RestGeometry(
        radius=segment.radius, length=segment.length, rest_lengths=(segment.length,) * 4
    )
    vertical = kinematics.line_lengths(2.0, -1.0, segment.length, segment.radius)
    counts = [c.counts(x) for c, x in zip(skin.sensors, vertical + (0.0825, 0.0825), strict=True)]
    clock = [0.0]

    def run() -> object:
        clock[0] += 0.1  # 10 Hz stamps: never stale
        return estimator.update(counts, clock[0])

    assert run().curvature is not None
    return run


#: (name, builder, required): only required paths set the exit status.
PATHS = (
    ('model.curvature_from_counts', curvature_from_counts_path, True),
    ('model.feedforward_pressures', feedforward_path, True),
    ('model.IncrementalPD.step', pd_step_path, True),
    ('model.ExponentialFilter.smooth x6', filter_path, False),
    ('model.SegmentEstimator.update', estimator_path, False),
)


def main() -> int:
    for name, build, required in PATHS:
        microseconds = best_us_per_call(build())
        if required:
            report(name, microseconds, 'us/call', TARGET_US, strict=True)
        else:
            report(name, microseconds, 'us/call', detail='reference: the target is for the '
                   'three required paths')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
