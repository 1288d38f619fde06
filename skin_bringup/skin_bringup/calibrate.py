"""
The ``calibrate`` command: a real skin's sensor and actuator fits from testing machine CSVs.

2019 §IV (2018 §III) characterises each part of a skin in a materials testing machine: each
sensor over a length sweep, fitted with IC = a0 l + a1 (skin_model.calibration), and each
actuator over lengths at held pressures, fitted with 2019 Eq 3 (skin_model.actuator). This
command reads those CSVs (skin_bringup.measurements), fits them, prints the residuals beside the
papers' figures, saves a plot of data and fit, and writes the skin file (skin_model.config),
taking everything it did not measure from a template skin.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import dataclasses
from dataclasses import dataclass
import math
import os
from pathlib import Path
import sys
import tempfile

import numpy as np
from numpy.typing import NDArray
import yaml

from skin_bringup.measurements import COUNTS, FORCE, LENGTH, PRESSURE, read_table
from skin_model import defaults
from skin_model.actuator import fit_force_surface, ForceSurface, MIN_FORCE_GAIN, SurfaceFit
from skin_model.calibration import fit_sensor_calibration, SensorCalibration, SensorFit
from skin_model.config import ConfigError, load_skin, skin_to_dict
from skin_model.skin import ACTUATOR_NAMES, SENSOR_NAMES, SkinSpec
from skin_model.units import m_to_mm, pa_to_psi
from skin_model.validation import FloatArray

BoolArray = NDArray[np.bool_]

#: The fewest samples a fit takes: one more than its parameters, so a residual is left.
MIN_SENSOR_SAMPLES = 3
MIN_ACTUATOR_SAMPLES = 6
#: 2018 Table II: every published actuator curve is fitted to under 1 N rms.
PAPER_FORCE_RMS = 1.0  # N
DEFAULT_TEMPLATE = 'paper_2019'


@dataclass(frozen=True)
class SensorResult:
    """One sensor's fit and the samples it came from (all of the file, ``used`` in the fit)."""

    sensor: str
    source: str
    lengths: FloatArray  # m
    counts: FloatArray  # IC
    used: BoolArray
    fit: SensorFit
    columns: tuple[str, str]  # the headers of the length and counts columns
    passed_over: tuple[str, ...]  # headers of the file's other columns


@dataclass(frozen=True)
class ActuatorResult:
    """One actuator's Eq 3 fit and the samples it came from."""

    actuator: str
    source: str
    pressures: FloatArray  # Pa, gauge
    lengths: FloatArray  # m
    forces: FloatArray  # N
    used: BoolArray
    fit: SurfaceFit
    columns: tuple[str, str, str]
    passed_over: tuple[str, ...]

    @property
    def vented(self) -> int:
        """Rows at or below 0 Pa: a vented actuator pulls nothing, Eq 3 is not fitted to them."""
        return int(np.count_nonzero(self.pressures <= 0.0))


def _in_range(values: FloatArray, bounds: tuple[float, float] | None) -> BoolArray:
    if bounds is None:
        return np.ones(values.shape, dtype=np.bool_)
    low, high = bounds
    return (values >= low) & (values <= high)


def _span(bounds: tuple[float, float] | None) -> str:
    if bounds is None:
        return ''
    return f' in [{m_to_mm(bounds[0]):.1f}, {m_to_mm(bounds[1]):.1f}] mm'


def calibrate_sensor(
    path: str | Path,
    sensor: str,
    gauge_length: float,
    linear_range: tuple[float, float] | None = None,
) -> SensorResult:
    """
    Fit IC = a0 l + a1 to a length sweep (2019 §IV-A) of ``sensor`` in ``path``.

    The counts are the column named after the sensor (``v1``, ``v1_IC``) if the file has one (one
    sweep of a whole skin), otherwise the one counts column. Only samples inside
    ``linear_range`` (m) are fitted, and the calibrated range is the span of those samples: the
    fit is not trusted outside it. Raises ConfigError naming the file and the line, column or
    problem.
    """
    if sensor not in SENSOR_NAMES:
        raise ValueError(f'sensor must be one of {", ".join(SENSOR_NAMES)}, got {sensor!r}')
    table = read_table(path)
    lengths = table.column(LENGTH)
    own = COUNTS.named(sensor)
    counts = table.column(own if table.has(own) else COUNTS.named(sensor, *COUNTS.names))
    used = _in_range(lengths.values, linear_range)
    x, y = lengths.values[used], counts.values[used]
    columns = f'columns {lengths.number} ({lengths.header!r}), {counts.number} ({counts.header!r})'
    if x.size < MIN_SENSOR_SAMPLES or np.unique(x).size < 2:
        raise ConfigError(
            table.source, columns,
            f'{x.size} samples at {np.unique(x).size} lengths{_span(linear_range)}: a sensor fit '
            f'takes at least {MIN_SENSOR_SAMPLES} samples at 2 or more lengths')
    if np.cov(x, y)[0, 1] <= 0.0:
        raise ConfigError(table.source, columns, 'the counts do not grow with the length, as a '
                          "capacitive sensor's do: is it the right column?")
    try:
        fit = fit_sensor_calibration(x, y, gauge_length)
    except ValueError as error:
        raise ConfigError(table.source, columns, str(error)) from None
    return SensorResult(sensor, table.source, lengths.values, counts.values, used, fit,
                        (lengths.header, counts.header),
                        tuple(table.passed_over([lengths, counts])))


def calibrate_actuator(
    path: str | Path,
    actuator: str,
    length_range: tuple[float, float] | None = None,
) -> ActuatorResult:
    """
    Fit 2019 Eq 3 to (pressure, length, force) samples of ``actuator`` in ``path``.

    Rows at or below 0 Pa gauge (vented) and rows outside ``length_range`` (m) are not fitted;
    the surface's length range is the span of the fitted samples. Raises ConfigError naming the
    file and the line, column or problem.
    """
    if actuator not in ACTUATOR_NAMES:
        raise ValueError(f'actuator must be one of {", ".join(ACTUATOR_NAMES)}, got {actuator!r}')
    table = read_table(path)
    pressures = table.column(PRESSURE)
    lengths = table.column(LENGTH)
    forces = table.column(FORCE)
    used = (pressures.values > 0.0) & _in_range(lengths.values, length_range)
    count = int(np.count_nonzero(used))
    columns = ', '.join(f'{c.number} ({c.header!r})' for c in (pressures, lengths, forces))
    if count < MIN_ACTUATOR_SAMPLES:
        raise ConfigError(
            table.source, f'columns {columns}',
            f'{count} samples above 0 Pa{_span(length_range)}: a force surface (2019 Eq 3, 5 '
            f'parameters) takes at least {MIN_ACTUATOR_SAMPLES}')
    try:
        fit = fit_force_surface(pressures.values[used], lengths.values[used], forces.values[used])
    except ValueError as error:
        raise ConfigError(table.source, f'columns {columns}', str(error)) from None
    return ActuatorResult(actuator, table.source, pressures.values, lengths.values,
                          forces.values, used, fit,
                          (pressures.header, lengths.header, forces.header),
                          tuple(table.passed_over([pressures, lengths, forces])))


def calibrated_skin(
    template: SkinSpec,
    name: str,
    sensors: Sequence[SensorResult] = (),
    actuators: Sequence[ActuatorResult] = (),
) -> SkinSpec:
    """``template`` named ``name``, with the measured sensors and actuators put in."""
    calibrations = list(template.sensors)
    for sensor in sensors:
        calibrations[SENSOR_NAMES.index(sensor.sensor)] = sensor.fit.calibration
    surfaces = list(template.actuators)
    for actuator in actuators:
        surfaces[ACTUATOR_NAMES.index(actuator.actuator)] = actuator.fit.surface
    return dataclasses.replace(template, name=name, sensors=tuple(calibrations),
                               actuators=tuple(surfaces))


def skin_yaml(skin: SkinSpec, comments: Sequence[str] = ()) -> str:
    """Return the skin file's text: ``comments`` as ``#`` lines above skin_to_dict's mapping."""
    lines = ''.join(f'# {line}\n' if line else '#\n' for line in comments)
    return lines + yaml.safe_dump(skin_to_dict(skin), sort_keys=False)


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all, so a failed write never leaves half a skin file."""
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.', suffix='.tmp')
    try:
        with os.fdopen(handle, 'w') as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


# -- what the command prints ------------------------------------------------------------------

def _paper_force_rms() -> tuple[float, float]:
    """Return the rms residuals (N) the packaged Eq 3 fits leave on the 2018 Table II curves."""
    values = [defaults.actuator_fit(i).rms for i in range(1, 5)]
    return min(values), max(values)


def _paper_table_i_slopes() -> tuple[float, float]:
    """Return the span of 2018 Table I's sensor slopes, IC per % strain."""
    values = [a0 for a0, _ in defaults.TABLE_I.values()]
    return min(values), max(values)


def sensor_report(result: SensorResult, template: SensorCalibration, template_name: str
                  ) -> list[str]:
    """Return the lines the command prints for one sensor fit (mm and IC, labelled)."""
    fit, cal = result.fit, result.fit.calibration
    x, y = result.lengths[result.used], result.counts[result.used]
    length_rms = m_to_mm(float(np.sqrt(np.mean(fit.length_residuals**2))))
    length_max = m_to_mm(float(np.max(np.abs(fit.length_residuals))))
    template_error = np.array([template.length(c) for c in y]) - x
    template_rms = m_to_mm(float(np.sqrt(np.mean(template_error**2))))
    low, high = _paper_table_i_slopes()
    per_percent = cal.a0 * cal.gauge_length / 100.0
    lines = [
        f'{result.sensor} from {result.source} (columns {result.columns[0]!r}, '
        f'{result.columns[1]!r}): {x.size} of {result.lengths.size} samples, '
        f'{m_to_mm(cal.linear_min):.1f}-{m_to_mm(cal.linear_max):.1f} mm',
        f'  IC = a0 l + a1: a0 = {cal.a0:.6g} IC/m ({cal.a0 * 1e-3:.4g} IC/mm), '
        f'a1 = {cal.a1:.6g} IC, R^2 = {fit.r_squared:.6f}',
        f'  residuals: rms {fit.rms:.3g} IC ({length_rms:.3f} mm), '
        f'max {fit.max_residual:.3g} IC ({length_max:.3f} mm)',
        f'  papers: no sensor residual reported (2018 Table I, 2019 Fig 3a); slope '
        f'{per_percent:.4g} IC per % strain of the {m_to_mm(cal.gauge_length):.1f} mm gauge '
        f'(2018 Table I: {low:g}-{high:g})',
        f'  template {template_name}: a0 {cal.a0 / template.a0 - 1.0:+.2%} from its '
        f'{template.a0:.6g} IC/m; it reads these samples {template_rms:.3f} mm rms off',
    ]
    if cal.gauge_length > cal.linear_min:
        lines.append(f'  note: the gauge length {m_to_mm(cal.gauge_length):.1f} mm exceeds the '
                     f'shortest fitted length {m_to_mm(cal.linear_min):.1f} mm: a sensor shorter '
                     'than its gauge is slack, not in its linear region (--gauge-length)')
    if result.passed_over:
        lines.append(f'  passed over: {", ".join(repr(h) for h in result.passed_over)}')
    return lines


def actuator_report(result: ActuatorResult, template: ForceSurface, template_name: str
                    ) -> list[str]:
    """Return the lines the command prints for one actuator fit (N, psi and mm, labelled)."""
    fit, surface = result.fit, result.fit.surface
    p, length, force = (a[result.used] for a in (result.pressures, result.lengths, result.forces))
    template_error = np.array([template.force(*s) for s in zip(p, length, strict=True)]) - force
    template_rms = float(np.sqrt(np.mean(template_error**2)))
    low, high = _paper_force_rms()
    lines = [
        f'{result.actuator} from {result.source} (columns '
        f'{", ".join(repr(c) for c in result.columns)}): {p.size} of {result.pressures.size} '
        f'samples, {pa_to_psi(float(p.min())):.1f}-{pa_to_psi(float(p.max())):.1f} psi, '
        f'{m_to_mm(surface.length_min):.1f}-{m_to_mm(surface.length_max):.1f} mm',
        f'  2019 Eq 3: b0 = {surface.b0:.6g} N, b1 = {surface.b1:.6g} N/Pa, b2 = '
        f'{surface.b2:.6g} N/m, b3 = {surface.b3:.6g} N/(Pa m), b4 = {surface.b4:.6g} N/m^2, '
        f'R^2 = {fit.r_squared:.5f}',
        f'  residuals: rms {fit.rms:.3f} N, max {fit.max_residual:.3f} N',
        f'  papers: 2018 Table II fits under {PAPER_FORCE_RMS:g} N rms (the packaged Eq 3 fits '
        f'of its curves leave {low:.2f}-{high:.2f} N)',
    ]
    at = [(q, defaults.LENGTH) for q in defaults.LEARNING_PRESSURES
          if surface.length_min <= defaults.LENGTH <= surface.length_max]
    if at:
        forces = ', '.join(
            f'{pa_to_psi(q):.1f} psi {surface.force(q, x):.2f} N ({template.force(q, x):.2f})'
            for q, x in at)
        lines.append(f'  at {m_to_mm(defaults.LENGTH):.0f} mm: {forces}; in brackets the '
                     f'template {template_name}, which reads these samples {template_rms:.3f} N '
                     'rms off')
    if fit.rms > PAPER_FORCE_RMS:
        lines.append(f'  note: above the {PAPER_FORCE_RMS:g} N rms of the 2018 fits: check the '
                     'columns, their units and that each pressure was held')
    grid = np.linspace(surface.length_min, surface.length_max, 81)
    weak = grid[[surface.force_gain(float(g)) <= MIN_FORCE_GAIN for g in grid]]
    if weak.size:
        lines.append(f'  note: force no longer grows with pressure at {m_to_mm(weak.min()):.1f}-'
                     f'{m_to_mm(weak.max()):.1f} mm: no pressure is commanded there (2019 Eq 5)')
    if result.vented:
        lines.append(f'  {result.vented} rows at or below 0 Pa (vented) left out: Eq 3 holds '
                     'for p > 0')
    if result.passed_over:
        lines.append(f'  passed over: {", ".join(repr(h) for h in result.passed_over)}')
    return lines


# -- the command line -------------------------------------------------------------------------

def _range(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a length in m, got {text!r}') from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f'expected a length > 0 m, got {text!r}')
    return value


def _pairs(kind: str, names: Sequence[str]) -> type[argparse.Action]:
    class Pairs(argparse.Action):
        """NAME=CSV pairs, each name once and known."""

        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                     values: object, option_string: str | None = None) -> None:
            out: dict[str, Path] = dict(getattr(namespace, self.dest) or {})
            for item in values if isinstance(values, list) else [values]:
                name, sep, path = str(item).partition('=')
                if not sep or not path:
                    parser.error(f'{option_string}: expected {kind}=CSV, got {item!r}')
                if name not in names:
                    parser.error(f'{option_string}: unknown {kind} {name!r} '
                                 f'(known: {", ".join(names)})')
                if name in out:
                    parser.error(f'{option_string}: {kind} {name} given twice')
                out[name] = Path(path)
            setattr(namespace, self.dest, out)

    return Pairs


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='calibrate',
        description='Fit sensor calibrations (IC = a0 l + a1) and actuator force surfaces '
                    "(2019 Eq 3) from a materials testing machine's CSV files and write the skin "
                    'file. Files are in SI (m, IC, Pa, N); the CSV columns may be in mm, psi, '
                    'kPa, ... as their header says (skin_bringup/README.md).',
        epilog='Exit status: 0 done, 2 bad input (the message names the file, the line and the '
               'column or field), 1 the output could not be written.')
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    def common(sub: argparse.ArgumentParser, single: bool) -> None:
        sub.add_argument('--skin', default=DEFAULT_TEMPLATE, metavar='TEMPLATE',
                         help='skin preset name or skin YAML file for everything not measured '
                              '(tab length, stretch, slack, i2c addresses, the other parts); '
                              f'default {DEFAULT_TEMPLATE}')
        sub.add_argument('-o', '--output', type=Path, required=not single, metavar='YAML',
                         help='skin file to write (may be the --skin file itself)' +
                              ('; without it the fit is only printed' if single else ''))
        sub.add_argument('--name', help='skin name in the written file; default: the '
                                        "template file's, or the output file's stem for a preset")
        if single:
            sub.add_argument('--plot', type=Path, metavar='PNG',
                             help='fit plot to save; default <CSV stem>_fit.png beside the '
                                  'output (or in the working directory)')
        else:
            sub.add_argument('--plots', type=Path, metavar='DIR',
                             help="folder for the fit plots <name>_<part>_fit.png; default the "
                                  "output's folder")
        sub.add_argument('--no-plot', action='store_true', help='save no plot')

    sensor = commands.add_parser('sensor', help='fit one sensor from a length sweep')
    sensor.add_argument('csv', type=Path, metavar='CSV', help='length and IC columns')
    sensor.add_argument('--sensor', required=True, choices=SENSOR_NAMES)
    sensor.add_argument('--gauge-length', type=_range, metavar='M',
                        help="unstretched active length, m; default the template sensor's")
    sensor.add_argument('--linear-range', type=_range, nargs=2, metavar=('MIN', 'MAX'),
                        help='fit only samples between MIN and MAX m (the linear region); '
                             'default all')
    common(sensor, single=True)

    actuator = commands.add_parser('actuator', help='fit one actuator from a pressure and length '
                                                    'grid')
    actuator.add_argument('csv', type=Path, metavar='CSV', help='pressure, length and force '
                                                                'columns')
    actuator.add_argument('--actuator', required=True, choices=ACTUATOR_NAMES)
    actuator.add_argument('--length-range', type=_range, nargs=2, metavar=('MIN', 'MAX'),
                          help='fit only samples between MIN and MAX m; default all')
    common(actuator, single=True)

    skin = commands.add_parser('skin', help='fit several parts and write one skin file')
    skin.add_argument('--sensors', nargs='+', default={}, metavar='NAME=CSV',
                      action=_pairs('sensor', SENSOR_NAMES),
                      help=f'sensor sweeps ({", ".join(SENSOR_NAMES)}); one file may serve '
                           'several sensors through columns named after them (v1_IC, v2_IC)')
    skin.add_argument('--actuators', nargs='+', default={}, metavar='NAME=CSV',
                      action=_pairs('actuator', ACTUATOR_NAMES),
                      help=f'actuator grids ({", ".join(ACTUATOR_NAMES)})')
    common(skin, single=False)
    return parser


def _check_range(parser: argparse.ArgumentParser, option: str,
                 bounds: list[float] | None) -> tuple[float, float] | None:
    if bounds is None:
        return None
    low, high = bounds
    if high <= low:
        parser.error(f'{option}: MAX ({high:g} m) must exceed MIN ({low:g} m)')
    return low, high


def _skin_name(args: argparse.Namespace, template: SkinSpec) -> str:
    if args.name:
        return str(args.name)
    if args.output is not None and args.skin in defaults.SKINS:
        return str(args.output.stem)
    return template.name


def _plot_path(args: argparse.Namespace, default_name: str) -> Path | None:
    if args.no_plot:
        return None
    if getattr(args, 'plot', None) is not None:
        return Path(args.plot)
    folder = getattr(args, 'plots', None)
    if folder is None:
        folder = args.output.parent if args.output is not None else Path.cwd()
    Path(folder).mkdir(parents=True, exist_ok=True)
    return Path(folder) / default_name


def run(argv: Sequence[str] | None = None) -> int:
    """Run the command; return the exit status (argparse exits 2 itself on a bad command line)."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.output is not None and not args.output.parent.is_dir():
        parser.error(f'--output: no folder {str(args.output.parent)!r} to write into')
    template = load_skin(args.skin, source='command line', field='--skin')
    name = _skin_name(args, template)
    sensors: list[SensorResult] = []
    actuators: list[ActuatorResult] = []
    if args.command == 'sensor':
        index = SENSOR_NAMES.index(args.sensor)
        gauge = args.gauge_length or template.sensors[index].gauge_length
        sensors.append(calibrate_sensor(
            args.csv, args.sensor, gauge, _check_range(parser, '--linear-range',
                                                       args.linear_range)))
    elif args.command == 'actuator':
        actuators.append(calibrate_actuator(
            args.csv, args.actuator, _check_range(parser, '--length-range', args.length_range)))
    else:
        if not args.sensors and not args.actuators:
            parser.error('skin: give --sensors NAME=CSV ... and/or --actuators NAME=CSV ...')
        for sensor, path in args.sensors.items():
            index = SENSOR_NAMES.index(sensor)
            sensors.append(calibrate_sensor(path, sensor, template.sensors[index].gauge_length))
        for actuator, path in args.actuators.items():
            actuators.append(calibrate_actuator(path, actuator))

    for sensor_result in sensors:
        print('\n'.join(sensor_report(sensor_result, template.sensors[SENSOR_NAMES.index(
            sensor_result.sensor)], template.name)))
        _save_plot(args, name, sensor_result)
    for actuator_result in actuators:
        print('\n'.join(actuator_report(actuator_result, template.actuators[ACTUATOR_NAMES.index(
            actuator_result.actuator)], template.name)))
        _save_plot(args, name, actuator_result)

    skin = calibrated_skin(template, name, sensors, actuators)
    if args.output is None:
        fragment = {k: v for k, v in skin_to_dict(skin).items() if k in ('sensors', 'actuators')}
        measured = {r.sensor for r in sensors} | {r.actuator for r in actuators}
        for key in ('sensors', 'actuators'):
            fragment[key] = {k: v for k, v in fragment[key].items() if k in measured}
            if not fragment[key]:
                del fragment[key]
        print('skin file fragment (no --output, nothing written):')
        print(yaml.safe_dump(fragment, sort_keys=False), end='')
        return 0
    measured_names = [r.sensor for r in sensors] + [r.actuator for r in actuators]
    kept = [n for n in (*SENSOR_NAMES, *ACTUATOR_NAMES) if n not in measured_names]
    comments = [
        f'Skin {name}: calibrated by skin_bringup calibrate (2019 §IV) from a materials testing',
        "machine's CSVs. Units: IC, m, N, Pa (skin_model.config.parse_skin).",
        *(f'{r.sensor}: {r.source}, rms {r.fit.rms:.3g} IC' for r in sensors),
        *(f'{r.actuator}: {r.source}, rms {r.fit.rms:.3g} N' for r in actuators),
        f'From the template {args.skin}: {", ".join(kept) + ", " if kept else ""}tab_length, '
        'sensor_standoff, slack, stretch, i2c.',
    ]
    write_text_atomically(args.output, skin_yaml(skin, comments))
    print(f'wrote skin {name!r} to {args.output} (measured: {", ".join(measured_names)}; '
          f'the rest from {args.skin})')
    return 0


def _save_plot(args: argparse.Namespace, name: str, result: SensorResult | ActuatorResult
               ) -> None:
    part = result.sensor if isinstance(result, SensorResult) else result.actuator
    if args.command == 'skin':
        default = f'{name}_{part}_fit.png'
    else:
        default = f'{Path(result.source).stem}_fit.png'
    path = _plot_path(args, default)
    if path is None:
        return
    # matplotlib is imported only when a plot is drawn: it takes a second to load.
    from skin_bringup.calibration_plot import plot_actuator, plot_sensor

    if isinstance(result, SensorResult):
        plot_sensor(result, path)
    else:
        plot_actuator(result, path)
    print(f'  plot: {path}')


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command and turn every input error into a message and exit status 2."""
    try:
        return run(argv)
    except ConfigError as error:
        print(f'calibrate: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        where = f' {error.filename}' if error.filename else ''
        print(f'calibrate: error: cannot write{where} ({error.strerror})', file=sys.stderr)
        return 1
