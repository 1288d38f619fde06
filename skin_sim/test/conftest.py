"""Shared builders for the simulator's tests: plants of presets, settled under pressures."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest

from skin_sim import load_material_preset, load_skin_preset, Plant, SegmentTruth, SimConfig


def truth(material: str = 'dragon_skin_10_slow', **overrides: float) -> SegmentTruth:
    return SegmentTruth.from_preset(
        load_material_preset(material), load_skin_preset('paper_2019'), **overrides
    )


def build(segments: Sequence[SegmentTruth] | None = None, **settings: object) -> Plant:
    return Plant(SimConfig(segments=tuple(segments or (truth(),)), **settings))  # type: ignore


@pytest.fixture
def make_plant() -> Callable[..., Plant]:
    return build


def settle(plant: Plant, segment: int, pressures: Sequence[float], duration: float = 60.0) -> None:
    """Hold set points long enough for fill, dynamics and creep to finish."""
    plant.set_setpoints(segment, pressures)
    plant.step(duration)
