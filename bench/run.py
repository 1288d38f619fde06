"""Run every benchmark (bench/bench_*.py) in its own process and print the figures they report."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys


def main() -> int:
    here = Path(__file__).resolve().parent
    scripts = sorted(here.glob('bench_*.py'))
    if len(sys.argv) > 1:
        scripts = [s for s in scripts if any(name in s.stem for name in sys.argv[1:])]
    failed = []
    for script in scripts:
        print(f'== {script.stem}', flush=True)
        result = subprocess.run([sys.executable, str(script)], check=False)
        if result.returncode != 0:
            failed.append(script.stem)
    if failed:
        print(f'benchmarks failed: {", ".join(failed)}')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
