"""The reference node's parameters and the profile they name."""

from __future__ import annotations

from dataclasses import dataclass

from skin_model import profiles
from skin_model.profiles import Profile
from skin_ros.declarations.experiment_parameters import ExperimentParameters
from skin_ros.parameter_spec import parameter


@dataclass(frozen=True)
class ReferenceParameters(ExperimentParameters):
    profile: str = parameter('staircase', 'reference profile: staircase (2019 Fig 5), steps, '
                             'sine or csv', choices=profiles.PROFILES, read_only=True)
    segments: tuple[str, ...] = parameter(
        ('',), "segments to drive, as named in the experiment; [''] = every segment",
        read_only=True)
    scales: tuple[float, ...] = parameter(
        (1.0,), 'factor on the profile per segment (one value: all segments)', read_only=True)
    step: float = parameter(profiles.STAIRCASE_STEP, 'staircase: size of one step', unit='1/m',
                            low=0.01, high=20.0, read_only=True)
    levels: int = parameter(profiles.STAIRCASE_LEVELS, 'staircase: steps up (and down) from 0',
                            low=1, high=20, read_only=True)
    dwell: float = parameter(profiles.STAIRCASE_DWELL, 'staircase: time each level is held',
                             unit='s', low=0.1, high=600.0, read_only=True)
    axes: tuple[str, ...] = parameter(('x', 'y'), "staircase: the axes stepped in turn, 'x' "
                                      "and/or 'y'", read_only=True)
    points: tuple[float, ...] = parameter(
        (0.0, 0.0, 0.0), 'steps: flat list of (t s, kappa_x 1/m, kappa_y 1/m) triples, t from 0',
        read_only=True)
    amplitude_x: float = parameter(1.0, 'sine: amplitude of kappa_x', unit='1/m', low=0.0,
                                   high=20.0, read_only=True)
    amplitude_y: float = parameter(1.0, 'sine: amplitude of kappa_y', unit='1/m', low=0.0,
                                   high=20.0, read_only=True)
    period: float = parameter(10.0, 'sine: period', unit='s', low=0.1, high=3600.0,
                              read_only=True)
    duration: float = parameter(30.0, 'sine: length of the profile', unit='s', low=0.1,
                                high=86400.0, read_only=True)
    csv: str = parameter('', 'csv: file of rows t (s), kappa_x (1/m), kappa_y (1/m)',
                         read_only=True)
    interpolate: bool = parameter(False, 'csv: interpolate between rows instead of holding',
                                  read_only=True)
    rate: float = parameter(20.0, 'publish rate of curvature/reference', unit='Hz', low=1.0,
                            high=500.0, read_only=True)
    loop: bool = parameter(False, 'start the profile again when it ends', read_only=True)
    autostart: bool = parameter(False, 'start publishing at once (else on the start service)',
                                read_only=True)


def build_profile(params: ReferenceParameters) -> Profile:
    """Build the profile the parameters name; a ValueError names the parameter and its unit."""
    if params.profile == 'staircase':
        return profiles.staircase(params.step, params.levels, params.dwell, params.axes)
    if params.profile == 'steps':
        values = params.points
        if len(values) % 3:
            raise ValueError(f'points: expected (t, kappa_x, kappa_y) triples, got {len(values)} '
                             'values')
        return profiles.steps([values[i:i + 3] for i in range(0, len(values), 3)])
    if params.profile == 'sine':
        return profiles.SineProfile(params.amplitude_x, params.amplitude_y, params.period,
                                    params.duration)
    if not params.csv:
        raise ValueError('csv: profile csv needs the csv parameter (a file path)')
    return profiles.read_csv(params.csv, params.interpolate)
