"""The viz node's parameters."""

from __future__ import annotations

from dataclasses import dataclass
import ipaddress

from skin_ros.declarations.experiment_parameters import ExperimentParameters
from skin_ros.parameter_spec import parameter, ParameterError


@dataclass(frozen=True)
class VizParameters(ExperimentParameters):
    rate: float = parameter(10.0, 'update rate of the markers, tip poses and web view', unit='Hz',
                            low=0.5, high=60.0, read_only=True)
    samples: int = parameter(16, "points along each segment's arc", unit='points', low=2,
                             high=200, read_only=True)
    stale_after: float = parameter(
        0.5, 'a segment whose curvature is older than this is taken away (its markers deleted, '
        'and those of the segments above it)', unit='s', low=0.05, high=60.0, read_only=True)
    truth: bool = parameter(True, "draw the simulator's ground truth when it is published",
                            read_only=True)
    web: bool = parameter(False, 'serve the Rerun web viewer on 127.0.0.1 and stream to it',
                          read_only=True)
    web_port: int = parameter(9090, 'HTTP port of the web viewer on 127.0.0.1 (0 = any free)',
                              unit='port', low=0, high=65535, read_only=True)
    grpc_port: int = parameter(9876, 'gRPC port of the Rerun server on 127.0.0.1 (0 = any free)',
                               unit='port', low=0, high=65535, read_only=True)
    foxglove: bool = parameter(
        False, "serve the robot's live topics over the Foxglove WebSocket protocol (foxglove-sdk)",
        read_only=True)
    foxglove_address: str = parameter(
        '127.0.0.1', 'IP address the Foxglove server listens on (0.0.0.0 = every interface: '
        'anyone on the network sees the robot)', read_only=True)
    foxglove_port: int = parameter(8765, 'TCP port of the Foxglove server (0 = any free)',
                                   unit='port', low=0, high=65535, read_only=True)

    def __post_init__(self) -> None:
        try:
            ipaddress.ip_address(self.foxglove_address)
        except ValueError:
            raise ParameterError(
                f'foxglove_address: expected an IPv4 or IPv6 address such as 127.0.0.1, got '
                f'{self.foxglove_address[:60]!r}') from None
