"""Point the ROS wheels' CMake exports at this Python's and numpy's headers (docs/design.md §7)."""

from __future__ import annotations

from pathlib import Path
import sys
import sysconfig

import numpy

# The wheels were built in a manylinux image; their exports name that image's include dirs.
BUILD_MACHINE_PATHS = {
    '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include': (
        numpy.get_include()
    ),
    '/opt/python/cp311-cp311/include/python3.11': sysconfig.get_paths()['include'],
}


def main() -> int:
    share = Path(sys.prefix) / 'share'
    changed = 0
    for path in share.rglob('*.cmake'):
        text = path.read_text()
        fixed = text
        for old, new in BUILD_MACHINE_PATHS.items():
            fixed = fixed.replace(old, new)
        if fixed != text:
            path.write_text(fixed)
            changed += 1
    print(f'fix_cmake_paths: rewrote {changed} CMake files under {share}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
