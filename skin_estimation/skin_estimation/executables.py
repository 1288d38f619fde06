"""Console entry points of skin_estimation: stop signals are caught before the heavy imports."""

from __future__ import annotations

from skin_ros.signals import catch_stop_signals


def estimator() -> None:
    catch_stop_signals()
    from skin_estimation.estimator import main

    main()


def learner() -> None:
    catch_stop_signals()
    from skin_estimation.learner import main

    main()
