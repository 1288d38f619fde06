"""The parameters every node of the stack has, and those of a node serving one segment."""

from __future__ import annotations

from dataclasses import dataclass

from skin_ros.parameter_spec import parameter


@dataclass(frozen=True)
class ExperimentParameters:
    """The parameters every node of the stack has: which experiment it belongs to."""

    config: str = parameter(
        '', 'experiment YAML (robot, segments, skins); empty = the packaged default',
        read_only=True,
    )


@dataclass(frozen=True)
class SegmentParameters(ExperimentParameters):
    """The parameters of a node that serves one segment (estimator, learner, controller)."""

    segment: str = parameter(
        '',
        "segment to serve, as named in the experiment; empty = the namespace's last component, "
        'or the base segment outside a namespace',
        read_only=True,
    )
