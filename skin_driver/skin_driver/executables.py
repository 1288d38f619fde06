"""Console entry points of skin_driver: stop signals are caught before the heavy imports."""

from __future__ import annotations

import sys

from skin_ros.signals import catch_stop_signals


def driver() -> None:
    catch_stop_signals()
    from skin_driver.driver import main

    main()


def device() -> None:
    catch_stop_signals()
    from skin_driver.device import main

    sys.exit(main())
