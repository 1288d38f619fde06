"""The controller node's parameters: its law, gains, stiffness source and adaptation."""

from __future__ import annotations

from dataclasses import dataclass

from skin_model.adaptive import AdaptiveSettings
from skin_model.control import DEFAULT_KD, DEFAULT_KP, DEFAULT_RATE, MODES
from skin_model.defaults import GENERALIZED_STIFFNESS
from skin_ros.declarations.experiment_parameters import SegmentParameters
from skin_ros.parameter_spec import parameter

STIFFNESS_SOURCES = ('learned', 'fixed')


@dataclass(frozen=True)
class ControllerParameters(SegmentParameters):
    mode: str = parameter('ff_fb', 'control law: ff (2019 Eqs 5-7), fb (incremental PD, 2019 '
                          'Eq 8) or ff_fb (both)', choices=MODES)
    rate: float = parameter(DEFAULT_RATE, "control rate (the paper's 10 Hz)", unit='Hz',
                            low=1.0, high=500.0)
    kp: float = parameter(DEFAULT_KP, 'proportional gain of 2019 Eq 8 per 0.1 s period: the '
                          "paper's 0.75 psi per 1/m is 5171 Pa per 1/m", unit='Pa per 1/m',
                          low=0.0, high=1e6)
    kd: float = parameter(DEFAULT_KD, 'derivative gain of 2019 Eq 8 per 0.1 s period: the '
                          "paper's 0.005 psi s per 1/m is 34.5 Pa s per 1/m",
                          unit='Pa s per 1/m', low=0.0, high=1e5)
    stiffness_source: str = parameter(
        'learned', 'K_b for feedforward: learned (from the latched model: the learned value, or '
        'the configured one until learning) or fixed (bending_stiffness)',
        choices=STIFFNESS_SOURCES)
    bending_stiffness: float = parameter(
        GENERALIZED_STIFFNESS, 'K_b used with stiffness_source fixed; default the generalized '
        '60 kN mm^2 of 2019 §V-B', unit='N m^2', low=1e-4, high=10.0)
    feedback_hold: float = parameter(
        0.4, 'ff_fb: after a reference step the feedback waits this long, from zero, before it '
        "corrects what the model got wrong (the plant's own settling: 2019 Table II, 0.4 s for "
        'feedforward); 0 = 2019 Eq 8 from the first period', unit='s', low=0.0, high=10.0)
    stale_after: float = parameter(
        0.3, 'a curvature older than this (ROS time) stops the controller: it vents and waits',
        unit='s', low=0.02, high=5.0)
    adapt: bool = parameter(
        False, 'ff, ff_fb: update K_b online from settled pairs of force and bend (2019 Eq 2) '
        'and publish it on model (stiffness_source ADAPTED)')
    adapt_forgetting: float = parameter(
        AdaptiveSettings.forgetting, 'adapt: weight left to the past per accepted sample',
        unit='unitless', low=0.5, high=1.0)
    adapt_max_step: float = parameter(
        AdaptiveSettings.max_step, 'adapt: largest change of K_b one update may make, as a '
        'fraction of K_b', unit='unitless', low=0.001, high=0.5)

    def __post_init__(self) -> None:
        if self.adapt and self.mode == 'fb':
            raise ValueError('adapt: needs a feedforward to adapt (mode ff or ff_fb), not fb')
