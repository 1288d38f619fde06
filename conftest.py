"""Workspace-wide pytest set-up: the process-graph harness is a plugin every test tier can use."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ['skin_testing.graph', 'skin_testing.reliability']

#: The files that hold a worker longest (make test's durations here: the rod graph's module
#: fixture alone 174 s, the session files 54-150 s), heaviest first. Collected ahead of the rest,
#: so that xdist's loadfile hands them out at the start and the short files fill in around them;
#: collected last (the test/ folder sorts after the packages), the rod graph started when the
#: other worker had little left, and it idled. An order only: a file missing here runs as ever.
HEAVY_FIRST = (
    'test/test_rod_graph.py',
    'test/test_session_graph.py',
    'test/test_reliability_process_graph.py',
    'skin_bringup/test/test_session_controllers.py',
    'test/test_reliability_shutdown_graph.py',
    'test/test_reliability_input.py',
    'test/test_estimation_stiffness_graph.py',
    'test/test_estimation_fault_graph.py',
    'test/test_reliability_callbacks_graph.py',
)
_ROOT = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: index for index, name in enumerate(HEAVY_FIRST)}

    def key(item: pytest.Item) -> int:
        try:
            name = item.path.resolve().relative_to(_ROOT).as_posix()
        except ValueError:
            return len(rank)
        return rank.get(name, len(rank))

    # A stable sort on the file alone: each file's tests stay together and in their order.
    items.sort(key=key)
