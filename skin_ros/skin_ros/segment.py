"""The segment context: which robot and segment a node serves, its names and its configuration."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node

from skin_model.config import ExperimentConfig, load_experiment
from skin_model.skin import SegmentSpec
from skin_ros.declarations.experiment_parameters import SegmentParameters
from skin_ros.names import segment_namespace, SegmentNames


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
    def name(self) -> str:
        return self.spec.name

    @property
    def names(self) -> SegmentNames:
        """The segment's absolute names (skin_ros.names)."""
        return SegmentNames(self.experiment.robot, self.spec.name)

    @property
    def namespace(self) -> str:
        """The segment's namespace, ``/<robot>/<segment>``."""
        return self.names.namespace

    @property
    def label(self) -> str:
        """``<robot>/<segment>``, for diagnostics and logs."""
        return self.names.label

    @property
    def frame_id(self) -> str:
        """The segment base frame, ``<robot>/<segment>/base``."""
        return self.names.frame

    @property
    def max_pressure(self) -> float:
        """The experiment's actuator ceiling, Pa."""
        return self.experiment.max_pressure

    def topic(self, name: str) -> str:
        """Return a name relative to the segment (skin_ros.names) as this node uses it."""
        return f'{self.prefix}{name}'


def segment_context(node: Node, params: SegmentParameters) -> SegmentContext:
    """
    Load the experiment and pick the node's segment.

    ``segment`` empty: the last component of the node's namespace when it has one (started with
    ``-r __ns:=/skin/seg1``), else the experiment's base segment. In a namespace the node uses
    relative names; outside one, absolute ``/<robot>/<segment>/...`` names, so a bare
    ``ros2 run`` serves /skin/seg0 of the packaged default.
    """
    experiment = load_experiment(params.config)
    namespace = node.get_namespace()
    name = params.segment
    if not name:
        name = namespace.rstrip('/').rsplit('/', 1)[-1] if namespace != '/' else ''
        name = name or experiment.segments[0].name
    spec = experiment.segment(name)
    prefix = '' if namespace != '/' else f'{segment_namespace(experiment.robot, spec.name)}/'
    return SegmentContext(experiment, spec, prefix)
