"""Print every distribution pip installed in this environment, pinned, for requirements.txt."""

from __future__ import annotations

import importlib.metadata as metadata

HEADER = (
    '# Every Python dependency of the workspace, pinned (docs/design.md §7: ROS 2 Jazzy from PyPI'
    ' wheels, Python 3.11).\n# Regenerate after changing a top-level pin: make requirements'
)


def main() -> None:
    pins: dict[str, str] = {}
    for dist in metadata.distributions():
        # Packages vendored inside the ROS wheels have no INSTALLER and are not on PyPI by name.
        if (dist.read_text('INSTALLER') or '').strip() == 'pip':
            pins[dist.metadata['Name'].lower()] = dist.version
    pins.pop('pip', None)
    print(HEADER)
    for name in sorted(pins):
        print(f'{name}=={pins[name]}')


if __name__ == '__main__':
    main()
