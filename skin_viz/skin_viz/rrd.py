"""
``rrd``: convert a recorded session (a rosbag2 bag) to a Rerun ``.rrd``, to browse it as live.

The bag's stack topics are fed, in log-time order, to the same ``Scene`` the ``viz`` node keeps
and logged through the same ``RerunView``: every curvature, reference, ground-truth and pressure
message as a point of its series, and the 3D stack every 1/rate s of bag time. The timeline is the
bag's log time, so the recording spans the bag. Types the bag defines itself (skin_interfaces) are
read from the definitions stored in it.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
import math
from pathlib import Path
import re
import sys
import time
from typing import Any

from skin_model.config import ConfigError, load_experiment
from skin_ros.arrays import nanoseconds_of
from skin_ros.messages import curvature_of
from skin_ros.names import (
    CURVATURE,
    CURVATURE_REFERENCE,
    GEOMETRY,
    GROUND_TRUTH_CURVATURE,
    MODEL,
    PRESSURE_MEASURED,
    split_robot_name,
    split_segment_name,
    TIP_TARGET,
)
from skin_viz.scene import ESTIMATED, Scene, TRUE

#: The stack topics a bag may hold, per segment: what each one feeds.
_SEGMENT_TOPICS = (CURVATURE, GROUND_TRUTH_CURVATURE, CURVATURE_REFERENCE, PRESSURE_MEASURED,
                   GEOMETRY, MODEL)
#: What stands for the robot's tip target among the feeds.
_TARGET = 'target'
DEFAULT_RATE = 30.0  # Hz of bag time: 3D frames of the stack
DEFAULT_SAMPLES = 16
#: A curvature older than this (s of bag time) is no longer drawn, as in the node.
DEFAULT_STALE_AFTER = 0.5


class BagError(ValueError):
    """The bag cannot be read or holds nothing this converter draws."""


@dataclass(frozen=True)
class Conversion:
    output: Path
    robot: str
    segments: tuple[str, ...]
    messages: int
    start: float  # s, log time of the first message drawn
    end: float  # s, log time of the last one
    frames: int  # 3D frames logged
    seconds: float  # wall time the conversion took

    @property
    def speed(self) -> float:
        """Bag time converted per second of wall time (a multiple of real time)."""
        return (self.end - self.start) / self.seconds if self.seconds > 0 else math.inf


def _segment_key(name: str) -> tuple[str, int, str]:
    # seg2 before seg10: the stack's base first, as names number segments from the base.
    match = re.match(r'^(.*?)(\d+)$', name)
    return (match.group(1), int(match.group(2)), '') if match else (name, -1, name)


def _register_bag_types(reader: Any) -> None:
    from rosbags.typesys import get_types_from_msg

    missing: dict[str, Any] = {}
    for connection in reader.connections:
        if connection.msgtype in reader.typestore.types:
            continue
        msgdef = getattr(connection, 'msgdef', None)
        text = getattr(msgdef, 'data', msgdef)
        if not text:
            raise BagError(f'{connection.topic}: type {connection.msgtype} is neither known nor '
                           'defined in the bag')
        missing.update(get_types_from_msg(text, connection.msgtype))
    if missing:
        reader.typestore.register(missing)


def convert(bag: Path, output: Path, config: str = '', rate: float = DEFAULT_RATE,
            samples: int = DEFAULT_SAMPLES) -> Conversion:
    """Convert ``bag`` to ``output`` (.rrd); raise BagError when there is nothing to draw."""
    import rerun as rr
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores

    from skin_viz.rerun_view import RerunView

    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f'rate must be a positive number of frames per second (Hz), got {rate}')
    if not bag.exists():
        raise BagError(f'{bag}: no such bag')
    started = time.perf_counter()
    experiment = load_experiment(config or None)
    nominal = {s.name: (s.radius, s.length) for s in experiment.segments}
    fallback = (experiment.segments[0].radius, experiment.segments[0].length)
    reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY))
    try:
        reader.open()
    except Exception as error:  # rosbags raises its own error types for every kind of bad bag
        raise BagError(f'{bag}: not a readable bag: {error}') from None
    try:
        _register_bag_types(reader)
        feeds: dict[str, tuple[str, str, str]] = {}
        robots: set[str] = set()
        names: set[str] = set()
        for connection in reader.connections:
            parts = split_segment_name(connection.topic, _SEGMENT_TOPICS)
            if parts is not None:
                robots.add(parts[0])
                names.add(parts[1])
                feeds[connection.topic] = parts
            elif (target := split_robot_name(connection.topic, (TIP_TARGET,))) is not None:
                feeds[connection.topic] = (target[0], '', _TARGET)
        if not robots:
            raise BagError(f'{bag}: no stack topics (/<robot>/<segment>/curvature, ...) in it')
        if len(robots) > 1:
            raise BagError(f'{bag}: holds several robots ({", ".join(sorted(robots))}); '
                           'convert one bag per robot')
        robot = robots.pop()
        configured = [s.name for s in experiment.segments if s.name in names]
        order = configured + sorted(names - set(configured), key=_segment_key)
        scene = Scene(robot, [(n, *nominal.get(n, fallback)) for n in order], samples,
                      DEFAULT_STALE_AFTER)
        recording = rr.RecordingStream(f'skin_viz {robot}')
        recording.save(str(output))
        view = RerunView(recording, scene)
        connections = [c for c in reader.connections if c.topic in feeds]
        period = 1.0 / rate
        count = frames = 0
        start = end = math.nan
        next_frame = -math.inf
        for connection, timestamp, raw in reader.messages(connections=connections):
            now = timestamp * 1e-9
            msg = reader.deserialize(raw, connection.msgtype)
            robot_name, segment, what = feeds[connection.topic]
            if math.isnan(start):
                start = now
            end = now
            count += 1
            view.at(now)
            try:
                _feed(scene, view, segment, what, msg, now)
            except ValueError as error:
                print(f'rrd: {connection.topic} at {now:.3f} s skipped: {error}', file=sys.stderr)
                continue
            if now >= next_frame:
                view.stack(scene, now)
                frames += 1
                next_frame = now + period
        if count == 0:
            raise BagError(f'{bag}: its stack topics hold no messages')
        view.at(end)
        view.stack(scene, end)
        frames += 1
        recording.flush()
        recording.disconnect()
    finally:
        reader.close()
    return Conversion(output, robot, tuple(order), count, start, end, frames,
                      time.perf_counter() - started)


def _feed(scene: Scene, view: Any, segment: str, what: str, msg: Any, now: float) -> None:
    if what == CURVATURE:
        scene.set_curvature(segment, ESTIMATED, *curvature_of(msg),
                            nanoseconds_of(msg.header.stamp), now)
        view.curvature(segment, ESTIMATED, *curvature_of(msg))
    elif what == GROUND_TRUTH_CURVATURE:
        scene.set_curvature(segment, TRUE, *curvature_of(msg),
                            nanoseconds_of(msg.header.stamp), now)
        view.curvature(segment, TRUE, *curvature_of(msg))
    elif what == CURVATURE_REFERENCE:
        scene.set_reference(segment, *curvature_of(msg), nanoseconds_of(msg.header.stamp), now)
        view.curvature(segment, 'reference', *curvature_of(msg))
    elif what == PRESSURE_MEASURED:
        values = [float(v) for v in msg.data]
        scene.set_pressures(segment, values, now)
        view.pressures(segment, tuple(values))
    elif what in (GEOMETRY, MODEL):
        scene.set_geometry(segment, msg.radius, msg.length, what)
    elif what == _TARGET:
        scene.set_target(msg.point.x, msg.point.y, msg.point.z, now)


def _arguments(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='rrd', description='Convert a rosbag2 bag of a skin session to a Rerun .rrd.')
    parser.add_argument('bag', type=Path, help='the bag (a rosbag2 directory)')
    parser.add_argument('-o', '--output', type=Path,
                        help='the .rrd to write (default: <bag>.rrd beside the bag)')
    parser.add_argument('--config', default='', help='experiment YAML, for segment order and '
                        'nominal geometry (default: the packaged default)')
    parser.add_argument('--rate', type=float, default=DEFAULT_RATE,
                        help=f'3D frames per second of bag time, Hz (default {DEFAULT_RATE:g})')
    return parser.parse_args(list(argv))


def _ros_free(argv: Sequence[str]) -> Iterator[str]:
    # ros2 run may append --ros-args ...; they mean nothing to a converter.
    skipping = False
    for arg in argv:
        if arg == '--ros-args':
            skipping = True
        elif arg == '--':
            skipping = False
        elif not skipping:
            yield arg


def main(argv: Sequence[str] | None = None) -> None:
    args = _arguments(list(_ros_free(sys.argv[1:] if argv is None else argv)))
    output = args.output or args.bag.with_name(args.bag.name.rstrip('/') + '.rrd')
    try:
        result = convert(args.bag, output, args.config, args.rate)
    except (BagError, ConfigError, ValueError) as error:
        print(f'rrd: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    print(f'{result.output}: {result.robot} {", ".join(result.segments)}, {result.messages} '
          f'messages over {result.end - result.start:.1f} s, {result.frames} 3D frames, '
          f'{result.speed:.0f}x real time')
