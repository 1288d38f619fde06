"""Four actuator gauge pressures of one segment: the type, the vented state and the one clamp."""

from __future__ import annotations

from collections.abc import Sequence
import math

#: Four gauge pressures in Pa, actuators 1..4 of one segment (2019 numbering).
Pressures = tuple[float, float, float, float]
VENTED: Pressures = (0.0, 0.0, 0.0, 0.0)


def clamp_pressures(pressures: Sequence[float], max_pressure: float) -> Pressures:
    """
    Bound each pressure to [0, max_pressure] Pa; NaN becomes 0 (vented), never passed on.

    The last line of defence wherever a set point leaves for an actuator: even a held command is
    re-bounded with it on every cycle.
    """
    if len(pressures) != 4:
        raise ValueError(f'pressures must have 4 values in Pa, got {len(pressures)}')
    if not (math.isfinite(max_pressure) and max_pressure > 0.0):
        raise ValueError(f'max_pressure must be a finite number > 0 Pa, got {max_pressure}')
    out = [min(max(float(p), 0.0), max_pressure) if math.isfinite(p) else 0.0 for p in pressures]
    return out[0], out[1], out[2], out[3]
