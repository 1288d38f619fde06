"""Fit plots of the calibrate command: data and fit above, residuals below (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
import numpy as np

from skin_model.units import MM, PSI

if TYPE_CHECKING:
    from skin_bringup.calibrate import ActuatorResult, SensorResult

#: More distinct pressures than this are drawn as a few curves across their span.
MAX_PRESSURE_CURVES = 8


def _figure() -> tuple[Figure, Axes, Axes]:
    figure = Figure(figsize=(7.0, 6.0), layout='constrained')
    FigureCanvasAgg(figure)  # Agg: no display, no global pyplot state
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    return figure, top, bottom


def plot_sensor(result: SensorResult, path: Path) -> None:
    """Save the sweep (IC over mm), the fitted line on its range and the residuals to ``path``."""
    figure, top, bottom = _figure()
    cal = result.fit.calibration
    used, lengths = result.used, result.lengths / MM
    top.plot(lengths[used], result.counts[used], '.', ms=3, color='tab:blue', label='samples')
    if not used.all():
        top.plot(lengths[~used], result.counts[~used], 'x', ms=3, color='0.6',
                 label='outside --linear-range')
    line = np.linspace(cal.linear_min, cal.linear_max, 2)
    top.plot(line / MM, cal.a0 * line + cal.a1, '-', color='black',
             label=f'fit: IC = {cal.a0 * 1e-3:.4g} IC/mm × l {cal.a1:+.6g} IC')
    top.set_ylabel('reading (IC)')
    top.set_title(f'sensor {result.sensor}: {Path(result.source).name}')
    top.legend(loc='upper left', fontsize='small')
    bottom.plot(lengths[used], result.fit.residuals, '.', ms=3, color='tab:blue')
    bottom.axhline(0.0, color='black', lw=0.8)
    rms_mm = float(np.sqrt(np.mean(result.fit.length_residuals**2))) / MM
    bottom.set_title(f'residuals: rms {result.fit.rms:.3g} IC ({rms_mm:.3f} mm), max '
                     f'{result.fit.max_residual:.3g} IC', fontsize='small')
    bottom.set_xlabel('sensor length (mm)')
    bottom.set_ylabel('residual (IC)')
    figure.savefig(path, dpi=110)


def plot_actuator(result: ActuatorResult, path: Path) -> None:
    """Save force over length at each pressure, its Eq 3 fit and the residuals to ``path``."""
    figure, top, bottom = _figure()
    surface = result.fit.surface
    used = result.used
    pressures = result.pressures[used]
    lengths = result.lengths[used] / MM
    psi = pressures / PSI
    norm = Normalize(float(psi.min()), float(psi.max()) if psi.max() > psi.min() else
                     float(psi.min()) + 1.0)
    points = top.scatter(lengths, result.forces[used], c=psi, norm=norm, s=6, cmap='viridis',
                         label='samples')
    levels = np.unique(pressures)
    if levels.size > MAX_PRESSURE_CURVES:
        levels = np.linspace(float(pressures.min()), float(pressures.max()), 5)
    grid = np.linspace(surface.length_min, surface.length_max, 101)
    cmap = points.get_cmap()
    for level in levels:
        top.plot(grid / MM, [surface.force(float(level), float(g)) for g in grid], '-',
                 color=cmap(norm(float(level) / PSI)), lw=1.2)
    top.plot([], [], '-', color='black', label='2019 Eq 3 fit')
    top.set_ylabel('force (N)')
    top.set_title(f'actuator {result.actuator}: {Path(result.source).name}')
    top.legend(loc='upper left', fontsize='small')
    figure.colorbar(points, ax=[top, bottom], label='pressure (psi)')
    bottom.scatter(lengths, result.fit.residuals, c=psi, norm=norm, s=6, cmap='viridis')
    bottom.axhline(0.0, color='black', lw=0.8)
    bottom.set_title(f'residuals: rms {result.fit.rms:.3f} N, max {result.fit.max_residual:.3f} '
                     'N (2018 Table II fits: under 1 N rms)', fontsize='small')
    bottom.set_xlabel('actuator length (mm)')
    bottom.set_ylabel('residual (N)')
    figure.savefig(path, dpi=110)
