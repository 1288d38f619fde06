"""The container: any set of the stack's nodes in one process, on one executor (composition)."""

# ROS 2's answer to a process and a DDS participant per node is composition (rclcpp's component
# containers); rclpy has none. Here each node is built from its own class, as its executable
# builds it, with the name, namespace and parameters `ros2 run` would give it, and the runner
# (skin_ros.runner.run_nodes) spins them all: the first failure stops the container loudly, and
# every node's vent hook runs on the way out.
#
# Usage: container FILE, FILE as skin_bringup.container_file reads it.

from __future__ import annotations

from collections.abc import Callable, Sequence
import importlib
from pathlib import Path
import sys
import tempfile
from typing import Any

from rclpy.node import Node

from skin_bringup.container_file import Entry, load, NODES
from skin_model.config import ConfigError
from skin_ros.runner import EXIT_CONFIGURATION, run_nodes


def factories(entries: Sequence[Entry], scratch: Path) -> list[Callable[[], Node]]:
    """Each entry's node, built as its executable builds it, with its own arguments only."""
    out: list[Callable[[], Node]] = []
    for index, entry in enumerate(entries):
        module, name = NODES[(entry.package, entry.executable)]
        kind = getattr(importlib.import_module(module), name)
        arguments = entry.arguments(scratch, index)

        def build(kind: Any = kind, arguments: list[str] = arguments) -> Node:
            # use_global_arguments=False: the container's own command line names no node.
            node: Node = kind(cli_args=arguments, use_global_arguments=False)
            return node

        out.append(build)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 1 or args[0].startswith('-'):
        print('usage: container FILE [--ros-args ...] (FILE: a YAML list of nodes)',
              file=sys.stderr)
        raise SystemExit(EXIT_CONFIGURATION)
    try:
        entries = load(Path(args[0]))
    except ConfigError as error:
        print(f'container: not started: {error}', file=sys.stderr)
        raise SystemExit(EXIT_CONFIGURATION) from None
    with tempfile.TemporaryDirectory(prefix='skin_container_') as scratch:
        run_nodes(factories(entries, Path(scratch)), 'container', args[1:])


if __name__ == '__main__':
    main()
