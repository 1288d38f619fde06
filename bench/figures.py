"""
The one way a benchmark reports its figures: one line each, beside its target; a miss fails it.

Every bench/bench_*.py reports each figure it measures with ``report(...)`` and ends with
``sys.exit(exit_status())``: the process exits 1 when any figure missed its target, after a last
line naming the missed figures. A figure without a target is printed the same way and cannot
miss. Run by bench/run.py, each figure also goes, as one JSON object a line, to the file named by
``SKIN_BENCH_FIGURES``: run.py reads them back to say at the end which figures of which benchmark
missed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

#: The environment variable run.py sets to the file each figure is appended to.
FIGURES_ENV = 'SKIN_BENCH_FIGURES'

Better = Literal['lower', 'higher']


@dataclass(frozen=True)
class Figure:
    name: str  # e.g. 'bag.replay.speed'
    value: float
    unit: str  # of value and target, e.g. 'x real time', 'us', 'msg/s'
    target: float | None  # the bound the figure must meet; None: reported only
    better: Better  # 'lower': at most target (under it, strict); 'higher': at least (over it)
    strict: bool  # the bound itself misses ('under 12 s'), not only beyond it
    detail: str = ''  # how it was measured, the figures beside it

    @property
    def missed(self) -> bool:
        if self.target is None:
            return False
        if math.isnan(self.value):
            return True
        if self.better == 'lower':
            return not (self.value < self.target if self.strict else self.value <= self.target)
        return not (self.value > self.target if self.strict else self.value >= self.target)

    def line(self) -> str:
        text = f'{self.name}  {number(self.value)} {self.unit}'.rstrip()
        if self.target is not None:
            relation = {('lower', True): '<', ('lower', False): '<=',
                        ('higher', True): '>', ('higher', False): '>='}[self.better, self.strict]
            text += (f'  (target {relation} {number(self.target)} {self.unit})'
                     f'  {"MISSED" if self.missed else "ok"}')
        return f'{text}  [{self.detail}]' if self.detail else text

    @classmethod
    def from_json(cls, line: str) -> Figure:
        data: dict[str, Any] = json.loads(line)
        return cls(**data)


_REPORTED: list[Figure] = []


def number(value: float) -> str:
    """A figure as printed: whole above 1000, four significant digits below."""
    return f'{value:.0f}' if abs(value) >= 1000 else f'{value:.4g}'


def report(name: str, figure: float, unit: str, target: float | None = None,
           better: Better = 'lower', *, strict: bool = False, detail: str = '') -> Figure:
    """Print one figure beside its target (``ok`` or ``MISSED``) and keep it for exit_status."""
    if better not in ('lower', 'higher'):
        raise ValueError(f"better must be 'lower' or 'higher', not {better!r}")
    result = Figure(name, float(figure), unit, None if target is None else float(target),
                    better, strict, detail)
    _REPORTED.append(result)
    print(result.line(), flush=True)
    sink = os.environ.get(FIGURES_ENV)
    if sink:
        with Path(sink).open('a') as stream:
            stream.write(json.dumps(asdict(result), allow_nan=True) + '\n')
    return result


def missed() -> list[Figure]:
    """The figures reported in this process that missed their targets."""
    return [f for f in _REPORTED if f.missed]


def exit_status() -> int:
    """1 (after a line naming them) when a figure reported in this process missed, else 0."""
    misses = missed()
    if not misses:
        return 0
    print(f'MISSED: {", ".join(f.name for f in misses)}', flush=True)
    return 1


def read(path: Path) -> list[Figure]:
    """The figures a benchmark appended to ``path`` (none when it wrote no file)."""
    if not path.is_file():
        return []
    return [Figure.from_json(line) for line in path.read_text().splitlines() if line.strip()]
