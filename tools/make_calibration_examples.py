"""
Write the example calibration CSVs: the simulator's true skin measured as a testing machine would.

Each sensor of skin_sim's true skin ``paper_2019`` is swept as in 2019 §IV-A (11 lengths in
2.5 mm steps, 3 readings a step, 10 cycles) and read through its true calibration with the
simulator's sensor noise, rounded to whole IC as the sensor boards give them. Each actuator is
held at 10, 15, 20 and 25 psi and contracted from 120 to 80 mm at 40 mm/min (2019 §IV-B, over
the length span of the 2018 Table II curves), its true force (ForceSurface.force, which never
pushes) sampled at 2 Hz with load noise. The files use the CSV dialects calibrate accepts:
``name_unit`` headers with commas, a units row below the header, and semicolons with decimal
commas. Seeded: running it again writes the same bytes.

    python tools/make_calibration_examples.py [--out DIR] [--seed N]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from skin_model.skin import ACTUATOR_NAMES, SENSOR_NAMES
from skin_model.units import MM, PSI
from skin_sim.presets import load_skin_preset

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / 'skin_bringup' / 'config' / 'calibration'
TRUE_SKIN = 'paper_2019'
SEED = 12
#: 2019 §IV-A: 95-120 mm in 2.5 mm steps, three readings a step, ten cycles. The horizontal
#: sensors (82.5 mm on the 35 mm segment, 97.9 mm at 45 mm) are swept 75-100 mm.
VERTICAL_SWEEP = np.arange(95.0, 120.0 + 1e-9, 2.5) * MM
HORIZONTAL_SWEEP = np.arange(75.0, 100.0 + 1e-9, 2.5) * MM
READINGS_PER_STEP = 3
CYCLES = 10
#: 2019 §IV-B pressures; contraction over the 2018 Table II span at 40 mm/min, sampled at 2 Hz.
PRESSURES_PSI = (10.0, 15.0, 20.0, 25.0)
LONGEST, SHORTEST = 0.120, 0.080  # m
SPEED = 0.040 / 60.0  # m/s
SAMPLE_RATE = 2.0  # Hz
#: Load noise, N: about what the Eq 3 fits of the 2018 curves leave (0.26-0.82 N rms).
FORCE_NOISE = 0.3
#: Which files use which dialect (calibrate reads them all): the rest are name_unit with commas.
UNITS_ROW = ('h1', 'h2')
SEMICOLON = ('a4',)


def _comment(lines: list[str]) -> str:
    return ''.join(f'# {line}\n' for line in lines)


def _decimal_comma(value: str) -> str:
    return value.replace('.', ',')


def sensor_csv(sensor: str, rng: np.random.Generator, seed: int) -> str:
    preset = load_skin_preset(TRUE_SKIN)
    calibration = preset.spec.sensors[SENSOR_NAMES.index(sensor)]
    sweep = HORIZONTAL_SWEEP if sensor.startswith('h') else VERTICAL_SWEEP
    text = _comment([
        f"Sensor {sensor} of skin_sim's true skin {TRUE_SKIN}, swept as 2019 §IV-A: "
        f'{sweep[0] / MM:g}-{sweep[-1] / MM:g} mm in 2.5 mm steps,',
        f'{READINGS_PER_STEP} readings a step, {CYCLES} cycles, sensor noise '
        f'{preset.noise_std:g} IC (made by tools/make_calibration_examples.py, seed {seed}).',
    ])
    if sensor in UNITS_ROW:
        text += 'Cycle,Length,Reading\n,(mm),(IC)\n'
    else:
        text += 'cycle,length_mm,IC\n'
    for cycle in range(1, CYCLES + 1):
        for length in sweep:
            for _ in range(READINGS_PER_STEP):
                # As the simulator reads a sensor (skin_sim.plant): true counts plus Gaussian
                # noise, rounded to a whole IC.
                counts = round(calibration.counts(float(length))
                               + preset.noise_std * rng.standard_normal())
                text += f'{cycle},{length / MM:.3f},{counts}\n'
    return text


def actuator_csv(actuator: str, rng: np.random.Generator, seed: int) -> str:
    surface = load_skin_preset(TRUE_SKIN).spec.actuators[ACTUATOR_NAMES.index(actuator)]
    semicolon = actuator in SEMICOLON
    text = _comment([
        f"Actuator {actuator} of skin_sim's true skin {TRUE_SKIN}, held at "
        f'{", ".join(f"{p:g}" for p in PRESSURES_PSI)} psi and contracted from '
        f'{LONGEST / MM:g} to {SHORTEST / MM:g} mm at 40 mm/min,',
        f'sampled at {SAMPLE_RATE:g} Hz, load noise {FORCE_NOISE:g} N (made by '
        f'tools/make_calibration_examples.py, seed {seed}).',
    ])
    text += ('time [s];pressure [kPa];length [mm];force [N]\n' if semicolon
             else 'time_s,pressure_psi,length_mm,force_N\n')
    samples = int(round((LONGEST - SHORTEST) / SPEED * SAMPLE_RATE)) + 1
    time = 0.0
    for psi in PRESSURES_PSI:
        for index in range(samples):
            length = LONGEST - SPEED * index / SAMPLE_RATE
            force = surface.force(psi * PSI, length) + FORCE_NOISE * rng.standard_normal()
            if semicolon:
                row = (f'{time:.1f};{_decimal_comma(f"{psi * PSI / 1e3:.3f}")};'
                       f'{_decimal_comma(f"{length / MM:.3f}")};{_decimal_comma(f"{force:.3f}")}')
            else:
                row = f'{time:.1f},{psi:g},{length / MM:.3f},{force:.3f}'
            text += row + '\n'
            time += 1.0 / SAMPLE_RATE
    return text


def write_examples(out: Path, seed: int = SEED) -> list[Path]:
    """Write one CSV per sensor and per actuator into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    parts: list[tuple[str, Callable[[str, np.random.Generator, int], str]]] = [
        *((f'sensor_{s}', sensor_csv) for s in SENSOR_NAMES),
        *((f'actuator_{a}', actuator_csv) for a in ACTUATOR_NAMES),
    ]
    # One stream a part: the noise of one file never depends on another's.
    streams = np.random.SeedSequence(seed).spawn(len(parts))
    paths = []
    for (stem, make), stream in zip(parts, streams, strict=True):
        path = out / f'{stem}.csv'
        path.write_text(make(stem.split('_')[1], np.random.default_rng(stream), seed))
        paths.append(path)
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--out', type=Path, default=OUT, help=f'folder (default {OUT})')
    parser.add_argument('--seed', type=int, default=SEED)
    args = parser.parse_args()
    for path in write_examples(args.out, args.seed):
        print(f'{path} ({path.stat().st_size} bytes)')


if __name__ == '__main__':
    main()
