"""
Run a node's executable with one of its callbacks made to raise: the reliability tests' injector.

    python -m skin_testing.inject MODULE [CLASS_MODULE:]CLASS.METHOD CALLS [ROS ARGUMENTS...]

imports ``MODULE`` (e.g. ``skin_control.controller``), replaces ``CLASS.METHOD`` by a wrapper
that lets ``CALLS`` calls through and raises ``InjectedFaultError`` on the next one (once), prints
``injected <monotonic s>`` on stdout as it raises, and runs the module's ``main()`` with the
remaining arguments, as the installed executable would: the same runner, the same node, nothing
of the production code changed. CLOCK_MONOTONIC is one clock for every process of the machine,
so the printed time can be compared with the test's own. ``CLASS_MODULE:`` takes the class from
another module than the one run (a node inside ``skin_bringup.container``).
"""

from __future__ import annotations

import functools
import importlib
import inspect
import sys
import time
from typing import Any

from skin_ros.signals import catch_stop_signals


class InjectedFaultError(RuntimeError):
    """The failure this injector raises; no production code raises it."""


def _inject(owner: type, name: str, calls: int) -> None:
    original = getattr(owner, name)
    count = 0
    where = f'{owner.__name__}.{name}'

    def due() -> bool:
        nonlocal count
        count += 1
        if count != calls + 1:
            return False
        # Wall time: the probe times the vent that follows by the driver's DDS source stamp.
        print(f'injected {time.time():.6f} into {where}', flush=True)
        return True

    if inspect.iscoroutinefunction(original):
        @functools.wraps(original)
        async def wrapper(*args: Any, **kwargs: Any) -> Any:
            if due():
                raise InjectedFaultError(f'injected into {where}')
            return await original(*args, **kwargs)
    else:
        @functools.wraps(original)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if due():
                raise InjectedFaultError(f'injected into {where}')
            return original(*args, **kwargs)

    setattr(owner, name, wrapper)


def main() -> None:
    catch_stop_signals()  # first, as every executable's entry point does
    module_name, target, calls, *ros_args = sys.argv[1:]
    module = importlib.import_module(module_name)
    owner_module, _, target = target.rpartition(':')
    owner = importlib.import_module(owner_module) if owner_module else module
    class_name, method = target.split('.')
    _inject(getattr(owner, class_name), method, int(calls))
    sys.argv = [module_name, *ros_args]
    module.main()


if __name__ == '__main__':
    main()
