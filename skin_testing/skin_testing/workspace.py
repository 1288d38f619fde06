"""Where the workspace is, whether skin_testing runs from its sources or from install/."""

from __future__ import annotations

from pathlib import Path


def _root() -> Path:
    """Return the checkout of these sources, or the one whose install/ holds them."""
    here = Path(__file__).resolve()
    for directory in here.parents:
        if (directory / 'pyproject.toml').is_file() and (
                directory / 'skin_testing' / 'package.xml').is_file():
            return directory
    raise RuntimeError(f'{here} is in no skin stack checkout (nor in its install/)')


REPO = _root()
#: The project's Fast DDS profile: every test graph keeps its DDS traffic on loopback.
PROFILE = REPO / 'skin_bringup' / 'config' / 'fastdds_loopback.xml'
