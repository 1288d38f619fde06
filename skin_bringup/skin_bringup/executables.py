"""Console entry points of skin_bringup."""

from __future__ import annotations

import sys


def calibrate() -> None:
    # Not a ROS node: no runner, only a quiet exit on Ctrl-C (128 + SIGINT, as a shell reports).
    try:
        from skin_bringup.calibrate import main

        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
