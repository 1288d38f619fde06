"""What the skin's sensors physically measure: lengths from the bend, the slack and the radius."""

from __future__ import annotations

from skin_model.geometry import horizontal_length
from skin_model.kinematics import line_lengths
from skin_sim.presets import SkinPreset


def fabric_length(kinematic: float, installed: float, slack: float, buckle_ratio: float) -> float:
    """
    Length (m) a vertical sensor really has when the line it is sewn along is ``kinematic`` long.

    Elongating, the fabric first takes up its dead band ``slack`` before it pulls the sensor:
    measured = installed + max(0, elongation - slack). That is a constant curvature offset (2018 Eq
    5): on the papers' 100 mm x 17.5 mm segment the default 0.7 mm slack under-reads every bend by
    0.7 mm / (100 mm * 17.5 mm) = 0.4 1/m, and bends below it are not seen at all; the estimator
    derives the same slack / (l r) from the skin file and the learned geometry (docs/design.md §5).
    Compressed, the sensor goes slack or buckles (2018 §II-A): it keeps about its installed
    length, shortened only by ``buckle_ratio`` of the compression, and says nothing reliable
    about the bend.
    """
    elongation = kinematic - installed
    if elongation >= 0.0:
        return installed + max(0.0, elongation - slack)
    return installed + buckle_ratio * elongation


def vertical_lengths(
    kappa_x: float, kappa_y: float, length: float, radius: float, skin: SkinPreset
) -> tuple[float, float, float, float]:
    """
    Lengths (m) of the four vertical sensors on a segment bent by (kappa_x, kappa_y).

    Each follows its line at the segment radius plus the skin's standoff (2019 Eqs 1, 6), through
    the fabric's slack; it is installed at the segment's rest length and saturates at full stretch
    (its calibration's linear_max).
    """
    lines = line_lengths(kappa_x, kappa_y, length, radius + skin.spec.sensor_standoff)
    out = [
        min(
            fabric_length(line, length, skin.spec.slack, skin.buckle_ratio),
            calibration.linear_max,
        )
        for line, calibration in zip(lines, skin.spec.vertical, strict=True)
    ]
    return out[0], out[1], out[2], out[3]


def horizontal_lengths(radius: float, skin: SkinPreset) -> tuple[float, float]:
    """Lengths (m) of the two horizontal sensors: 2019 Eq 4 with the Delta_skin spring."""
    length = horizontal_length(radius, skin.spec.tab_length, skin.spec.stretch)
    h1, h2 = (min(length, calibration.linear_max) for calibration in skin.spec.horizontal)
    return h1, h2


def sensor_lengths(
    kappa_x: float, kappa_y: float, length: float, radius: float, skin: SkinPreset
) -> tuple[float, ...]:
    """All six sensor lengths [v1..v4, h1, h2] in m, noise-free."""
    return vertical_lengths(kappa_x, kappa_y, length, radius, skin) + horizontal_lengths(
        radius, skin
    )


class SkinReader:
    """
    The sensors of one skin on one segment, set up once so a reading costs microseconds.

    It computes exactly what sensor_lengths does: the vertical lines are 2019 Eq 6, affine in the
    curvature, so their coefficients are read off skin_model's line_lengths; the horizontal
    lengths depend only on the radius and are computed once with horizontal_length.
    """

    def __init__(self, length: float, radius: float, skin: SkinPreset) -> None:
        self.length = length
        self.radius = radius
        self.skin = skin
        line_radius = radius + skin.spec.sensor_standoff
        rest = line_lengths(0.0, 0.0, length, line_radius)
        along_x = line_lengths(1.0, 0.0, length, line_radius)
        along_y = line_lengths(0.0, 1.0, length, line_radius)
        self._lines = tuple(
            (rest[i], along_x[i] - rest[i], along_y[i] - rest[i], c.linear_max)
            for i, c in enumerate(skin.spec.vertical)
        )
        self._horizontal = horizontal_lengths(radius, skin)
        self._calibrations = skin.spec.sensors

    def lengths(self, kappa_x: float, kappa_y: float) -> list[float]:
        """Return the six sensor lengths [v1..v4, h1, h2] in m, noise-free (as sensor_lengths)."""
        installed = self.length
        slack = self.skin.spec.slack
        buckle = self.skin.buckle_ratio
        out = []
        for rest, ax, ay, linear_max in self._lines:
            line = rest + ax * kappa_x + ay * kappa_y
            out.append(min(fabric_length(line, installed, slack, buckle), linear_max))
        out.extend(self._horizontal)
        return out

    def counts(self, kappa_x: float, kappa_y: float) -> list[float]:
        """Return the noise-free counts (IC) of the six sensors through their true calibrations."""
        return [
            c.counts(length)
            for c, length in zip(self._calibrations, self.lengths(kappa_x, kappa_y), strict=True)
        ]
