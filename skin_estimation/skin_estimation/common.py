"""What the estimator and the learner share: segment selection, names, QoS, parameters, main()."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import signal
import threading

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from skin_model.config import ConfigError, ExperimentConfig, load_experiment
from skin_model.skin import SegmentSpec

#: sensors/raw, pressure/*, curvature: every sample matters to filters and settle detection.
STREAM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: geometry, model, actuation/owner: the last value is the state; late joiners get it at once.
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
#: Topic holding the name of the node that commands a segment's actuators ('' = nobody).
OWNER_TOPIC = 'actuation/owner'


@dataclass(frozen=True)
class SegmentContext:
    experiment: ExperimentConfig
    spec: SegmentSpec
    #: '' when the node runs in the segment's namespace (relative names), else '/<robot>/<seg>/'.
    prefix: str

    @property
    def robot(self) -> str:
        return self.experiment.robot

    @property
    def frame_id(self) -> str:
        """The segment base frame, ``<robot>/<segment>/base``."""
        return f'{self.experiment.robot}/{self.spec.name}/base'

    def topic(self, name: str) -> str:
        return f'{self.prefix}{name}'


def describe(
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    integer: bool = False,
    read_only: bool = False,
) -> ParameterDescriptor:
    """Describe a parameter, with its range (rclpy enforces it on start and on set)."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None and high is not None:
        if integer:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high))]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    return descriptor


def declare_segment(node: Node) -> SegmentContext:
    """
    Declare ``config`` and ``segment`` (read-only), load the experiment and pick the segment.

    ``segment`` empty: the last component of the node's namespace when it has one (started with
    ``-r __ns:=/skin/seg1``), else the experiment's base segment. In a namespace the node uses
    relative names; outside one, absolute ``/<robot>/<segment>/...`` names, so a bare
    ``ros2 run`` serves /skin/seg0 of the packaged default.
    """
    node.declare_parameter(
        'config',
        '',
        describe('experiment YAML (robot, segments, skins); empty = packaged default',
                 read_only=True),
    )
    node.declare_parameter(
        'segment',
        '',
        describe(
            "segment to serve, as named in the experiment; empty = the namespace's last "
            'component, or the base segment outside a namespace',
            read_only=True,
        ),
    )
    experiment = load_experiment(node.get_parameter('config').value)
    namespace = node.get_namespace()
    name = node.get_parameter('segment').value
    if not name:
        name = namespace.rstrip('/').rsplit('/', 1)[-1] if namespace != '/' else ''
        name = name or experiment.segments[0].name
    spec = experiment.segment(name)
    prefix = '' if namespace != '/' else f'/{experiment.robot}/{spec.name}/'
    return SegmentContext(experiment, spec, prefix)


def parameter_error(
    params: Sequence[rclpy.Parameter], checks: dict[str, Callable[[object], None]]
) -> str:
    """Run each parameter's check; return the first reason (naming parameter and unit) or ''."""
    for param in params:
        check = checks.get(param.name)
        if check is None:
            continue
        try:
            check(param.value)
        except (ValueError, TypeError) as error:
            return f'{param.name}: {error}'
    return ''


def array_message(values: Sequence[float], label: str) -> Float64MultiArray:
    """Build a Float64MultiArray with one labelled dimension (DESIGN §3 layouts)."""
    msg = Float64MultiArray()
    msg.layout.dim.append(MultiArrayDimension(label=label, size=len(values), stride=len(values)))
    msg.data = [float(v) for v in values]
    return msg


def array_values(msg: Float64MultiArray, label: str, size: int, unit: str) -> list[float]:
    """Values of a DESIGN §3 array, or ValueError naming the topic layout and unit."""
    if msg.layout.dim and msg.layout.dim[0].label != label:
        raise ValueError(
            f'layout label must be {label!r}, got {msg.layout.dim[0].label!r}'
        )
    values = [float(v) for v in msg.data]
    if len(values) != size:
        raise ValueError(f'expected {size} values in {unit}, got {len(values)}')
    return values


def finite_or_nan(value: float) -> float:
    return value if math.isfinite(value) else math.nan


def run(factory: Callable[[], Node], logger_name: str) -> None:
    """
    Run a node as a ROS 2 executable: init, spin, clean shutdown on SIGINT, SIGTERM or context end.

    rclpy's own SIGINT handler would shut the context down before ``finally`` runs, and a node
    that must vent on the way out could no longer publish. Raising KeyboardInterrupt from a signal
    handler is no better: it can land inside rclpy's message conversion and surface as a
    RuntimeError. So SIGINT and SIGTERM only set a flag, the executor is spun with a 0.1 s wait
    so the flag is seen promptly, and the node's ``shutdown`` runs while its context is still up.
    """
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    node = None
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            # The same timeout every call: rclpy keeps its ready-callback iterator only while
            # spin_once's arguments do not change.
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ConfigError, ParameterException) as error:
        # A bad parameter or experiment file: say which and stop; nothing was actuated.
        rclpy.logging.get_logger(logger_name).fatal(str(error))
        raise SystemExit(2) from None
    finally:
        if node is not None:
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
