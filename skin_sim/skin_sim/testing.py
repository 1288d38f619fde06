"""Small builders for tests and notebooks: plants of named presets, held at set points."""

from __future__ import annotations

from collections.abc import Sequence

from skin_sim.plant import Plant
from skin_sim.presets import load_material_preset, load_skin_preset
from skin_sim.sim_section import SegmentTruth, SimConfig


def segment(
    material: str = 'dragon_skin_10_slow', skin: str = 'paper_2019', **overrides: float
) -> SegmentTruth:
    """Build a true segment from preset names; ``overrides`` as SegmentTruth.from_preset takes."""
    return SegmentTruth.from_preset(
        load_material_preset(material), load_skin_preset(skin), **overrides
    )


def plant(
    segments: Sequence[SegmentTruth] | None = None,
    seed: int = 0,
    physics_rate: float = 1000.0,
    base_orientation: str = 'hanging',
    gravity: float = 9.81,
) -> Plant:
    """Build a plant of ``segments`` (base first; default: one Dragon Skin segment)."""
    return Plant(
        SimConfig(
            segments=tuple(segments) if segments else (segment(),),
            seed=seed,
            physics_rate=physics_rate,
            base_orientation=base_orientation,
            gravity=gravity,
        )
    )


def settle(target: Plant, index: int, pressures: Sequence[float], duration: float = 60.0) -> None:
    """Hold set points on segment ``index`` long enough for fill, dynamics and creep to end."""
    target.set_setpoints(index, pressures)
    target.step(duration)
