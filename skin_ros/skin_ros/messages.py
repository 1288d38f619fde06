"""docs/design.md §3-4 messages built and read back: curvature, segment geometry and model."""

# Beside skin_ros.arrays (the labelled arrays): every node builds and reads these messages here,
# so a field is filled one way. Readers take any message with the fields, rclpy's or one rosbags
# decoded from a bag; the values they return are skin_model's (skin_model.segment_model).

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any, TYPE_CHECKING

from skin_model.segment_model import Geometry, Model, Stiffness

# The builders import their message class where they build it: a bag reader takes the readers
# alone and should not pay for rclpy's message modules.
if TYPE_CHECKING:
    from geometry_msgs.msg import Vector3Stamped

    from skin_interfaces.msg import SegmentGeometry as SegmentGeometryMsg
    from skin_interfaces.msg import SegmentModel as SegmentModelMsg


# --- curvature: geometry_msgs/Vector3Stamped, x = kappa_x, y = kappa_y, z = 0 ------------------
def curvature_message(stamp: Any, frame_id: str,
                      curvature: Sequence[float]) -> Vector3Stamped:
    """Return (kappa_x, kappa_y) 1/m as a curvature message stamped ``stamp`` in ``frame_id``."""
    from geometry_msgs.msg import Vector3Stamped

    kappa_x, kappa_y = curvature
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y = float(kappa_x), float(kappa_y)
    return msg


def curvature_of(msg: Any) -> tuple[float, float]:
    """Return (kappa_x, kappa_y) of a curvature message as it is, unchecked (1/m)."""
    return float(msg.vector.x), float(msg.vector.y)


def curvature_values(msg: Vector3Stamped, radius: float) -> tuple[float, float]:
    """
    Return (kappa_x, kappa_y) of a curvature message, or raise ValueError naming value and unit.

    A segment of radius ``radius`` (m) cannot bend tighter than 1/r: its concave side would have
    no length left. A measured curvature beyond that is a broken estimate, not a bend, and a
    controller that took it in would answer it with a full-pressure kick of its PD terms.
    """
    kx, ky = msg.vector.x, msg.vector.y
    if not (math.isfinite(kx) and math.isfinite(ky)):
        raise ValueError(f'({kx}, {ky}) is not finite (1/m)')
    limit = 1.0 / radius
    if max(abs(kx), abs(ky)) > limit:
        raise ValueError(f'({kx:g}, {ky:g}) 1/m bends tighter than the segment is thick '
                         f'(|kappa| <= 1/r = {limit:.1f} 1/m)')
    return float(kx), float(ky)


# --- geometry: SegmentGeometry, and the same fields of SegmentModel and LearnGeometry ----------
def fill_geometry(msg: Any, geometry: Geometry) -> None:
    """Set the geometry fields of a SegmentGeometry, a SegmentModel or a LearnGeometry reply."""
    msg.radius = float(geometry.radius)
    msg.length = float(geometry.length)
    msg.rest_lengths = [float(x) for x in geometry.rest_lengths]
    msg.curvature_offset = float(geometry.curvature_offset)


def geometry_of(msg: Any) -> Geometry:
    """Return the geometry fields of ``msg`` (a SegmentGeometry or SegmentModel), unchecked."""
    return Geometry(float(msg.radius), float(msg.length),
                    tuple(float(x) for x in msg.rest_lengths), float(msg.curvature_offset))


def geometry_message(geometry: Geometry, stamp: Any, frame_id: str) -> SegmentGeometryMsg:
    """Return ``geometry`` as a SegmentGeometry stamped ``stamp`` in the segment's frame."""
    from skin_interfaces.msg import SegmentGeometry as SegmentGeometryMsg

    msg = SegmentGeometryMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    fill_geometry(msg, geometry)
    return msg


# --- model: SegmentModel ---------------------------------------------------------------------
def stiffness_of(msg: Any) -> Stiffness:
    """Return the bending stiffness fields of a SegmentModel, unchecked."""
    return Stiffness(float(msg.bending_stiffness), float(msg.bending_stiffness_std),
                     int(msg.stiffness_samples), int(msg.stiffness_source))


def model_of(msg: Any) -> Model:
    """
    Return a SegmentModel message's values, unchecked.

    ``model_of(msg).control_model(surfaces)`` is what feedforward needs of it (skin_model).
    """
    return Model(geometry_of(msg), stiffness_of(msg))


def model_message(model: Model, stamp: Any, frame_id: str) -> SegmentModelMsg:
    """Return ``model`` as a SegmentModel message stamped ``stamp`` in the segment's frame."""
    from skin_interfaces.msg import SegmentModel as SegmentModelMsg

    msg = SegmentModelMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    fill_geometry(msg, model.geometry)
    stiffness = model.stiffness
    msg.bending_stiffness = float(stiffness.value)
    msg.bending_stiffness_std = float(stiffness.std)
    msg.stiffness_samples = int(stiffness.samples)
    msg.stiffness_source = int(stiffness.source)
    return msg

