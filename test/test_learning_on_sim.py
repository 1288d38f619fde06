"""
The learning sequence on the simulated plant, without ROS: what the graph runs, in sim time.

The plant (skin_sim), the estimator's pipeline (skin_model.estimation) and the learning sequence
(skin_model.learning) are driven as the driver, estimator and learner nodes drive them, at the
driver's 100 Hz with the learner's 10 Hz checks, but in simulated time: deterministic and fast.
The graph test (test_estimation_stiffness_graph.py) runs the same on the nodes in real time.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
import pytest

from skin_model.config import load_experiment
from skin_model.estimation import RestSampler, SegmentEstimator
from skin_model.geometry import RestGeometry
from skin_model.learning import LearningSequence, plan_steps, StepFinished, StepSample
from skin_sim.plant import Plant
from skin_testing.estimation_stack import segment_stiffness, write_experiment, write_segment_skins

RATE = 100  # Hz, the driver's cycle
CHECKS = 10  # cycles per learner check (10 Hz)
FINAL_HOLD = 15.0  # s a state is held on to find the bend it creeps to (7 creep times)


@dataclass
class Learned:
    geometry: RestGeometry
    duration: float  # s of simulated time the sequence took
    samples: list[StepSample] = field(default_factory=list)
    finals: list[float] = field(default_factory=list)  # 1/m, each step's bend once crept
    stiffness: float = math.nan  # N m^2, the result's mean


class Stack:
    """Plant and estimator pipeline of one segment, stepped one driver cycle at a time."""

    def __init__(self, path: Path, seed: int) -> None:
        experiment = load_experiment(path)
        self.spec = experiment.segments[0]
        self.max_pressure = experiment.max_pressure
        self.plant = Plant.from_experiment(experiment, seed=seed)
        self.estimator = SegmentEstimator(self.spec.skin, self.spec.curvature_offset)
        self.time = 0.0

    def cycle(self, command):
        self.plant.set_setpoints(0, command)
        self.plant.step(1.0 / RATE)
        self.time += 1.0 / RATE
        pressures = list(self.plant.measured_pressures(0))
        return pressures, self.estimator.update(self.plant.sensor_counts(0), self.time)

    def learn_geometry(self) -> RestGeometry:
        sampler = RestSampler(self.spec.skin, 1.0, self.time)
        while not sampler.done(self.time):
            pressures, estimate = self.cycle((0.0,) * 4)
            sampler.add_pressures(pressures)
            sampler.add(estimate)
        self.estimator.geometry = sampler.result()
        return self.estimator.geometry

    def final_bend(self, command) -> float:
        """The bend (1/m, estimated) a copy of this stack creeps to when ``command`` is held."""
        other = copy.deepcopy(self)
        bends = []
        for k in range(int(FINAL_HOLD * RATE)):
            _, estimate = other.cycle(command)
            if k >= (FINAL_HOLD - 1.0) * RATE and estimate.curvature is not None:
                bends.append(math.hypot(*estimate.curvature))
        return float(np.mean(bends))


def learn(path: Path, seed: int, finals: bool = False) -> Learned:
    stack = Stack(path, seed)
    geometry = stack.learn_geometry()
    steps = plan_steps([], [], stack.max_pressure)
    sequence = LearningSequence(steps, 3.0, geometry.radius, geometry.length, stack.spec)
    learned = Learned(geometry, 0.0)
    started = stack.time
    sequence.start(started)
    cycles = 0
    while not sequence.done:
        command = sequence.command
        pressures, estimate = stack.cycle(command)
        events = sequence.pressures(stack.time, pressures)
        if estimate.curvature is not None:
            events += sequence.curvature(stack.time, *estimate.curvature)
        cycles += 1
        if cycles % CHECKS == 0:
            events += sequence.tick(stack.time, True)
        for event in events:
            if isinstance(event, StepFinished):
                learned.samples.append(event.sample)
                if finals:
                    learned.finals.append(stack.final_bend(command))
        assert stack.time - started < 120.0, 'the sequence never ended'
    learned.duration = stack.time - started
    assert sequence.finished is not None
    statistics = sequence.finished.result.statistics
    learned.stiffness = statistics.mean if statistics else math.nan
    return learned


def test_each_step_is_taken_at_the_bend_it_creeps_to(tmp_path):
    # 2019 §V-B on the default segment: a step is accepted once the fast response is over and its
    # curvature is the extrapolated final bend. A quiet spell took it 3-5 % short of the bend it
    # crept to (K_b 6.5 % high); now each is within a few percent of the reading noise.
    path = write_experiment(tmp_path, 'default')
    figures = []
    deviations = []
    for seed in (0, 1):
        learned = learn(path, seed, finals=True)
        assert len(learned.samples) == 12 and all(s.accepted for s in learned.samples)
        steps = [100.0 * (s.curvature / final - 1.0)
                 for s, final in zip(learned.samples, learned.finals, strict=True)]
        deviations += steps
        figures.append(f'seed {seed}: {learned.duration:.2f} s, K_b '
                       f'{learned.stiffness * 1e3:.1f} kN mm^2, accepted - final: '
                       + ' '.join(f'{d:+.1f}' for d in steps) + ' %')
    print('\n'.join(figures))
    assert abs(np.mean(deviations)) < 0.5, figures
    assert max(abs(d) for d in deviations) < 4.0, figures


CORNERS = [(0.015, 0.080), (0.015, 0.120), (0.025, 0.080), (0.025, 0.120)]


def test_stiffness_is_learned_within_10_percent_across_radius_and_length(tmp_path):
    # Segments the presets never use, each in a skin made for it (write_segment_skins), each with
    # the K_b its material and radius give (segment_stiffness). The offset comes from the skin's
    # slack and the learned geometry: a fixed 0.4 1/m read the 15 x 80 mm segment 17 % high and
    # the 25 x 120 mm one 13 % low.
    figures = []
    for radius, length in CORNERS:
        directory = tmp_path / f'r{radius * 1e3:.0f}l{length * 1e3:.0f}'
        directory.mkdir()
        nominal, true = write_segment_skins(directory, radius, length)
        truth = segment_stiffness('dragon_skin_10_slow', radius)
        path = write_experiment(directory, 'corner', skin=str(nominal), truth={
            'radius': radius, 'length': length, 'bending_stiffness': truth, 'skin': str(true)})
        learned = learn(path, seed=3)
        error = learned.stiffness / truth - 1.0
        figures.append(f'{radius * 1e3:.0f} mm x {length * 1e3:.0f} mm: K_b '
                       f'{learned.stiffness * 1e3:.1f} kN mm^2, true {truth * 1e3:.1f} '
                       f'({error:+.1%}), {learned.duration:.2f} s')
        assert learned.geometry.radius == pytest.approx(radius, abs=0.5e-3)
        assert learned.geometry.length == pytest.approx(length, abs=1.0e-3)
        assert all(s.accepted for s in learned.samples), figures[-1]
        assert abs(error) < 0.10, figures[-1]
    print('\n'.join(figures))
