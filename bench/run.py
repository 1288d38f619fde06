"""Run every benchmark (bench/bench_*.py) in its own process; fail naming each missed figure."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import tempfile

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import figures  # noqa: E402


def main(argv: list[str] | None = None, directory: Path = HERE) -> int:
    """
    Run the benchmarks of ``directory`` whose names contain one of ``argv`` (all: none given).

    Returns 1 when any benchmark missed a figure's target or failed otherwise (a non-zero exit
    without a missed figure: it crashed, or a run it depends on failed), after a summary naming
    them; else 0.
    """
    names = sys.argv[1:] if argv is None else argv
    scripts = sorted(directory.glob('bench_*.py'))
    if names:
        scripts = [s for s in scripts if any(name in s.stem for name in names)]
    problems: list[str] = []
    with tempfile.TemporaryDirectory() as scratch:
        for script in scripts:
            print(f'== {script.stem}', flush=True)
            sink = Path(scratch) / f'{script.stem}.jsonl'
            env = {**os.environ, figures.FIGURES_ENV: str(sink)}
            code = subprocess.run([sys.executable, str(script)], env=env, check=False).returncode
            missed = [f for f in figures.read(sink) if f.missed]
            problems += [f'{script.stem}: MISSED {f.line()}' for f in missed]
            if code != 0 and not missed:
                problems.append(f'{script.stem}: failed with exit code {code} (no figure missed)')
            elif code == 0 and missed:
                problems.append(f'{script.stem}: exited 0 despite its missed figures')
    if problems:
        print('== benchmarks that missed', flush=True)
        for problem in problems:
            print(problem, flush=True)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
