"""
skin_sim: the physically based plant every other part of the stack is developed against.

A stack of soft constant-curvature segments, each wrapped in a skin of capacitive strain sensors
and McKibben actuators fed by the lab's bang-bang pressure regulators, with gravity, dynamics,
sensor slack and noise, and injectable faults. It uses skin_model's equations for every functional
form but holds its own true parameters, which the estimators never see. Pure Python, no rclpy.
"""

from skin_sim.faults import (
    DeviceSilent,
    Fault,
    RegulatorLeak,
    RegulatorStuck,
    SensorDead,
    SensorDropout,
    SensorNaN,
    SensorStuck,
)
from skin_sim.plant import Plant
from skin_sim.presets import (
    load_material_preset,
    load_skin_preset,
    material_preset_names,
    MaterialPreset,
    skin_preset_names,
    SkinPreset,
)
from skin_sim.regulator import Regulator
from skin_sim.sim_section import SegmentTruth, sim_config, SimConfig

__all__ = [
    'DeviceSilent',
    'Fault',
    'load_material_preset',
    'load_skin_preset',
    'material_preset_names',
    'MaterialPreset',
    'Plant',
    'Regulator',
    'RegulatorLeak',
    'RegulatorStuck',
    'SegmentTruth',
    'SensorDead',
    'SensorDropout',
    'SensorNaN',
    'SensorStuck',
    'sim_config',
    'SimConfig',
    'skin_preset_names',
    'SkinPreset',
]
