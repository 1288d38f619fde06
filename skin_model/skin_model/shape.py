"""
The shape of a constant-curvature stack: frames along each segment's arc, its backbone, its skin.

Built on ``kinematics.segment_transform`` and ``kinematics.stack_transforms``, the forward
kinematics the controllers use, so what a viewer draws is what the tip controller computes: the
frame at arc length s of a segment is ``segment_transform(kappa_x, kappa_y, s)``, and the stack's
segment bases are the tips ``stack_transforms`` gives. Frames are 4x4 homogeneous poses in the
stack's base frame (z along the unbent axis), lengths in m, curvatures in 1/m.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from skin_model.kinematics import stack_transforms
from skin_model.validation import finite, FloatArray, positive

#: Fewest points that describe an arc: its base and its tip.
MIN_SAMPLES = 2


def _samples(samples: int) -> int:
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer):
        raise ValueError(f'samples must be an integer count of points, got {samples!r}')
    if samples < MIN_SAMPLES:
        raise ValueError(f'samples must be >= {MIN_SAMPLES} points (base and tip), got {samples}')
    return int(samples)


def arc_frames(kappa_x: float, kappa_y: float, length: float, samples: int) -> FloatArray:
    """
    Poses along a constant-curvature segment, in its base frame: shape (samples, 4, 4).

    Frame k is the pose at arc length s_k = k l / (samples - 1), the one ``segment_transform``
    gives for a segment of length s_k: a rotation by theta = |kappa| s about the bending axis
    n = (kappa_x, kappa_y) / |kappa| (Rodrigues), and the point (sin theta / kappa) z +
    ((1 - cos theta) / kappa) (n x z). Frame 0 is the identity, the last one the segment's tip.
    """
    kappa_x = finite('kappa_x', kappa_x, '1/m')
    kappa_y = finite('kappa_y', kappa_y, '1/m')
    length = positive('length', length, 'm')
    count = _samples(samples)
    arc = np.linspace(0.0, length, count)
    frames = np.zeros((count, 4, 4))
    frames[:, 3, 3] = 1.0
    kappa = math.hypot(kappa_x, kappa_y)
    if kappa * length < 1e-9:
        # Straight to within rounding: segment_transform draws it straight as well.
        frames[:, 0, 0] = frames[:, 1, 1] = frames[:, 2, 2] = 1.0
        frames[:, 2, 3] = arc
        return frames
    nx, ny = kappa_x / kappa, kappa_y / kappa
    theta = kappa * arc
    c, s = np.cos(theta), np.sin(theta)
    # 1 - cos theta as 2 sin^2(theta / 2), as segment_transform computes it.
    v = 2.0 * np.sin(0.5 * theta) ** 2
    frames[:, 0, 0] = c + nx * nx * v
    frames[:, 0, 1] = nx * ny * v
    frames[:, 0, 2] = ny * s
    frames[:, 1, 0] = nx * ny * v
    frames[:, 1, 1] = c + ny * ny * v
    frames[:, 1, 2] = -nx * s
    frames[:, 2, 0] = -ny * s
    frames[:, 2, 1] = nx * s
    frames[:, 2, 2] = c
    frames[:, 0, 3] = ny * v / kappa
    frames[:, 1, 3] = -nx * v / kappa
    frames[:, 2, 3] = s / kappa
    return frames


def backbone(kappa_x: float, kappa_y: float, length: float, samples: int) -> FloatArray:
    """Points along a segment's central axis in its base frame, base to tip: (samples, 3), m."""
    return arc_frames(kappa_x, kappa_y, length, samples)[:, :3, 3].copy()


def surface_line(frames: FloatArray, direction: tuple[float, float], radius: float) -> FloatArray:
    """
    Return the line on the surface at ``direction`` around the axis, through ``frames``.

    ``direction`` is a unit (x, y) position in the cross-section (kinematics.SENSOR_DIRECTIONS for
    the sensors and actuators); the line stays at ``radius`` (m) from the backbone in each frame's
    cross-section. Returns (samples, 3) points in the frames' parent frame.
    """
    radius = positive('radius', radius, 'm')
    dx = finite('direction[0]', direction[0], '(unit vector)')
    dy = finite('direction[1]', direction[1], '(unit vector)')
    offset = np.array([dx * radius, dy * radius, 0.0])
    points: FloatArray = frames[:, :3, 3] + frames[:, :3, :3] @ offset
    return points


@dataclass(frozen=True)
class SegmentShape:
    """One segment of a stack: its frames along the arc, in the stack's base frame."""

    kappa_x: float  # 1/m
    kappa_y: float  # 1/m
    length: float  # m
    frames: FloatArray  # (samples, 4, 4)

    @property
    def base(self) -> FloatArray:
        """Pose of the segment's base (the previous segment's tip) in the stack's base frame."""
        pose: FloatArray = self.frames[0]
        return pose

    @property
    def tip(self) -> FloatArray:
        """Pose of the segment's tip in the stack's base frame."""
        pose: FloatArray = self.frames[-1]
        return pose

    @property
    def backbone(self) -> FloatArray:
        """Points along the central axis, base to tip, in the stack's base frame: (samples, 3)."""
        points: FloatArray = self.frames[:, :3, 3]
        return points


def stack_shape(
    curvatures: Sequence[tuple[float, float]], lengths: Sequence[float], samples: int
) -> list[SegmentShape]:
    """
    Shape of each segment of a stack (segment 0 at the base), in the stack's base frame.

    Segment i starts at the tip of segment i - 1 as ``stack_transforms`` places it, and its frames
    are that base pose times ``arc_frames`` of its own curvature and length.
    """
    tips = stack_transforms(curvatures, lengths)  # checks counts and values, naming the segment
    shapes = []
    base = np.eye(4)
    for index, ((kx, ky), length) in enumerate(zip(curvatures, lengths, strict=True)):
        try:
            local = arc_frames(kx, ky, length, samples)
        except ValueError as error:
            raise ValueError(f'segment {index}: {error}') from None
        frames = np.einsum('ij,njk->nik', base, local)
        # The tip is the forward kinematics' own product, not a re-derived one.
        frames[-1] = tips[index]
        shapes.append(SegmentShape(float(kx), float(ky), float(length), frames))
        base = tips[index]
    return shapes


def quaternion(rotation: FloatArray) -> tuple[float, float, float, float]:
    """
    Return the unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation (Shepperd's method).

    The largest of the four squared components is found first and the others divided by it, so no
    rotation angle loses precision.
    """
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape[0] < 3 or m.shape[1] < 3:
        raise ValueError(f'rotation must be a 3x3 matrix, got shape {m.shape}')
    if not np.all(np.isfinite(m[:3, :3])):
        raise ValueError('rotation must be finite')
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    diagonal = (m[0, 0], m[1, 1], m[2, 2])
    if trace >= max(diagonal):
        w = 0.5 * math.sqrt(max(0.0, 1.0 + trace))
        x = (m[2, 1] - m[1, 2]) / (4.0 * w)
        y = (m[0, 2] - m[2, 0]) / (4.0 * w)
        z = (m[1, 0] - m[0, 1]) / (4.0 * w)
    elif diagonal[0] >= diagonal[1] and diagonal[0] >= diagonal[2]:
        x = 0.5 * math.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2]))
        w = (m[2, 1] - m[1, 2]) / (4.0 * x)
        y = (m[0, 1] + m[1, 0]) / (4.0 * x)
        z = (m[0, 2] + m[2, 0]) / (4.0 * x)
    elif diagonal[1] >= diagonal[2]:
        y = 0.5 * math.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2]))
        w = (m[0, 2] - m[2, 0]) / (4.0 * y)
        x = (m[0, 1] + m[1, 0]) / (4.0 * y)
        z = (m[1, 2] + m[2, 1]) / (4.0 * y)
    else:
        z = 0.5 * math.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2]))
        w = (m[1, 0] - m[0, 1]) / (4.0 * z)
        x = (m[0, 2] + m[2, 0]) / (4.0 * z)
        y = (m[1, 2] + m[2, 1]) / (4.0 * z)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    sign = 1.0 if w >= 0.0 else -1.0
    return (sign * x / norm, sign * y / norm, sign * z / norm, sign * w / norm)
