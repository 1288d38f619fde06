"""Which topics a recorder takes: the robot's (docs/design.md §3), /diagnostics, /clock, or any."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import re

from skin_ros.names import (
    CLOCK,
    CURVATURE,
    CURVATURE_REFERENCE,
    DIAGNOSTICS,
    GEOMETRY,
    GROUND_TRUTH_CURVATURE,
    in_namespace,
    MODEL,
    OWNER,
    PARAMETER_EVENTS,
    PRESSURE_APPLIED,
    PRESSURE_COMMAND,
    PRESSURE_MEASURED,
    robot_namespace,
    SegmentNames,
    SENSORS_LENGTH,
    SENSORS_RAW,
)

#: Global topics of the stack the default set takes besides the robot's namespace: every node's
#: parameters (declared at start-up, then each change) are how a replay knows their settings.
GLOBAL_TOPICS = (DIAGNOSTICS, CLOCK, PARAMETER_EVENTS)


def hidden(name: str) -> bool:
    """Tell whether a topic is hidden (a name component starting with '_', e.g. _action)."""
    return any(part.startswith('_') for part in name.split('/'))


@dataclass(frozen=True)
class TopicSelection:
    """
    The topics to record.

    By default every topic under ``/<robot>/`` (the segments' streams, models, controller
    outputs, the robot's own topics) plus /diagnostics, /clock and /parameter_events when
    published. ``topics`` (absolute names) and ``pattern`` choose instead; ``everything`` takes
    every topic; ``exclude`` always wins. Hidden topics (``_action``, ``_private``) only with
    ``include_hidden``.
    """

    robot: str
    topics: frozenset[str] = frozenset()
    pattern: re.Pattern[str] | None = None
    exclude: re.Pattern[str] | None = None
    everything: bool = False
    include_hidden: bool = False

    @property
    def default(self) -> bool:
        return not (self.topics or self.pattern or self.everything)

    def wants(self, name: str) -> bool:
        if self.exclude is not None and self.exclude.search(name):
            return False
        if name in self.topics:
            return True  # named explicitly: hidden or not
        if hidden(name) and not self.include_hidden:
            return False
        if self.everything:
            return True
        if self.pattern is not None and self.pattern.search(name):
            return True
        return self.default and (in_namespace(name, robot_namespace(self.robot))
                                 or name in GLOBAL_TOPICS)

    def missing(self, seen: Iterable[str]) -> list[str]:
        """Return the topics named explicitly that are not among ``seen``."""
        return sorted(self.topics - set(seen))


#: The topics of every segment (docs/design.md §3), relative to /<robot>/<segment>: (type, QoS
#: kind).
SEGMENT_TOPICS = {
    SENSORS_RAW: ('std_msgs/msg/Float64MultiArray', 'stream'),
    SENSORS_LENGTH: ('std_msgs/msg/Float64MultiArray', 'stream'),
    CURVATURE: ('geometry_msgs/msg/Vector3Stamped', 'stream'),
    CURVATURE_REFERENCE: ('geometry_msgs/msg/Vector3Stamped', 'command'),
    PRESSURE_COMMAND: ('std_msgs/msg/Float64MultiArray', 'command'),
    PRESSURE_MEASURED: ('std_msgs/msg/Float64MultiArray', 'stream'),
    PRESSURE_APPLIED: ('std_msgs/msg/Float64MultiArray', 'stream'),
    GROUND_TRUTH_CURVATURE: ('geometry_msgs/msg/Vector3Stamped', 'stream'),
    GEOMETRY: ('skin_interfaces/msg/SegmentGeometry', 'latched'),
    MODEL: ('skin_interfaces/msg/SegmentModel', 'latched'),
    OWNER: ('std_msgs/msg/String', 'latched'),
}
#: The stack's global topics: (type, QoS kind).
STACK_TOPICS = {
    CLOCK: ('rosgraph_msgs/msg/Clock', 'clock'),
    DIAGNOSTICS: ('diagnostic_msgs/msg/DiagnosticArray', 'diagnostics'),
    PARAMETER_EVENTS: ('rcl_interfaces/msg/ParameterEvent', 'parameters'),
}


def known_topics(robot: str, segments: Iterable[str]) -> dict[str, tuple[str, str]]:
    """Return every docs/design.md §3 topic a stack of ``segments`` has, its type and QoS kind."""
    topics = dict(STACK_TOPICS)
    for segment in segments:
        names = SegmentNames(robot, segment)
        for name, spec in SEGMENT_TOPICS.items():
            topics[names(name)] = spec
    return topics
