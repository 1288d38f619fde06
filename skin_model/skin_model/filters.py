"""Exponential smoothing of sensor readings: s_f = a s_r + (1 - a) s_f,prev (2019 §III-B)."""

from __future__ import annotations

from collections.abc import Sequence
import math

from skin_model.validation import in_range

#: The paper's decay rate.
DEFAULT_ALPHA = 0.8


class ExponentialFilter:
    """Per-channel exponential filter; the first sample (and the first after reset) passes."""

    def __init__(self, alpha: float = DEFAULT_ALPHA) -> None:
        self.alpha = in_range('alpha', alpha, 0.0, 1.0, '(unitless)')
        if self.alpha == 0.0:
            raise ValueError('alpha must be > 0 (unitless): 0 would never take a new sample')
        self._state: list[float] | None = None

    def reset(self) -> None:
        self._state = None

    def update(self, values: Sequence[float]) -> list[float]:
        """Filter one sample of every channel. Non-finite values are refused, not smoothed in."""
        for index, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f'values[{index}] must be finite, got {value}')
        state = self._state
        if state is None or len(state) != len(values):
            state = [float(v) for v in values]
        else:
            a, b = self.alpha, 1.0 - self.alpha
            state = [a * float(v) + b * s for v, s in zip(values, state, strict=True)]
        self._state = state
        return list(state)

    def smooth(self, value: float) -> float:
        """
        Filter one sample of a single channel: ``update([value])[0]``, without the lists.

        The estimator's hot path: one filter per sensor, each restarted on its own.
        """
        if not math.isfinite(value):
            raise ValueError(f'values[0] must be finite, got {value}')
        state = self._state
        if state is None or len(state) != 1:
            self._state = [float(value)]
            return float(value)
        smoothed = self.alpha * float(value) + (1.0 - self.alpha) * state[0]
        state[0] = smoothed
        return smoothed
