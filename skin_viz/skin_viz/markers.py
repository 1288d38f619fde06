"""
The stack as visualization_msgs/MarkerArray for RViz and Foxglove, and its tips as PoseStamped.

Per segment i of the scene: ``estimated`` (id i) and ``true`` (id i) are LINE_STRIPs along the
backbone as the forward kinematics gives it, as wide as the segment (scale.x = 2 r: RViz and
Foxglove draw a line strip that wide, a tube of the segment's radius); ``actuators`` (ids 4 i + k)
are four narrow strips on the estimated tube's surface at each actuator's place around the axis,
coloured by its measured pressure (light grey at 0 Pa to red at max_pressure, black when unknown);
``target`` (id 0) is the tip target. Ids never change between updates, and a marker that is no
longer drawn (its segment disappeared) is sent once with DELETE.
"""

from __future__ import annotations

from collections.abc import Iterable
import math

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PoseStamped
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from skin_model.kinematics import SENSOR_DIRECTIONS
from skin_model.shape import quaternion, surface_line
from skin_model.validation import FloatArray
from skin_ros.names import base_frame
from skin_viz.scene import ESTIMATED, Scene, ShownSegment, TRUE

#: Marker namespaces (ns): one id space each.
ESTIMATED_NS = ESTIMATED
TRUE_NS = TRUE
ACTUATORS_NS = 'actuators'
TARGET_NS = 'target'
#: RGBA of the estimated and the true shape (matplotlib's tab:blue and tab:orange).
ESTIMATED_COLOUR = (0.122, 0.467, 0.706, 0.85)
TRUE_COLOUR = (1.0, 0.498, 0.055, 0.55)
TARGET_COLOUR = (0.173, 0.627, 0.173, 1.0)
#: Pressure colour scale: light grey at 0 Pa, red at max_pressure; black for an unknown reading.
NO_PRESSURE = (0.85, 0.85, 0.85)
FULL_PRESSURE = (0.84, 0.15, 0.16)
UNKNOWN_PRESSURE = (0.0, 0.0, 0.0)
#: Width of an actuator strip and diameter of the target, as fractions of the segment radius.
STRIP_WIDTH = 0.35
TARGET_SIZE = 0.6


def stamp(seconds: float) -> Time:
    """Return ``seconds`` (>= 0) as a builtin_interfaces/Time."""
    return stamp_ns(round(seconds * 1e9))


def stamp_ns(nanoseconds: int) -> Time:
    """Return ``nanoseconds`` (>= 0) as a builtin_interfaces/Time, exactly."""
    nanoseconds = max(0, nanoseconds)
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def pressure_colour(pressure: float, max_pressure: float) -> tuple[float, float, float]:
    """RGB of an actuator at ``pressure`` (Pa) on the scale 0 .. ``max_pressure`` (Pa)."""
    if not math.isfinite(pressure):
        return UNKNOWN_PRESSURE
    fraction = min(max(pressure / max_pressure, 0.0), 1.0)
    return (NO_PRESSURE[0] + fraction * (FULL_PRESSURE[0] - NO_PRESSURE[0]),
            NO_PRESSURE[1] + fraction * (FULL_PRESSURE[1] - NO_PRESSURE[1]),
            NO_PRESSURE[2] + fraction * (FULL_PRESSURE[2] - NO_PRESSURE[2]))


def _points(points: FloatArray) -> list[Point]:
    return [Point(x=x, y=y, z=z) for x, y, z in points.tolist()]


def _strip(ns: str, marker_id: int, frame: str, when: Time, points: FloatArray, width: float,
           colour: tuple[float, ...]) -> Marker:
    marker = Marker(ns=ns, id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD)
    marker.header.frame_id = frame
    marker.header.stamp = when
    marker.pose.orientation.w = 1.0
    marker.scale.x = width
    r, g, b = colour[:3]
    marker.color = ColorRGBA(r=r, g=g, b=b, a=colour[3] if len(colour) > 3 else 1.0)
    marker.points = _points(points)
    marker.lifetime = Duration()  # forever: a segment that goes away is deleted explicitly
    return marker


class MarkerBuilder:
    """Builds each update's MarkerArray and remembers what is shown, to delete what goes away."""

    def __init__(self, robot: str, max_pressure: float) -> None:
        # Every marker is in the robot's base frame, the base of segment 0.
        self.frame = base_frame(robot)
        self.max_pressure = max_pressure
        self._shown: dict[tuple[str, int], Marker] = {}

    def update(self, scene: Scene, now: float, truth: bool = True) -> MarkerArray:
        """Every marker of the scene at ``now`` (s), then a DELETE for each that went away."""
        markers: list[Marker] = []
        when = stamp(now)
        estimated = scene.shown(ESTIMATED, now)
        for shown in estimated:
            markers.append(self._tube(ESTIMATED_NS, shown, ESTIMATED_COLOUR))
            markers.extend(self._actuators(shown, scene, now, when))
        if truth:
            markers.extend(self._tube(TRUE_NS, shown, TRUE_COLOUR)
                           for shown in scene.shown(TRUE, now))
        if scene.target is not None and scene.fresh(scene.target_received, now):
            size = TARGET_SIZE * scene.segments[-1].radius * 2.0
            target = Marker(ns=TARGET_NS, id=0, type=Marker.SPHERE, action=Marker.ADD)
            target.header.frame_id = self.frame
            target.header.stamp = when
            target.pose.position = Point(x=scene.target[0], y=scene.target[1],
                                         z=scene.target[2])
            target.pose.orientation.w = 1.0
            target.scale.x = target.scale.y = target.scale.z = size
            r, g, b, a = TARGET_COLOUR
            target.color = ColorRGBA(r=r, g=g, b=b, a=a)
            markers.append(target)
        current = {(m.ns, m.id): m for m in markers}
        gone = [key for key in self._shown if key not in current]
        for ns, marker_id in gone:
            deleted = Marker(ns=ns, id=marker_id, action=Marker.DELETE)
            deleted.header.frame_id = self.frame
            deleted.header.stamp = when
            markers.append(deleted)
        self._shown = current
        return MarkerArray(markers=markers)

    def _tube(self, ns: str, shown: ShownSegment, colour: tuple[float, ...]) -> Marker:
        # Stamped with the curvature sample it was drawn from, so a reader can tell which.
        return _strip(ns, shown.index, self.frame, stamp_ns(shown.sample.stamp),
                      shown.shape.backbone, 2.0 * shown.state.radius, colour)

    def _actuators(self, shown: ShownSegment, scene: Scene, now: float,
                   when: Time) -> Iterable[Marker]:
        state = shown.state
        fresh = state.pressures is not None and scene.fresh(state.pressures_received, now)
        pressures = state.pressures if fresh and state.pressures else (math.nan,) * 4
        # Just outside the tube, so the strips show on its surface from every side.
        radius = state.radius * (1.0 + 0.5 * STRIP_WIDTH)
        for k, direction in enumerate(SENSOR_DIRECTIONS):
            line = surface_line(shown.shape.frames, direction, radius)
            yield _strip(ACTUATORS_NS, 4 * shown.index + k, self.frame, when, line,
                         STRIP_WIDTH * state.radius,
                         pressure_colour(pressures[k], self.max_pressure))


def tip_pose(frame: str, pose: FloatArray, when: int) -> PoseStamped:
    """Return a 4x4 ``pose`` as a PoseStamped in ``frame``, stamped ``when`` (ns)."""
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = stamp_ns(when)
    x, y, z = (float(v) for v in np.asarray(pose)[:3, 3])
    msg.pose.position = Point(x=x, y=y, z=z)
    qx, qy, qz, qw = quaternion(pose[:3, :3])
    msg.pose.orientation.x, msg.pose.orientation.y = qx, qy
    msg.pose.orientation.z, msg.pose.orientation.w = qz, qw
    return msg
