"""Exponential smoothing of sensor readings: s_f = a s_r + (1 - a) s_f,prev (2019 §III-B)."""

from __future__ import annotations

import math

from skin_model.validation import in_range

#: The paper's decay rate.
DEFAULT_ALPHA = 0.8


class ExponentialFilter:
    """
    One channel's exponential filter; the first sample (and the first after reset) passes.

    The estimator keeps one per sensor, each restarted on its own when its sensor fails.
    """

    # Six per segment, each called on every sample: slots keep the attribute loads cheap.
    __slots__ = ('_alpha', '_keep', '_state')

    def __init__(self, alpha: float = DEFAULT_ALPHA) -> None:
        self._alpha = in_range('alpha', alpha, 0.0, 1.0, '(unitless)')
        if self._alpha == 0.0:
            raise ValueError('alpha must be > 0 (unitless): 0 would never take a new sample')
        self._keep = 1.0 - self._alpha
        self._state: float | None = None

    @property
    def alpha(self) -> float:
        """The decay rate a (unitless); fixed: a new rate is a new filter."""
        return self._alpha

    def reset(self) -> None:
        self._state = None

    def smooth(self, value: float) -> float:
        """Filter one sample. A non-finite one is refused (ValueError), not smoothed in."""
        if not math.isfinite(value):
            raise ValueError(f'value must be finite, got {value}')
        state = self._state
        smoothed = float(value) if state is None else (
            self._alpha * float(value) + self._keep * state)
        self._state = smoothed
        return smoothed
