"""Foxglove's own WebSocket client (npm packages, not ours) run against a live server."""

from __future__ import annotations

from collections.abc import Mapping
import json
import os
import shutil
import signal
import subprocess
from typing import Any

from skin_testing.workspace import REPO

#: The client script and the npm packages make setup installs for it (package-lock.json).
CLIENT = REPO / 'skin_viz' / 'test' / 'foxglove_client' / 'client.js'
MODULES = REPO / 'build' / 'foxglove_client' / 'node_modules'


def client_missing() -> str | None:
    """Why the client cannot run here (a skip reason), or None."""
    if shutil.which('node') is None:
        return 'node is absent (Debian nodejs)'
    if not (MODULES / '@foxglove' / 'ws-protocol').is_dir():
        return f'{MODULES} has no @foxglove/ws-protocol (make setup runs npm ci)'
    return None


def start_client(url: str, seconds: float, counts: Mapping[str, int]) -> subprocess.Popen[str]:
    """
    Start the client on ``url``: it subscribes to each topic of ``counts``, decoding its messages.

    It ends by itself once every topic has its count (exit 0) or after ``seconds`` (1); ``report``
    reads what it printed. A count no session reaches keeps it subscribed for ``seconds``.
    """
    return subprocess.Popen(
        ['node', str(CLIENT), url, f'{seconds:g}', *(f'{t}={n}' for t, n in counts.items())],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, 'NODE_PATH': str(MODULES)})


def report(client: subprocess.Popen[str], stop: bool = False) -> tuple[int, dict[str, Any], str]:
    """
    Return the client's exit code, its JSON report and its stderr, once it ended.

    With ``stop`` it is told to end now (SIGTERM: it reports what it has, exit 3).
    """
    if stop and client.poll() is None:
        client.send_signal(signal.SIGTERM)
    try:
        out, err = client.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        client.kill()
        out, err = client.communicate()
    try:
        parsed: dict[str, Any] = json.loads(out) if out.strip() else {}
    except ValueError:
        parsed = {'reason': f'not JSON: {out[:200]!r}'}
    return client.returncode, parsed, err
