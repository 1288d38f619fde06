"""The replayed nodes' names and parameters, as the bag's /parameter_events recorded them."""

from __future__ import annotations

from typing import TypeVar

from skin_bag.recording import SegmentStreams, Session, SessionError
from skin_ros import names
from skin_ros.parameter_spec import check_values, fields

P = TypeVar('P')


def recorded_parameters(session: Session, node: str, schema: type[P]) -> P:
    """
    Return ``node``'s parameters as recorded, checked by its own declaration ``schema``.

    The snapshot the node had (skin_ros.declarations): each parameter the schema declares takes
    its recorded value, one not recorded its declared default; the node's other parameters
    (rclpy's use_sim_time, ...) are not the schema's. A recorded value the declaration refuses
    raises SessionError naming the bag, the node and the parameter.
    """
    declared = fields(schema)
    values = {name: value for name, value in session.node_parameters(node).items()
              if name in declared}
    try:
        return check_values(schema, values)
    except ValueError as error:
        raise SessionError(f'{session.bag.path}: {node} recorded {error}') from error


def node_name(session: Session, segment: SegmentStreams, name: str) -> str:
    """Return the fully qualified name of the segment's node ``name`` (estimator, learner)."""
    return names.node_name(segment.namespace, name)
