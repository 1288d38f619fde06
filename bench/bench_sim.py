"""
Benchmark of the skin_sim plant: simulated seconds per wall second at 1 kHz physics.

Scenarios, each for 1 and 3 segments:

- active: every 0.5 s each segment gets the next 2019 Table I actuation state, so regulators
  fill and vent and the segments move nearly all the time; the plant is driven as the driver's
  sim backend drives it, step(0.01) then a sensor and a pressure reading per segment (100 Hz).
- settling: one step to the Table I state 7, then 10 s of holding it: the mechanics converge
  (creep included), the fast path not yet engaged.
- steady: the held state after convergence, where the plant skips its exact fixed point and
  only counts time (the quiescence fast path).

The issue asks for at least 200x real time for one segment under active actuation. The figure
is reported per wall second and per CPU second of this process (the second is immune to other
load on the machine); the script fails when the CPU figure of the 1-segment active run is below
200x. Run as a plain script: python bench/bench_sim.py.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

# The plant uses BLAS only while it is built (expm, eig); idle OpenBLAS workers spinning after
# that would be billed to this process's CPU time, so keep BLAS single-threaded here.
for variable in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(variable, '1')

from figures import exit_status, report  # noqa: E402

from skin_model import defaults  # noqa: E402
from skin_model.units import PSI  # noqa: E402
from skin_sim.testing import plant as make_plant  # noqa: E402
from skin_sim.testing import segment  # noqa: E402

TABLE_I = defaults.TABLE_I_STATES_PSI  # 2019 Table I, psi
CYCLE = 0.01  # s, the driver's period
REQUIRED = 200.0  # x real time, one segment, active


def stack(count: int):
    materials = ['smooth_sil_935', 'dragon_skin_10_slow', 'dragon_skin_10_slow']
    return make_plant([segment(materials[i]) for i in range(count)])


def drive(plant, duration: float, change_every: float | None) -> None:
    cycles = int(round(duration / CYCLE))
    per_state = int(round(change_every / CYCLE)) if change_every else 0
    for k in range(cycles):
        if per_state and k % per_state == 0:
            state = k // per_state
            for j in range(plant.segment_count):
                pressures = TABLE_I[(state + 3 * j) % len(TABLE_I)]
                plant.set_setpoints(j, [p * PSI for p in pressures])
        plant.step(CYCLE)
        for j in range(plant.segment_count):
            plant.sensor_counts(j)
            plant.measured_pressures(j)


def measure(count: int, scenario: str, repeats: int = 5) -> tuple[float, float, float]:
    """Best and median simulated s per wall s, and best per CPU s, over ``repeats`` runs."""
    wall_rates, cpu_rates = [], []
    for _ in range(repeats):
        plant = stack(count)
        if scenario == 'active':
            duration, change = 10.0, 0.5
        elif scenario == 'settling':
            for j in range(count):
                plant.set_setpoints(j, [p * PSI for p in TABLE_I[6]])
            duration, change = 10.0, None
        else:
            for j in range(count):
                plant.set_setpoints(j, [p * PSI for p in TABLE_I[6]])
            plant.step(200.0)
            assert plant.quiescent, 'the held state should have converged'
            duration, change = 100.0, None
        start_time = plant.time
        wall, cpu = time.perf_counter(), time.process_time()
        drive(plant, duration, change)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        simulated = plant.time - start_time
        wall_rates.append(simulated / wall)
        cpu_rates.append(simulated / cpu if cpu > 0 else float('inf'))
    return max(wall_rates), statistics.median(wall_rates), max(cpu_rates)


def main() -> int:
    print('skin_sim plant, 1 kHz physics, driven at 100 Hz (step + readings)')
    for count in (1, 3):
        for scenario in ('active', 'settling', 'steady'):
            best, median, cpu = measure(count, scenario)
            name = f'sim.{count}_segment{"s" if count > 1 else ""}.{scenario}'
            required = (count, scenario) == (1, 'active')
            report(f'{name}.per_cpu_second', cpu, 'x real time',
                   REQUIRED if required else None, 'higher', detail='best of 5')
            report(f'{name}.per_wall_second', best, 'x real time',
                   detail=f'best of 5, median {median:.0f}x')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
