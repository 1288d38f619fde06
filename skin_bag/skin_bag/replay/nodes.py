"""The replayed nodes' names and parameters, as the bag's /parameter_events recorded them."""

from __future__ import annotations

from typing import Any

from skin_bag.recording import SegmentStreams, Session


def number(params: dict[str, Any], name: str, default: float) -> float:
    value = params.get(name, default)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else default


def node_name(session: Session, segment: SegmentStreams, name: str) -> str:
    return f'{segment.namespace}/{name}'
