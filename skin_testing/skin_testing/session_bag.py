"""A rosbag2 MCAP bag of a two-segment session, written by rosbags: the viewer's test input."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

from skin_ros.names import (
    CURVATURE,
    CURVATURE_REFERENCE,
    GEOMETRY,
    GROUND_TRUTH_CURVATURE,
    PRESSURE_MEASURED,
    SegmentNames,
)
from skin_testing.workspace import REPO

INTERFACES = REPO / 'skin_interfaces' / 'msg'
SEGMENTS = ('seg0', 'seg1')
START_NS = 1_700_000_000_000_000_000
DURATION = 4.0  # s
RADIUS, LENGTH = 0.016, 0.095  # the geometry the bag's estimator "measured"


def bend(segment: str, t: float) -> tuple[float, float]:
    """Return the curvature (1/m) of ``segment`` at ``t`` s into the session."""
    if segment == 'seg0':
        return (2.0 * math.sin(t), 0.5)
    return (-1.0, 3.0 * math.cos(t))


def write_bag(path: Path) -> dict[str, int]:
    """
    Write a rosbag2 MCAP bag of a two-segment session at ``path``; return its counts by topic.

    Written the way rosbag2 writes one.
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for name in ('SegmentGeometry', 'SegmentModel'):
        typestore.register(get_types_from_msg((INTERFACES / f'{name}.msg').read_text(),
                                              f'skin_interfaces/msg/{name}'))
    types = typestore.types
    header = types['std_msgs/msg/Header']
    stamp = types['builtin_interfaces/msg/Time']
    vector = types['geometry_msgs/msg/Vector3']
    vector_stamped = types['geometry_msgs/msg/Vector3Stamped']
    array = types['std_msgs/msg/Float64MultiArray']
    layout = types['std_msgs/msg/MultiArrayLayout']
    dimension = types['std_msgs/msg/MultiArrayDimension']
    geometry = types['skin_interfaces/msg/SegmentGeometry']
    counts: dict[str, int] = {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        def connection(topic: str, msgtype: str) -> Any:
            return writer.add_connection(topic, msgtype, typestore=typestore)

        rows: list[tuple[int, Any, Any]] = []
        for s in SEGMENTS:
            names = SegmentNames('skin', s)
            conns = {what: connection(names(what), kind) for what, kind in (
                (CURVATURE, 'geometry_msgs/msg/Vector3Stamped'),
                (GROUND_TRUTH_CURVATURE, 'geometry_msgs/msg/Vector3Stamped'),
                (CURVATURE_REFERENCE, 'geometry_msgs/msg/Vector3Stamped'),
                (PRESSURE_MEASURED, 'std_msgs/msg/Float64MultiArray'),
                (GEOMETRY, 'skin_interfaces/msg/SegmentGeometry'))}
            head = header(stamp=stamp(sec=START_NS // 10**9, nanosec=0), frame_id=names.frame)
            rows.append((START_NS, conns[GEOMETRY], geometry(
                header=head, radius=RADIUS, length=LENGTH, rest_lengths=np.full(4, LENGTH),
                curvature_offset=0.4)))
            for k in range(int(DURATION * 100) + 1):
                t_ns = START_NS + 5_000_000 + k * 10_000_000
                t = (t_ns - START_NS) * 1e-9
                head = header(stamp=stamp(sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                              frame_id=names.frame)
                kx, ky = bend(s, t)
                rows.append((t_ns, conns[CURVATURE], vector_stamped(
                    header=head, vector=vector(x=kx, y=ky, z=0.0))))
                rows.append((t_ns + 1000, conns[GROUND_TRUTH_CURVATURE], vector_stamped(
                    header=head, vector=vector(x=kx * 1.05, y=ky * 1.05, z=0.0))))
                rows.append((t_ns + 2000, conns[PRESSURE_MEASURED], array(
                    layout=layout(dim=[dimension(label='actuator', size=4, stride=4)],
                                  data_offset=0),
                    data=np.array([0.0, 1e5 * t / DURATION, 0.0, 2e4]))))
                if k % 5 == 0:
                    rows.append((t_ns + 3000, conns[CURVATURE_REFERENCE], vector_stamped(
                        header=head, vector=vector(x=1.0, y=0.0, z=0.0))))
        for t_ns, conn, msg in sorted(rows, key=lambda row: row[0]):
            writer.write(conn, t_ns, typestore.serialize_cdr(msg, conn.msgtype))
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts
