"""Stop requests by SIGINT and SIGTERM, caught from an executable's first import on."""

from __future__ import annotations

import signal
import threading
from types import FrameType

#: Set by SIGINT or SIGTERM, however often they arrive; the runner stops the node when it is set.
STOP = threading.Event()


def _request_stop(signum: int, frame: FrameType | None) -> None:
    STOP.set()


def catch_stop_signals() -> threading.Event:
    """
    Turn SIGINT and SIGTERM into a request to stop (``STOP``) instead of an exception.

    An executable's entry point calls this before it imports its node: a KeyboardInterrupt
    raised while rclpy is still being imported would end the process with a traceback and no
    clean-up, and one raised later can land anywhere, a shutdown included.
    """
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    return STOP
