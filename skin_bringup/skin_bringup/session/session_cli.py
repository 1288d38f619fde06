"""The session command line: arguments, overrides, the session folder and ``main``."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import datetime
import json
from pathlib import Path
import sys
import threading
import time

from rich.console import Console

from skin_bringup.session.session_display import Display, print_summary
from skin_bringup.session.session_plan import check_realtime, node_checkers, plan, preflight
from skin_bringup.session.session_runner import EXIT_CONFIGURATION, Session
from skin_bringup.session_config import (
    Campaign,
    check_nodes,
    is_campaign,
    load_campaign,
    load_session,
    SessionConfig,
)
from skin_bringup.summary import SessionSummary
from skin_model.config import ConfigError


def session_folder(output: Path, name: str) -> Path:
    """Make a new folder ``<output>/<name>-<date>-<time>`` (never an existing one)."""
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    output.mkdir(parents=True, exist_ok=True)
    for attempt in range(1, 1000):
        folder = output / (f'{name}-{stamp}' if attempt == 1 else f'{name}-{stamp}-{attempt}')
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise RuntimeError(f'no free session folder under {output}')



def parse_arguments(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='session', description='Run a whole experiment from one file: start the nodes, '
        'learn geometry and stiffness, track the profile with each controller, record a bag '
        'and report on it. Ctrl-C vents, closes the bag and exits 0.')
    parser.add_argument('experiment', nargs='?', default='',
                        help='experiment (or campaign) YAML; default: the packaged demo.yaml')
    parser.add_argument('-p', '--set', action='append', default=[], metavar='FIELD=VALUE',
                        help='override a field of the session section, e.g. driver.seed=3, '
                        'reference.dwell=2.0, learn.stiffness=[seg0] (repeatable)')
    parser.add_argument('--backend', choices=('sim', 'serial', 'i2c'))
    parser.add_argument('--port', help='serial port of the Arduino bridge (serial backend)')
    parser.add_argument('--i2c-bus', help='I2C bus device (i2c backend)')
    parser.add_argument('--seed', type=int, help="the simulated plant's seed")
    parser.add_argument('--output', help='directory the session folder is made in '
                        '(default: sessions)')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--view', action='store_true', help='also start the viz node and its '
                        'Rerun browser view')
    parser.add_argument('--remote-driver', action='store_true',
                        help="start no driver: use the one running on the robot's machine "
                        '(same ROS_DOMAIN_ID, the LAN profile)')
    parser.add_argument('--check', action='store_true', help='check the file and print the '
                        'plan; start nothing')
    return parser.parse_args(argv)


def overrides(args: argparse.Namespace) -> list[str]:
    out = list(args.set)
    for flag, field_path in (('backend', 'backend'), ('port', 'driver.port'),
                             ('i2c_bus', 'driver.i2c_bus'), ('seed', 'seed'),
                             ('output', 'output')):
        value = getattr(args, flag)
        if value is not None:
            # A string value is quoted so YAML keeps it one (a port named 'on' stays a name).
            out.append(f'{field_path}={value}' if flag == 'seed' else
                       f'{field_path}={json.dumps(str(value))}')
    if args.no_record:
        out.append('record=false')
    if args.view:
        out.append('view=true')
    if args.remote_driver:
        out.append('remote_driver=true')
    return out


def default_experiment() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('skin_bringup')) / 'config' / 'demo.yaml'


def run_session(config: SessionConfig, console: Console, stop: threading.Event,
                started: float, folder: Path | None = None) -> SessionSummary:
    folder = folder if folder is not None else session_folder(config.output, config.name)
    summary = Session(config, Display(console), stop, started, folder).run()
    print_summary(console, summary)
    return summary


def main(argv: Sequence[str] | None = None, started: float | None = None,
         stop: threading.Event | None = None) -> None:
    from skin_ros.signals import catch_stop_signals

    started = time.monotonic() if started is None else started
    args = parse_arguments(argv)
    # Off a terminal (make's log, a CI job) rich would wrap the tables at 80 columns.
    console = Console(highlight=False, width=None if sys.stdout.isatty() else 120)
    path = Path(args.experiment) if args.experiment else default_experiment()
    try:
        campaign: Campaign | None = None
        if is_campaign(path):
            campaign = load_campaign(path, overrides(args))
            configs = list(campaign.runs)
        else:
            configs = [load_session(path, overrides(args))]
        checkers = node_checkers()
        for config in configs:
            check_nodes(config, checkers)
            check_realtime(config)
            if not config.remote_driver:  # the device is on the other machine
                preflight(config)
    except ConfigError as error:
        console.print(f'[bold red]session: not started:[/] {error}', highlight=False)
        raise SystemExit(EXIT_CONFIGURATION) from None
    if args.check:
        for config in configs:
            launches = plan(config, Path('<bag>') if config.record else None)
            console.print(f'{config.path}: {len(launches)} nodes: '
                          + ', '.join(launch.label for _, launch in launches), highlight=False)
        return
    stop = catch_stop_signals() if stop is None else stop
    if campaign is None:
        summary = run_session(configs[0], console, stop, started)
        raise SystemExit(summary.exit_code)
    from skin_bringup.paper import run_campaign

    raise SystemExit(run_campaign(campaign, console, stop, started))

