"""Planning a stiffness learning goal: its steps and its settle timeout (2019 §V-B)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.defaults import LEARNING_PRESSURES
from skin_model.pressures import Pressures
from skin_model.units import PSI
from skin_model.validation import positive

ACTUATORS = (1, 2, 3, 4)
#: Default longest wait for one step to settle (s).
DEFAULT_SETTLE_TIMEOUT = 3.0
#: Longest settle timeout a goal may ask for (s): beyond it a step is surely stuck.
MAX_SETTLE_TIMEOUT = 60.0


class GoalError(ValueError):
    """A learning goal that must be refused; the message names the field and the unit."""


@dataclass(frozen=True)
class Step:
    index: int  # 1-based
    actuator: int  # 1..4, 2019 numbering
    pressure: float  # Pa, commanded gauge pressure

    @property
    def command(self) -> Pressures:
        """The command for this step: this pressure on this actuator alone, the others vented."""
        values = [0.0, 0.0, 0.0, 0.0]
        values[self.actuator - 1] = self.pressure
        return values[0], values[1], values[2], values[3]


def plan_steps(
    actuators: Sequence[int], pressures: Sequence[float], max_pressure: float
) -> tuple[Step, ...]:
    """
    Plan the steps of a goal: each actuator in turn, at each pressure (2019 §V-B).

    Empty ``actuators`` means all four, empty ``pressures`` the paper's 15.0, 18.5, 22.0 psi.
    Raises GoalError for an actuator outside 1..4 or repeated, and for a pressure that is not
    finite or outside [0, max_pressure] Pa.
    """
    max_pressure = positive('max_pressure', max_pressure, 'Pa')
    chosen = list(actuators) if len(actuators) else list(ACTUATORS)
    for index, actuator in enumerate(chosen):
        if isinstance(actuator, bool) or int(actuator) != actuator or actuator not in ACTUATORS:
            raise GoalError(f'actuators[{index}] = {actuator!r}: actuators are numbered 1..4')
    if len(set(chosen)) != len(chosen):
        raise GoalError(f'actuators {list(chosen)} name an actuator twice')
    levels = list(pressures) if len(pressures) else list(LEARNING_PRESSURES)
    for index, pressure in enumerate(levels):
        if not isinstance(pressure, int | float) or not math.isfinite(pressure):
            raise GoalError(
                f'pressures[{index}] = {pressure!r} must be a finite gauge pressure (Pa)'
            )
        if not 0.0 <= pressure <= max_pressure:
            raise GoalError(
                f'pressures[{index}] = {pressure:g} Pa ({pressure / PSI:.1f} psi) is outside '
                f'[0, {max_pressure:g}] Pa (max_pressure {max_pressure / PSI:.1f} psi)'
            )
    steps: list[Step] = []
    for actuator in chosen:
        for pressure in levels:
            steps.append(Step(len(steps) + 1, int(actuator), float(pressure)))
    return tuple(steps)


def settle_timeout(requested: float, default: float = DEFAULT_SETTLE_TIMEOUT) -> float:
    """Return a goal's settle timeout (s): 0 picks ``default``; negative, NaN or huge fail."""
    if not isinstance(requested, int | float) or not math.isfinite(requested):
        raise GoalError(f'settle_timeout = {requested!r} must be a finite duration (s)')
    if requested < 0.0 or requested > MAX_SETTLE_TIMEOUT:
        raise GoalError(
            f'settle_timeout = {requested:g} s is outside [0, {MAX_SETTLE_TIMEOUT:g}] s '
            '(0 = the default)'
        )
    return float(requested) if requested > 0.0 else default
