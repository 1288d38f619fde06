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


def container() -> None:
    catch_stop_signals()
    from skin_bringup.container import main

    main()


def calibrate() -> None:
    # Not a ROS node: no runner, only a quiet exit on Ctrl-C (128 + SIGINT, as a shell reports).
    try:
        from skin_bringup.calibrate import main

        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)


def validate() -> None:
    # Not a node: the campaign's sessions are; Ctrl-C stops the cluster and its sessions.
    try:
        from skin_bringup.validation.cli import main

        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
