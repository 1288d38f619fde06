"""Console entry points of skin_control: stop signals are caught before the heavy imports."""

from __future__ import annotations

from skin_ros.signals import catch_stop_signals


def controller() -> None:
    catch_stop_signals()
    from skin_control.controller import main

    main()


def reference() -> None:
    catch_stop_signals()
    from skin_control.reference import main

    main()


def tip() -> None:
    catch_stop_signals()
    from skin_control.tip import main

    main()
