"""The demo session end to end: its wall time and the time from start to the first curvature."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from figures import exit_status, report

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
    report('session.demo.wall_time', wall, 's', DEMO_TARGET, strict=True,
           detail=f'the session itself counts {summary["wall_time"]:.1f} s')
    report('session.demo.first_curvature', summary['first_curvature'], 's',
           FIRST_CURVATURE_TARGET, strict=True, detail='from start')
    for segment in summary['segments']:
        report(f'session.demo.{segment["name"]}.learning_time', segment['learning_time'], 's')
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
