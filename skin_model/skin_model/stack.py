"""
The tip of a stack of constant-curvature segments, and the curvatures that put it on a target.

2019 §VI names "higher-level controllers that wrap around individual segment controllers to
control aspects of the system such as end-point position" as future work. Forward: each segment
bends at (kappa_x, kappa_y) over its length, composed base first (kinematics.segment_transform).
Inverse: a bounded least-squares fit of every segment's curvature to a target point, each within
the rectangle its actuators can hold (control.reachable_set), started from the current state: its
steps are the least that reduce the error, so where many curvatures reach the target (a
two-segment stack has four for three coordinates) the one near the current state is taken. Where
the bounds stop that fit short of a reachable target, it starts again from fixed points of the
box. A target outside the reachable workspace gives the nearest reachable point, and says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from skin_model.kinematics import segment_rotation_translation
from skin_model.validation import FloatArray, positive, vector

#: Step of the forward differences of the Jacobian, 1/m.
JACOBIAN_STEP = 1e-7
#: A target the solution reaches within this is reachable, m.
REACH_TOLERANCE = 1e-4


def _tip(x: Sequence[float], lengths: Sequence[float]) -> tuple[float, float, float]:
    """Return the tip for curvatures x = (kx0, ky0, kx1, ...): unchecked floats, the hot path."""
    r: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    px = py = pz = 0.0
    for index, length in enumerate(lengths):
        local, (tx, ty, tz) = segment_rotation_translation(x[2 * index], x[2 * index + 1], length)
        px += r[0] * tx + r[1] * ty + r[2] * tz
        py += r[3] * tx + r[4] * ty + r[5] * tz
        pz += r[6] * tx + r[7] * ty + r[8] * tz
        r = tuple([r[3 * i] * local[j] + r[3 * i + 1] * local[3 + j] + r[3 * i + 2] * local[6 + j]
                   for i in range(3) for j in range(3)])
    return px, py, pz


def tip_position(
    curvatures: Sequence[Sequence[float]] | FloatArray, lengths: Sequence[float]
) -> FloatArray:
    """Return the stack's tip in its base frame, m: segments composed base first."""
    if len(curvatures) != len(lengths) or not len(lengths):
        raise ValueError(f'curvatures and lengths must have one entry per segment, got '
                         f'{len(curvatures)} and {len(lengths)}')
    x = [v for i, c in enumerate(curvatures) for v in vector(f'curvatures[{i}]', c, 2, '1/m')]
    checked = [positive(f'lengths[{i}]', length, 'm') for i, length in enumerate(lengths)]
    return np.array(_tip(x, checked))


@dataclass(frozen=True)
class Bounds:
    """What one segment reaches: kappa_x in [x_low, x_high], kappa_y in [y_low, y_high], 1/m."""

    x_low: float
    x_high: float
    y_low: float
    y_high: float

    def __post_init__(self) -> None:
        if not (self.x_low <= 0.0 <= self.x_high and self.y_low <= 0.0 <= self.y_high):
            raise ValueError('bounds must contain the straight segment (0, 0) 1/m')


@dataclass(frozen=True)
class TipSolution:
    curvatures: tuple[tuple[float, float], ...]  # 1/m per segment, base first
    tip: tuple[float, float, float]  # m, where they put the tip
    distance: float  # m, from the target to that tip
    reachable: bool  # the target is reached (within REACH_TOLERANCE)


def solve_tip(
    target: Sequence[float],
    lengths: Sequence[float],
    bounds: Sequence[Bounds],
    current: Sequence[Sequence[float]] | None = None,
) -> TipSolution:
    """
    Find the curvatures, within ``bounds``, whose tip is nearest ``target`` (m, base frame).

    ``current`` (the stack's curvatures now, 1/m) starts the fit and breaks ties; it defaults to
    straight. Raises ValueError, naming the argument and its unit, for bad input.
    """
    goal = np.array(vector('target', target, 3, 'm'))
    count = len(lengths)
    if len(bounds) != count or count == 0:
        raise ValueError(f'bounds must have one entry per segment ({count}), got {len(bounds)}')
    for index, length in enumerate(lengths):
        positive(f'lengths[{index}]', length, 'm')
    low = np.array([v for b in bounds for v in (b.x_low, b.y_low)])
    high = np.array([v for b in bounds for v in (b.x_high, b.y_high)])
    start = np.zeros(2 * count) if current is None else np.array(
        [v for i, c in enumerate(current) for v in vector(f'current[{i}]', c, 2, '1/m')])
    if start.shape != (2 * count,):
        raise ValueError(f'current must have one (kappa_x, kappa_y) per segment ({count})')
    start = np.clip(start, low, high)
    # A bound that is exactly 0 (an actuator that cannot pull) pins that coordinate.
    open_low = np.where(high - low > 0.0, low, low - 1e-12)
    open_high = np.where(high - low > 0.0, high, high + 1e-12)
    lengths_list = [float(v) for v in lengths]

    def tip_error(x: FloatArray) -> FloatArray:
        tip = _tip(x.tolist(), lengths_list)
        return np.array([tip[0] - goal[0], tip[1] - goal[1], tip[2] - goal[2]])

    def jacobian(x: FloatArray) -> FloatArray:
        # Forward differences of the lean forward map: cheaper than scipy's own, as exact.
        base = np.array(_tip(x.tolist(), lengths_list))
        columns = []
        for index in range(x.size):
            moved = x.copy()
            moved[index] += JACOBIAN_STEP
            columns.append((np.array(_tip(moved.tolist(), lengths_list)) - base) / JACOBIAN_STEP)
        return np.column_stack(columns)

    def fit(first: FloatArray) -> FloatArray:
        result = optimize.least_squares(tip_error, first, jac=jacobian,
                                        bounds=(open_low, open_high), method='dogbox',
                                        xtol=1e-12, ftol=1e-15, gtol=1e-15, max_nfev=100)
        return np.asarray(np.clip(result.x, low, high))

    def distance_of(x: FloatArray) -> float:
        return float(np.linalg.norm(tip_error(x)))

    # From the current state each step is the least one that reduces the error (the problem has
    # more curvatures than coordinates): the fit reached is the one near where it started.
    best = fit(start)
    if distance_of(best) > REACH_TOLERANCE:
        # The bounds stopped it short: again from the centre and the halfway points of the box,
        # keeping what reaches the target nearest the current state, else what comes nearest.
        centre = 0.5 * (low + high)
        starts = [centre, *(np.where(np.arange(low.size) == i, 0.5 * (c + b), centre)
                            for i in range(low.size) for b, c in ((low[i], centre[i]),
                                                                  (high[i], centre[i])))]
        for other in starts:
            candidate = fit(other)
            reached, was = distance_of(candidate), distance_of(best)
            if (reached <= REACH_TOLERANCE and (was > REACH_TOLERANCE or np.linalg.norm(
                    candidate - start) < np.linalg.norm(best - start))) or (
                    was > REACH_TOLERANCE and reached < was):
                best = candidate
            if reached <= REACH_TOLERANCE:
                break
    x = best
    tip = _tip(x.tolist(), lengths_list)
    distance = distance_of(x)
    curvatures = tuple((float(x[2 * i]), float(x[2 * i + 1])) for i in range(count))
    return TipSolution(curvatures, tip, distance, distance <= REACH_TOLERANCE)
