"""Every topic, service, action and frame name of the graph, built once from robot and segment."""

# The graph table of docs/design.md §3 in code: nodes, the session, the client, the viz node, the
# bag tools, the benches and the tests all take their names from here, so a name changes in one
# place. Pure Python (no rclpy): the bag tools and the tests import it without a ROS context.

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

# --- names relative to a segment's namespace /<robot>/<segment> (docs/design.md §3) -----------
SENSORS_RAW = 'sensors/raw'
SENSORS_LENGTH = 'sensors/length'
CURVATURE = 'curvature'
CURVATURE_REFERENCE = 'curvature/reference'
PRESSURE_COMMAND = 'pressure/command'
PRESSURE_MEASURED = 'pressure/measured'
PRESSURE_APPLIED = 'pressure/applied'
GEOMETRY = 'geometry'
MODEL = 'model'
GROUND_TRUTH_CURVATURE = 'ground_truth/curvature'
LEARN_GEOMETRY = 'learn_geometry'
LEARN_STIFFNESS = 'learn_stiffness'
#: Topic of the node that commands a segment's actuators ('' = nobody); written by the driver.
OWNER = 'actuation/owner'
#: Service through which the driver grants and takes back a segment's actuators.
CLAIM = 'actuation/claim'
#: Each segment's tip pose, estimated and (sim backend) true, in the robot's base frame.
TIP_POSE = 'tip/pose'
GROUND_TRUTH_TIP_POSE = 'ground_truth/tip/pose'

#: The default controller's node name; the controller's own names hang below its node name.
CONTROLLER = 'controller'
# Relative to the controller's node name (``<controller>/enable``, ``<controller>/error``, ...).
CONTROLLER_ENABLE = 'enable'
CONTROLLER_ERROR = 'error'
CONTROLLER_FEEDFORWARD = 'feedforward'
CONTROLLER_FEEDBACK = 'feedback'
CONTROLLER_REFERENCE = 'reference'
#: The controller's outputs, in the order the recorder and replay read them.
CONTROLLER_OUTPUTS = (CONTROLLER_ERROR, CONTROLLER_REFERENCE, CONTROLLER_FEEDFORWARD,
                      CONTROLLER_FEEDBACK)

# --- names relative to the robot's namespace /<robot> -----------------------------------------
ESTOP = 'estop'
RESET = 'reset'
TIP_TARGET = 'tip/target'
TIP_POSITION = 'tip/position'
TIP_DISTANCE = 'tip/distance'
MARKERS = 'markers'
REFERENCE_START = 'reference/start'
REFERENCE_STOP = 'reference/stop'

# --- what /diagnostics statuses are about, relative to the robot (``<robot>/device``) ----------
DEVICE_SUBJECT = 'device'
REFERENCE_SUBJECT = 'reference'
TIP_SUBJECT = 'tip'
STACK_SUBJECT = 'stack'

# --- files a session leaves beside its bag's own (docs/design.md §3) --------------------------
#: The session's phases and outcome; the bag report takes its tracking spans from it.
SESSION_SIDECAR = 'session.yaml'

# --- global names ------------------------------------------------------------------------------
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
PARAMETER_EVENTS = '/parameter_events'
ROSOUT = '/rosout'

#: Every topic a segment has in the graph table (relative names), in the table's order.
SEGMENT_TOPICS = (
    SENSORS_RAW, SENSORS_LENGTH, CURVATURE, CURVATURE_REFERENCE, PRESSURE_COMMAND,
    PRESSURE_MEASURED, PRESSURE_APPLIED, GEOMETRY, MODEL, GROUND_TRUTH_CURVATURE, OWNER,
)


def robot_namespace(robot: str) -> str:
    """``/<robot>``."""
    return f'/{robot}'


def robot_name(robot: str, name: str) -> str:
    """Return ``/<robot>/<name>``, a name of the robot's namespace (``estop``, ``tip/target``)."""
    return f'/{robot}/{name}'


def segment_namespace(robot: str, segment: str) -> str:
    """``/<robot>/<segment>``."""
    return f'/{robot}/{segment}'


def segment_name(robot: str, segment: str, name: str) -> str:
    """Return ``/<robot>/<segment>/<name>``, a name of the segment's namespace."""
    return f'/{robot}/{segment}/{name}'


def in_namespace(name: str, namespace: str) -> bool:
    """Tell whether the absolute ``name`` lies below ``namespace`` (``/skin/x`` in ``/skin``)."""
    return name.startswith(f'{namespace.rstrip("/")}/')


def split_segment_name(name: str, relatives: Iterable[str] = SEGMENT_TOPICS,
                       ) -> tuple[str, str, str] | None:
    """
    Return (robot, segment, relative) of ``/<robot>/<segment>/<relative>``, or None.

    None unless ``relative`` is one of ``relatives``: ``/skin/tip/target`` is the robot's, not a
    segment ``tip``'s.
    """
    parts = name.split('/', 3)
    if len(parts) == 4 and not parts[0] and parts[1] and parts[2] and parts[3] in relatives:
        return parts[1], parts[2], parts[3]
    return None


def split_robot_name(name: str, relatives: Iterable[str]) -> tuple[str, str] | None:
    """Return (robot, relative) of ``/<robot>/<relative>`` for one of ``relatives``, or None."""
    parts = name.split('/', 2)
    if len(parts) == 3 and not parts[0] and parts[1] and parts[2] in relatives:
        return parts[1], parts[2]
    return None


def node_name(namespace: str, node: str) -> str:
    """Return a node's fully qualified name, ``<namespace>/<node>``."""
    return f'{namespace.rstrip("/")}/{node}'


def controller_name(controller: str, name: str) -> str:
    """Return ``<controller>/<name>``, a controller's own name relative to the segment."""
    return f'{controller}/{name}'


def label(robot: str, name: str) -> str:
    """Return ``<robot>/<name>``: how logs and /diagnostics name a segment or the device."""
    return f'{robot}/{name}'


def status_name(node: str, subject: str) -> str:
    """Name a /diagnostics status by the convention ``<node name>: <subject>``."""
    return f'{node}: {subject}'


def base_frame(robot: str) -> str:
    """Return the robot's base frame ``<robot>/base``: every pose and the tip target are in it."""
    return f'{robot}/base'


def segment_frame(robot: str, segment: str) -> str:
    """Return a segment's base frame ``<robot>/<segment>/base``: its curvature is in it."""
    return f'{robot}/{segment}/base'


def tip_frame(robot: str, segment: str) -> str:
    """Return a segment's tip frame ``<robot>/<segment>/tip`` (the next segment's base)."""
    return f'{robot}/{segment}/tip'


@dataclass(frozen=True)
class RobotNames:
    """The absolute names of one robot's namespace."""

    robot: str

    @property
    def namespace(self) -> str:
        return robot_namespace(self.robot)

    def __call__(self, name: str) -> str:
        """``/<robot>/<name>``."""
        return robot_name(self.robot, name)

    @property
    def estop(self) -> str:
        return self(ESTOP)

    @property
    def reset(self) -> str:
        return self(RESET)

    @property
    def markers(self) -> str:
        return self(MARKERS)

    @property
    def tip_target(self) -> str:
        return self(TIP_TARGET)

    @property
    def tip_position(self) -> str:
        return self(TIP_POSITION)

    @property
    def tip_distance(self) -> str:
        return self(TIP_DISTANCE)

    @property
    def reference_start(self) -> str:
        return self(REFERENCE_START)

    @property
    def reference_stop(self) -> str:
        return self(REFERENCE_STOP)

    @property
    def base_frame(self) -> str:
        return base_frame(self.robot)

    def label(self, name: str) -> str:
        """``<robot>/<name>``, a /diagnostics subject of the robot (DEVICE_SUBJECT, ...)."""
        return label(self.robot, name)

    def node(self, node: str) -> str:
        """Return the fully qualified name of a node in the robot's namespace."""
        return node_name(self.namespace, node)

    def segment(self, segment: str) -> SegmentNames:
        return SegmentNames(self.robot, segment)


@dataclass(frozen=True)
class SegmentNames:
    """The absolute names of one segment, ``/<robot>/<segment>/...``."""

    robot: str
    segment: str

    @property
    def namespace(self) -> str:
        return segment_namespace(self.robot, self.segment)

    @property
    def label(self) -> str:
        """``<robot>/<segment>``, for logs and /diagnostics."""
        return label(self.robot, self.segment)

    def __call__(self, name: str) -> str:
        """``/<robot>/<segment>/<name>`` for a name relative to the segment."""
        return segment_name(self.robot, self.segment, name)

    def controller(self, name: str, controller: str = CONTROLLER) -> str:
        """``/<robot>/<segment>/<controller>/<name>``: a controller's enable, error, ..."""
        return self(controller_name(controller, name))

    def node(self, node: str) -> str:
        """Return the fully qualified name of a node in the segment's namespace."""
        return node_name(self.namespace, node)

    @property
    def sensors_raw(self) -> str:
        return self(SENSORS_RAW)

    @property
    def sensors_length(self) -> str:
        return self(SENSORS_LENGTH)

    @property
    def curvature(self) -> str:
        return self(CURVATURE)

    @property
    def curvature_reference(self) -> str:
        return self(CURVATURE_REFERENCE)

    @property
    def pressure_command(self) -> str:
        return self(PRESSURE_COMMAND)

    @property
    def pressure_measured(self) -> str:
        return self(PRESSURE_MEASURED)

    @property
    def pressure_applied(self) -> str:
        return self(PRESSURE_APPLIED)

    @property
    def geometry(self) -> str:
        return self(GEOMETRY)

    @property
    def model(self) -> str:
        return self(MODEL)

    @property
    def ground_truth_curvature(self) -> str:
        return self(GROUND_TRUTH_CURVATURE)

    @property
    def learn_geometry(self) -> str:
        return self(LEARN_GEOMETRY)

    @property
    def learn_stiffness(self) -> str:
        return self(LEARN_STIFFNESS)

    @property
    def owner(self) -> str:
        return self(OWNER)

    @property
    def claim(self) -> str:
        return self(CLAIM)

    @property
    def tip_pose(self) -> str:
        return self(TIP_POSE)

    @property
    def ground_truth_tip_pose(self) -> str:
        return self(GROUND_TRUTH_TIP_POSE)

    @property
    def frame(self) -> str:
        """The segment's base frame, ``<robot>/<segment>/base``."""
        return segment_frame(self.robot, self.segment)

    @property
    def tip_frame(self) -> str:
        return tip_frame(self.robot, self.segment)


def check_topic_name(name: str, topic: str) -> str:
    """Return ``topic`` if it is an absolute ROS topic name; ValueError naming ``name`` if not."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    if not topic.startswith('/'):
        raise ValueError(f"{name}: {topic!r} must be an absolute topic name ('/...')")
    try:
        validate_full_topic_name(topic)
    except InvalidTopicNameException as error:
        raise ValueError(f'{name}: {topic!r} is not a valid topic name ({error})') from None
    return topic

