"""The demo session end to end: its wall time and the time from start to the first curvature."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
SESSION = REPO / 'install' / 'skin_bringup' / 'lib' / 'skin_bringup' / 'session'
DEMO_TARGET = 300.0  # s, the "under 5 minutes"
FIRST_CURVATURE_TARGET = 5.0  # s


def main() -> int:
    with tempfile.TemporaryDirectory() as directory:
        env = {**os.environ, 'ROS_DOMAIN_ID': os.environ.get('SKIN_BENCH_DOMAIN', '97')}
        began = time.monotonic()
        done = subprocess.run([str(SESSION), '--output', directory], env=env,
                              capture_output=True, text=True, check=False)
        wall = time.monotonic() - began
        if done.returncode != 0:
            print(done.stdout[-3000:], done.stderr[-3000:], file=sys.stderr)
            print(f'demo session failed with exit code {done.returncode}')
            return 1
        (folder,) = [p for p in Path(directory).iterdir() if p.is_dir()]
        summary = json.loads((folder / 'summary.json').read_text())
    first = summary['first_curvature']
    print(f'demo session wall time      {wall:7.1f} s   (target < {DEMO_TARGET:.0f} s; the '
          f'session itself counts {summary["wall_time"]:.1f} s)')
    print(f'start to first curvature    {first:7.2f} s   (target < {FIRST_CURVATURE_TARGET:.0f} s)'
          f' {"met" if first < FIRST_CURVATURE_TARGET else "MISSED"}')
    for segment in summary['segments']:
        print(f'  {segment["name"]}: learning {segment["learning_time"]:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
