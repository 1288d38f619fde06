"""Console entry points of skin_bringup: stop signals are caught before the heavy imports."""

from __future__ import annotations

import sys
import time

from skin_ros.signals import catch_stop_signals


def session() -> None:
    started = time.monotonic()  # the start the first-curvature figure is measured from
    stop = catch_stop_signals()
    from skin_bringup.session import main

    main(sys.argv[1:], started, stop)
