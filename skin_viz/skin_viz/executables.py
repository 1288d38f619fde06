"""Console entry points of skin_viz: stop signals are caught before the heavy imports."""

from __future__ import annotations

from skin_ros.signals import catch_stop_signals


def viz() -> None:
    catch_stop_signals()
    from skin_viz.viz import main

    main()


def rrd() -> None:
    catch_stop_signals()
    from skin_viz.rrd import main

    main()
