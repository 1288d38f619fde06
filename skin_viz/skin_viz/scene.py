"""
What the viewer knows of a stack, per segment, and the shape of the stack that gives.

Per segment: the latest curvature, ground truth, reference, pressures and geometry.

Plain Python (no rclpy): the ``viz`` node feeds it from its subscriptions and ``rrd`` from a bag,
so a live view and a converted bag are drawn by the same code. Times are seconds on whatever clock
the feeder uses (the node's ROS clock, a bag's log time); a segment whose curvature is older than
``stale_after`` has disappeared, and with it every segment above it, whose base is unknown.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

from skin_model.shape import SegmentShape, stack_shape
from skin_model.validation import finite, positive

#: The two shapes a scene draws: from the estimator's curvature and from the sim's ground truth.
ESTIMATED = 'estimated'
TRUE = 'true'
KINDS = (ESTIMATED, TRUE)


@dataclass(frozen=True)
class Sample:
    """A curvature (kappa_x, kappa_y, 1/m) with its header stamp (ns) and when it arrived (s)."""

    x: float
    y: float
    stamp: int  # ns, exactly as the message had it: a reader finds the sample by it
    received: float


@dataclass
class SegmentState:
    name: str
    radius: float  # m: the learned one once a geometry or model arrives, the nominal before
    length: float  # m
    geometry_source: str = 'nominal'
    estimated: Sample | None = None
    true: Sample | None = None
    reference: Sample | None = None
    pressures: tuple[float, ...] | None = None  # Pa, actuators 1..4; NaN = no reading
    pressures_received: float = -math.inf

    def sample(self, kind: str) -> Sample | None:
        return self.estimated if kind == ESTIMATED else self.true


@dataclass(frozen=True)
class ShownSegment:
    """A segment as drawn: its index in the stack, its state and its shape."""

    index: int
    state: SegmentState
    sample: Sample
    shape: SegmentShape


def _curvature(kind: str, x: float, y: float, stamp: int, now: float) -> Sample:
    if isinstance(stamp, bool) or not isinstance(stamp, int) or stamp < 0:
        raise ValueError(f'{kind} stamp must be a whole number of ns >= 0, got {stamp!r}')
    return Sample(finite(f'{kind} kappa_x', x, '1/m'), finite(f'{kind} kappa_y', y, '1/m'),
                  stamp, finite('receipt time', now, 's'))


class Scene:
    """The segments of one robot, base first, and what has been heard of them."""

    def __init__(self, robot: str, segments: Sequence[tuple[str, float, float]], samples: int,
                 stale_after: float) -> None:
        if not segments:
            raise ValueError('a scene needs at least one segment (name, radius m, length m)')
        self.robot = robot
        self.samples = samples
        self.stale_after = positive('stale_after', stale_after, 's')
        self.segments = [SegmentState(name, positive(f'{name} radius', radius, 'm'),
                                      positive(f'{name} length', length, 'm'))
                         for name, radius, length in segments]
        self._by_name = {s.name: s for s in self.segments}
        if len(self._by_name) != len(self.segments):
            raise ValueError(f'segment names must differ, got {[s.name for s in self.segments]}')
        #: Tip target (x, y, z, m, in the robot's base frame) and when it arrived.
        self.target: tuple[float, float, float] | None = None
        self.target_received = -math.inf

    def segment(self, name: str) -> SegmentState:
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f'unknown segment {name!r}; the scene has '
                             f'{[s.name for s in self.segments]}') from None

    # --- input: each refuses what is not finite, naming the field and unit -------------------
    def set_curvature(self, name: str, kind: str, x: float, y: float, stamp: int,
                      now: float) -> None:
        segment = self.segment(name)
        sample = _curvature(kind, x, y, stamp, now)
        if kind == ESTIMATED:
            segment.estimated = sample
        elif kind == TRUE:
            segment.true = sample
        else:
            raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')

    def set_reference(self, name: str, x: float, y: float, stamp: int, now: float) -> None:
        self.segment(name).reference = _curvature('reference', x, y, stamp, now)

    def set_pressures(self, name: str, values: Sequence[float], now: float) -> None:
        if len(values) != 4:
            raise ValueError(f'pressures: expected 4 values in Pa, got {len(values)}')
        segment = self.segment(name)
        # NaN is the stack's mark of a failed reading and is kept as such (drawn as unknown).
        segment.pressures = tuple(float(v) if math.isfinite(v) else math.nan for v in values)
        segment.pressures_received = now

    def set_geometry(self, name: str, radius: float, length: float, source: str) -> None:
        segment = self.segment(name)
        segment.radius = positive(f'{name} geometry radius', radius, 'm')
        segment.length = positive(f'{name} geometry length', length, 'm')
        segment.geometry_source = source

    def set_target(self, x: float, y: float, z: float, now: float) -> None:
        self.target = (finite('target x', x, 'm'), finite('target y', y, 'm'),
                       finite('target z', z, 'm'))
        self.target_received = now

    # --- output ------------------------------------------------------------------------------
    def fresh(self, received: float, now: float) -> bool:
        return now - received <= self.stale_after

    def shown(self, kind: str, now: float) -> list[ShownSegment]:
        """
        Return the segments of ``kind`` drawn at ``now``, with their shapes.

        The stack from the base up to the first segment without a fresh curvature, shaped by the
        forward kinematics.
        """
        chain: list[tuple[SegmentState, Sample]] = []
        for segment in self.segments:
            sample = segment.sample(kind)
            if sample is None or not self.fresh(sample.received, now):
                break
            chain.append((segment, sample))
        if not chain:
            return []
        shapes = stack_shape([(s.x, s.y) for _, s in chain], [seg.length for seg, _ in chain],
                             self.samples)
        return [ShownSegment(index, segment, sample, shape)
                for index, ((segment, sample), shape) in enumerate(zip(chain, shapes,
                                                                       strict=True))]
