"""docs/design.md §3 labelled arrays built and read back checked; header stamps in ns."""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any, TYPE_CHECKING

from skin_model.scheduling import NS_PER_S

if TYPE_CHECKING:
    from std_msgs.msg import Float64MultiArray

#: The dimension label of each array topic (docs/design.md §3).
SENSOR_LABEL = 'sensor'
ACTUATOR_LABEL = 'actuator'


def array_message(values: Sequence[float], label: str) -> Float64MultiArray:
    """
    Build a Float64MultiArray with one labelled dimension (docs/design.md §3 layouts).

    A value that is not finite goes out as NaN, the stack's one mark of "no valid reading".
    """
    # Imported here: the readers below take any message with the fields (one rosbags or
    # skin_bag.cdr decoded), and a bag reader should not pay for rclpy's message modules.
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    msg.data = [float(v) if math.isfinite(v) else math.nan for v in values]
    return msg


def array_values(msg: Float64MultiArray, label: str, size: int, unit: str) -> list[float]:
    """
    Return a docs/design.md §3 array's values, or raise ValueError naming layout, size and unit.

    The size is checked before anything is copied, so a huge array costs nothing. Values are not
    checked for finiteness here: NaN is how a failed sensor is reported.
    """
    dims = msg.layout.dim
    if dims and dims[0].label != label:
        raise ValueError(f'layout label must be {label!r}, got {dims[0].label[:40]!r}')
    count = len(msg.data)
    if count != size:
        raise ValueError(f'expected {size} values in {unit}, got {count}')
    return [float(v) for v in msg.data]


def nanoseconds_of(stamp: Any) -> int:
    """
    Return a builtin_interfaces/Time (a header's stamp) in integer nanoseconds.

    Any message with ``sec`` and ``nanosec`` will do: rclpy's, or one rosbags decoded from a bag.
    It is rclpy's ``Time.from_msg(stamp).nanoseconds`` without building a Time, on paths that
    take every 100 Hz sample.
    """
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)
