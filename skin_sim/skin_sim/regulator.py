"""The lab's addressable regulator: bang-bang valves around a set point (docs/design.md §5)."""

from __future__ import annotations

from collections.abc import Callable
import math

from skin_model.units import PSI
from skin_model.validation import finite, non_negative

#: ASDX 030PG: 0-30 psi gauge over 10-90 % of the 5 V supply, read by a 10-bit ADC.
SENSOR_FULL_SCALE = 30.0 * PSI  # Pa
ADC_MAX = 1023
ADC_LOW = 0.1  # fraction of the supply at 0 Pa
ADC_SPAN = 0.8  # fraction of the supply over the full scale
#: One 10-bit ADC count in Pa (252.7 Pa, 0.037 psi).
ADC_STEP = SENSOR_FULL_SCALE / (ADC_SPAN * ADC_MAX)
#: The set point register holds the 10-bit reading >> 2; its unit is four ADC counts.
SETPOINT_UNIT = 4.0 * ADC_STEP  # Pa
#: Firmware default half band: 10 set point units (1.47 psi), a 2.94 psi band.
DEFAULT_HALF_BAND = 10.0 * SETPOINT_UNIT  # Pa
#: Lab supply: 30 psi gauge.
SUPPLY_PRESSURE = 206843.0  # Pa
#: First-order time constants of filling (towards the supply) and venting (towards atmosphere)
#: through the regulator's solenoid valves into a McKibben bladder and its tubing: 0 -> 22 psi
#: takes 1.32 fill_time from a 30 psi supply, 0.26 s; 22 -> 0 psi vents in about 0.8 s.
FILL_TIME = 0.20  # s
VENT_TIME = 0.10  # s
#: The pressures the sensor's 10-bit codes 0 and 1023 stand for: the span of a set point
#: register. A set point below 0 Pa (codes under the 102 of atmosphere) is legal firmware state:
#: the regulator then vents for good.
SENSOR_MIN = -ADC_LOW / ADC_SPAN * SENSOR_FULL_SCALE  # Pa, -3.75 psi
SENSOR_MAX = (1.0 - ADC_LOW) / ADC_SPAN * SENSOR_FULL_SCALE  # Pa, 33.75 psi
#: Below this gauge pressure (Pa) a venting actuator is at atmosphere: it ends the exponential.
ATMOSPHERE_TOLERANCE = 1e-3

AUTOMATIC = 0
MANUAL = 1
#: Regulator.advance results.
UNCHANGED = 0
CHANGED = 1
CROSSED = 2
FILL_VALVE = 0x1
VENT_VALVE = 0x2


def adc_level(pressure: float) -> float:
    """Unrounded ADC level of a gauge ``pressure`` (Pa): 1023 (0.1 + 0.8 p / 30 psi)."""
    return ADC_MAX * (ADC_LOW + ADC_SPAN * pressure / SENSOR_FULL_SCALE)


def adc_from_pressure(pressure: float) -> int:
    """10-bit reading of the ASDX 030PG at gauge ``pressure`` (Pa), rounded and clipped."""
    level = adc_level(pressure)
    if not level > 0.0:  # also catches NaN: an unpowered reading
        return 0
    return min(ADC_MAX, int(level + 0.5))


def pressure_from_adc(adc: int) -> float:
    """Gauge pressure (Pa) a 10-bit reading stands for; 102 (the 0 Pa reading) gives -76 Pa."""
    return (adc / ADC_MAX - ADC_LOW) / ADC_SPAN * SENSOR_FULL_SCALE


class Regulator:
    """
    One regulator's firmware-level state and its actuator's true pressure.

    In automatic mode the firmware decides on the quantised 10-bit reading: it starts filling below
    setpoint - half_band and stops at the set point, starts venting above setpoint + half_band
    and stops at the set point. In manual mode the valves follow ``manual_valves`` (bit 0 fill,
    bit 1 vent). Filling is a first-order approach to the supply pressure, venting to atmosphere;
    an injected leak drains at a constant rate. The plant steps it; users read and write the
    registers' physical values.
    """

    __slots__ = (
        '_setpoint',
        '_half_band',
        '_mode',
        '_manual',
        '_pressure',
        '_filling',
        '_venting',
        '_stuck',
        '_leak',
        '_supply',
        '_dt',
        '_e_fill',
        '_e_vent',
        '_e_both',
        '_k_fill',
        '_k_vent',
        '_fill_start',
        '_fill_hold',
        '_vent_start',
        '_vent_hold',
        '_target',
        '_decay',
        '_drop',
        '_on_change',
        '_reported',
        'slot',
    )

    def __init__(
        self,
        supply_pressure: float,
        dt: float,
        fill_time: float = FILL_TIME,
        vent_time: float = VENT_TIME,
        on_change: Callable[[Regulator], None] | None = None,
        slot: int = 0,
    ) -> None:
        self._supply = finite('supply_pressure', supply_pressure, 'Pa')
        self._dt = dt
        self._k_fill = 1.0 / fill_time
        self._k_vent = 1.0 / vent_time
        self._e_fill = math.exp(-dt * self._k_fill)
        self._e_vent = math.exp(-dt * self._k_vent)
        self._e_both = math.exp(-dt * (self._k_fill + self._k_vent))
        self._setpoint = 0.0
        self._half_band = DEFAULT_HALF_BAND
        self._mode = AUTOMATIC
        self._manual = 0
        self._pressure = 0.0
        self._filling = False
        self._venting = False
        self._stuck = False
        self._leak = 0.0
        self._on_change = on_change
        self.slot = slot  # the plant's index of this actuator, 4 * segment + actuator
        self._target = 0.0
        self._decay = 1.0
        self._drop = 0.0
        self._reported = (math.nan, 0.0)  # (pressure, what the sensor reports at it)
        self._thresholds()
        self._flow()

    # -- registers -------------------------------------------------------------------------

    @property
    def setpoint(self) -> float:
        """Set point, Pa gauge; the register's range, [SENSOR_MIN, SENSOR_MAX]."""
        return self._setpoint

    @setpoint.setter
    def setpoint(self, value: float) -> None:
        value = finite('setpoint', value, 'Pa')
        if not SENSOR_MIN <= value <= SENSOR_MAX:
            raise ValueError(
                f'setpoint must lie in [{SENSOR_MIN:.0f}, {SENSOR_MAX:.0f}] Pa (the sensor '
                f'range), got {value:g}'
            )
        if value != self._setpoint:
            self._setpoint = value
            self._thresholds()
            self._changed()

    @property
    def half_band(self) -> float:
        """Half width of the dead band around the set point, Pa."""
        return self._half_band

    @half_band.setter
    def half_band(self, value: float) -> None:
        value = non_negative('half_band', value, 'Pa')
        if value != self._half_band:
            self._half_band = value
            self._thresholds()
            self._changed()

    @property
    def mode(self) -> int:
        """0 = automatic bang-bang regulation, 1 = manual valves."""
        return self._mode

    @mode.setter
    def mode(self, value: int) -> None:
        if value not in (AUTOMATIC, MANUAL) or isinstance(value, bool):
            raise ValueError(f'mode must be 0 (automatic) or 1 (manual), got {value!r}')
        if value != self._mode:
            self._mode = value
            self._changed()

    @property
    def manual_valves(self) -> int:
        """Valves in manual mode: bit 0 fill, bit 1 vent."""
        return self._manual

    @manual_valves.setter
    def manual_valves(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 3:
            raise ValueError(f'manual_valves must be an integer in [0, 3], got {value!r}')
        if value != self._manual:
            self._manual = value
            self._changed()

    @property
    def pressure(self) -> float:
        """True gauge pressure in the actuator, Pa."""
        return self._pressure

    @property
    def valves(self) -> int:
        """Valves open now: bit 0 fill, bit 1 vent."""
        return (FILL_VALVE if self._filling else 0) | (VENT_VALVE if self._venting else 0)

    @property
    def stuck(self) -> bool:
        return self._stuck

    @property
    def leak_rate(self) -> float:
        """Injected leak, Pa/s."""
        return self._leak

    def sensor_adc(self) -> int:
        """10-bit ASDX 030PG reading: round(1023 (0.1 + 0.8 p / 30 psi)), clipped to 0..1023."""
        return adc_from_pressure(self._pressure)

    def measured_pressure(self) -> float:
        """Return what the regulator's sensor reports, Pa (quantised to 252.7 Pa)."""
        pressure, reported = self._reported
        if pressure != self._pressure:  # a held pressure is read at every driver cycle
            reported = pressure_from_adc(adc_from_pressure(self._pressure))
            self._reported = (self._pressure, reported)
        return reported

    # -- plant side ------------------------------------------------------------------------

    def vent(self) -> None:
        """Command 0 Pa in automatic mode and open the vent valve now (unless stuck)."""
        self._mode = AUTOMATIC
        self._setpoint = 0.0
        self._thresholds()
        if not self._stuck:
            self._filling = False
            self._venting = self._pressure > 0.0
            self._flow()
        self._changed()

    def set_fault(self, stuck: bool | None = None, leak: float | None = None) -> None:
        """Freeze or free the valves, set the leak rate (Pa/s); the plant's fault injection."""
        if stuck is not None:
            self._stuck = stuck
        if leak is not None:
            self._leak = non_negative('rate', leak, 'Pa/s')
            self._flow()
        self._changed()

    def _changed(self) -> None:
        if self._on_change is not None:
            self._on_change(self)

    def _thresholds(self) -> None:
        # The firmware compares its rounded 10-bit code with set point +- half band: fill starts
        # at code < level(sp - hb) and holds while code < level(sp); venting starts at code >
        # level(sp + hb) and holds while code > level(sp). A code is round(level), so code < t
        # exactly when level < ceil(t) - 1/2, and code > t when level >= floor(t) + 1/2: the
        # same decisions on the quantised reading, without rounding at every step.
        def below(t: float) -> float:
            return math.ceil(t) - 0.5

        def above(t: float) -> float:
            return math.floor(t) + 0.5 if t < ADC_MAX else math.inf  # code <= 1023

        self._fill_start = below(adc_level(self._setpoint - self._half_band))
        self._fill_hold = below(adc_level(self._setpoint))
        self._vent_start = above(adc_level(self._setpoint + self._half_band))
        self._vent_hold = above(adc_level(self._setpoint))

    def _flow(self) -> None:
        # Exact solution of p' = fill (supply - p) / tau_f - vent p / tau_v - leak over one step,
        # p+ = target + (p - target) decay - drop, cached for the current valves and leak.
        leak = self._leak
        if self._filling and self._venting:
            k = self._k_fill + self._k_vent
            self._target, self._decay, self._drop = (
                (self._supply * self._k_fill - leak) / k,
                self._e_both,
                0.0,
            )
        elif self._filling:
            self._target, self._decay, self._drop = (
                self._supply - leak / self._k_fill,
                self._e_fill,
                0.0,
            )
        elif self._venting:
            self._target, self._decay, self._drop = -leak / self._k_vent, self._e_vent, 0.0
        else:
            self._target, self._decay, self._drop = 0.0, 1.0, leak * self._dt

    def advance(self) -> int:
        """
        Decide the valves on the current reading, then integrate the pressure over one step.

        Returns UNCHANGED when neither pressure nor valves changed, so the plant can stop stepping
        this regulator until one of its inputs changes (an exact fixed point, not an estimate);
        CHANGED otherwise, or CROSSED when the pressure also left or reached 0 Pa.
        """
        p = self._pressure
        changed = UNCHANGED
        if not self._stuck:
            if self._mode == MANUAL:
                filling = bool(self._manual & FILL_VALVE)
                venting = bool(self._manual & VENT_VALVE)
            else:
                # adc_level, inlined: this runs every physics step while air moves.
                level = ADC_MAX * (ADC_LOW + ADC_SPAN * p / SENSOR_FULL_SCALE)
                filling = level < (self._fill_hold if self._filling else self._fill_start)
                venting = level >= (self._vent_hold if self._venting else self._vent_start)
            if filling is not self._filling or venting is not self._venting:
                self._filling = filling
                self._venting = venting
                self._flow()
                changed = CHANGED
        target = self._target
        new = target + (p - target) * self._decay - self._drop
        if new < ATMOSPHERE_TOLERANCE:
            new = 0.0  # a leak or vent stops at atmospheric pressure
        if new != p:
            self._pressure = new
            return CROSSED if new == 0.0 or p == 0.0 else CHANGED
        return changed
