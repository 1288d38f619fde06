"""Workspace-wide pytest set-up: the process-graph harness is a plugin every test tier can use."""

from __future__ import annotations

pytest_plugins = ['skin_testing.graph', 'skin_testing.reliability']
