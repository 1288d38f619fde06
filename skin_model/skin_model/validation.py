"""Argument checks that name the argument and its unit, so bad input fails loudly and early."""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def finite(name: str, value: float, unit: str) -> float:
    """Return ``value`` as a float, or raise ValueError naming ``name`` if it is not finite."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number in {unit}, got {value!r}') from None
    if not math.isfinite(number):
        raise ValueError(f'{name} must be finite (in {unit}), got {number}')
    return number


def positive(name: str, value: float, unit: str) -> float:
    """Return ``value`` if it is finite and > 0, else raise ValueError naming ``name``."""
    number = finite(name, value, unit)
    if number <= 0.0:
        raise ValueError(f'{name} must be > 0 {unit}, got {number}')
    return number


def non_negative(name: str, value: float, unit: str) -> float:
    """Return ``value`` if it is finite and >= 0, else raise ValueError naming ``name``."""
    number = finite(name, value, unit)
    if number < 0.0:
        raise ValueError(f'{name} must be >= 0 {unit}, got {number}')
    return number


def in_range(name: str, value: float, low: float, high: float, unit: str) -> float:
    """Return ``value`` if it is finite and in ``[low, high]``, else raise ValueError."""
    number = finite(name, value, unit)
    if not low <= number <= high:
        raise ValueError(f'{name} must lie in [{low:g}, {high:g}] {unit}, got {number:g}')
    return number


def vector(
    name: str, values: Sequence[float] | FloatArray, size: int, unit: str
) -> tuple[float, ...]:
    """Return ``values`` as a tuple of ``size`` finite floats, else raise ValueError naming it."""
    try:
        items = tuple(map(float, values))
    except (TypeError, ValueError):
        raise ValueError(
            f'{name} must be a sequence of {size} numbers in {unit}, got {values!r}'
        ) from None
    if len(items) != size:
        raise ValueError(f'{name} must have {size} values in {unit}, got {len(items)}')
    if not all(map(math.isfinite, items)):
        for index, item in enumerate(items):
            if not math.isfinite(item):
                raise ValueError(f'{name}[{index}] must be finite (in {unit}), got {item}')
    return items


def array(
    name: str, values: Sequence[float] | FloatArray, unit: str, min_size: int = 1
) -> FloatArray:
    """Return ``values`` as a 1-D float array of at least ``min_size`` finite entries."""
    try:
        result = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be numbers in {unit}, got {values!r}') from None
    if result.ndim != 1:
        raise ValueError(f'{name} must be one-dimensional (in {unit}), got shape {result.shape}')
    if result.size < min_size:
        raise ValueError(f'{name} needs at least {min_size} values in {unit}, got {result.size}')
    if not np.all(np.isfinite(result)):
        raise ValueError(f'{name} must be finite (in {unit})')
    return result
