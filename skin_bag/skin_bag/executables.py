"""
Console entry points of skin_bag: stop signals are caught before the heavy imports.

``record`` and ``play`` are nodes: their settings are ROS parameters (``--ros-args -p
rate:=2.0``), and they also take ``ros2 bag``'s spelling of the same settings before
``--ros-args`` (``play BAG --rate 2 --clock``), which set those parameters. ``info``, ``recover``,
``replay`` and ``report`` are plain commands. Bad arguments exit 2 with the reason; a bag that
cannot be read exits 1 naming the file.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import sys
from typing import Any, NoReturn

from skin_ros.signals import catch_stop_signals

EXIT_FAILED = 1
EXIT_USAGE = 2


def _user_args(argv: Sequence[str]) -> list[str]:
    """Return the arguments before --ros-args (rclpy reads the rest)."""
    args = list(argv)
    return args[:args.index('--ros-args')] if '--ros-args' in args else args


def _fail(message: str, code: int) -> NoReturn:
    print(f'error: {message}', file=sys.stderr)
    raise SystemExit(code)


def _overrides(values: dict[str, Any]) -> list[Any]:
    from rclpy.parameter import Parameter

    return [Parameter(name, value=value) for name, value in values.items()
            if value is not None]


def record_arguments(argv: Sequence[str]) -> dict[str, Any]:
    """Parse ``record``'s ros2-bag-style arguments into parameter values."""
    parser = argparse.ArgumentParser(
        prog='record', description="Record the robot's topics to an MCAP rosbag2 bag "
        '(default: every topic under /<robot>/, /diagnostics, /clock).')
    parser.add_argument('topics', nargs='*', help='topics to record (absolute names)')
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('-a', '--all', action='store_true', default=None, dest='all_topics',
                        help='record every topic')
    parser.add_argument('-e', '--regex', help='record topics matching this expression')
    parser.add_argument('-x', '--exclude', help='never record topics matching this expression')
    parser.add_argument('--include-hidden-topics', action='store_true', default=None,
                        dest='include_hidden', help='also record hidden topics')
    parser.add_argument('--compression', choices=('zstd', 'none'))
    parser.add_argument('-d', '--duration', type=float, help='stop after this many seconds')
    args = parser.parse_args(argv)
    values = vars(args)
    values['topics'] = args.topics or None
    return values


#: What ``play --help`` says after the options: when messages are lost, and what prevents it.
PLAY_EPILOG = """\
when every message matters:
  A subscriber receives only what is published after DDS has matched it with
  play's publisher, which takes a discovery round after both exist: a reader
  started beside play (or just before it) loses the first messages, a
  different number each run (volatile topics are not kept for late readers;
  latched ones are, depth 1).
  --wait-for-subscribers  play starts once every played topic has a
                          subscriber: nothing is lost by readers that exist
                          by then. Use it when you know the readers (tests,
                          a replay into a node).
  --delay S               play waits S seconds first, as ros2 bag play
                          --delay: enough for readers on this machine in
                          practice, but a guess, not a guarantee.
  At the end play always waits for reliable subscribers to acknowledge what
  they were sent (rosbag2's --wait-for-all-acked), so the last messages are
  not lost when it exits.
"""


def play_arguments(argv: Sequence[str]) -> dict[str, Any]:
    """Parse ``play``'s ros2-bag-style arguments into parameter values."""
    parser = argparse.ArgumentParser(
        prog='play', description='Play a rosbag2 bag with its recorded timing and QoS.',
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=PLAY_EPILOG)
    parser.add_argument('bag', nargs='?', help='bag directory or .mcap/.db3 file')
    parser.add_argument('-r', '--rate', type=float, help='speed factor (default 1)')
    parser.add_argument('-l', '--loop', action='store_true', default=None)
    parser.add_argument('--start-offset', type=float, dest='start_offset',
                        help='start this many seconds into the bag')
    parser.add_argument('--topics', nargs='+', help='topics to play (default all)')
    parser.add_argument('-x', '--exclude', help='do not play topics matching this expression')
    parser.add_argument('--remap', nargs='+', help="rename topics: 'from:=to'")
    parser.add_argument('--clock', nargs='?', type=float, const=-1.0, default=None,
                        metavar='HZ', help='publish /clock from the bag time (at HZ, '
                        'default 100)')
    parser.add_argument('-d', '--delay', type=float, metavar='S',
                        help='wait S seconds before the first message, for readers started '
                        'with play to discover it (a guess; see below)')
    parser.add_argument('--wait-for-subscribers', action='store_true', default=None,
                        dest='wait_for_subscribers',
                        help='wait (up to 10 s) until every played topic has a subscriber, '
                        'so none misses the first messages (see below)')
    args = parser.parse_args(argv)
    values = vars(args)
    clock = values.pop('clock')
    if clock is not None:
        values['clock'] = True
        if clock > 0.0:
            values['clock_rate'] = clock
        elif clock != -1.0:
            _fail(f'--clock: the rate must be > 0 Hz, got {clock:g}', EXIT_USAGE)
    return values


def _node(make: Callable[..., Any], name: str, values: dict[str, Any]) -> None:
    from skin_ros.runner import run

    overrides = _overrides(values)
    run(lambda: make(parameter_overrides=overrides), name)


def record() -> None:
    catch_stop_signals()
    values = record_arguments(_user_args(sys.argv[1:]))
    from skin_bag.recorder import Recorder

    _node(Recorder, 'recorder', values)


def play() -> None:
    catch_stop_signals()
    values = play_arguments(_user_args(sys.argv[1:]))
    from skin_bag.player import Player

    _node(Player, 'player', values)


def info(argv: Sequence[str] | None = None) -> None:
    catch_stop_signals()
    parser = argparse.ArgumentParser(prog='info', description='What a rosbag2 bag holds.')
    parser.add_argument('bag', help='bag directory or .mcap/.db3 file')
    args = parser.parse_args(argv)
    from skin_bag.info import describe
    from skin_bag.reader import BagError, open_bag

    try:
        print(describe(open_bag(args.bag)))
    except BagError as error:
        _fail(str(error), EXIT_FAILED)


def recover(argv: Sequence[str] | None = None) -> None:
    catch_stop_signals()
    parser = argparse.ArgumentParser(
        prog='recover', description='Make the bag of a killed recorder readable again.')
    parser.add_argument('bag', help='bag directory (or its .mcap file)')
    args = parser.parse_args(argv)
    from skin_bag.reader import BagError
    from skin_bag.recover import recover as run_recovery

    try:
        print(run_recovery(args.bag).describe())
    except BagError as error:
        _fail(str(error), EXIT_FAILED)


def _load_session(path: str, show_progress: bool,
                  streams: Sequence[str] | None = None) -> Any:
    """Read a bag's session, with a progress bar on a terminal for bags of many messages."""
    from skin_bag.reader import open_bag
    from skin_bag.recording import Session

    bag = open_bag(path)
    if not show_progress or bag.count < PROGRESS_MIN_MESSAGES or not sys.stderr.isatty():
        return Session.from_bag(bag, streams=streams)
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task(f'reading {bag.path.name}', total=bag.count)
        session = Session.from_bag(bag, lambda index: bar.update(task, completed=index),
                                   streams=streams)
    return session


#: Bags with fewer messages are read without a progress bar (it would only flicker).
PROGRESS_MIN_MESSAGES = 20000
#: ``replay``'s exit status when the replay is outside the stated tolerances.
EXIT_DIFFERS = 3


def replay(argv: Sequence[str] | None = None) -> None:
    catch_stop_signals()
    parser = argparse.ArgumentParser(
        prog='replay', description='Run the estimator, controller and learner code over a '
        "bag's recorded streams offline and compare with what the nodes published. Exit 0 "
        f'within the stated tolerances, {EXIT_DIFFERS} outside them, {EXIT_FAILED} when the '
        'bag cannot be read.')
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--json', type=str, default=None, metavar='FILE',
                        help='also write the comparison as JSON to FILE')
    args = parser.parse_args(argv)
    import gc

    # Every object the imports, the session and the replay build lives until they are done: the
    # cyclic collector would only scan them again and again (about 30 ms of a 250 ms command).
    collecting = gc.isenabled()
    gc.disable()
    try:
        from skin_bag.reader import BagError
        from skin_bag.replay import replay as run_replay
        from skin_bag.replay import REPLAY_STREAMS

        try:
            result = run_replay(_load_session(args.bag, True, REPLAY_STREAMS))
        except BagError as error:
            _fail(str(error), EXIT_FAILED)
    finally:
        if collecting:
            gc.enable()
    print(result.describe())
    if args.json:
        import json
        from pathlib import Path

        Path(args.json).write_text(json.dumps(result.figures(), indent=2, sort_keys=True))
    if result.failures():
        raise SystemExit(EXIT_DIFFERS)


def report(argv: Sequence[str] | None = None) -> None:
    catch_stop_signals()
    parser = argparse.ArgumentParser(
        prog='report', description="A session's metrics (report.md, report.json) and one "
        '2019 Fig 5 style PNG per segment. The tracking spans are the phases of the bag '
        "directory's session.yaml when it has one, else the spans a controller published.")
    parser.add_argument('bag', help='bag directory (or .mcap file)')
    parser.add_argument('-o', '--output', default=None,
                        help='directory to write into (default: <bag>/report)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    args = parser.parse_args(argv)
    from pathlib import Path

    from skin_bag.reader import BagError
    from skin_bag.report import read_phases, write_report

    bag = Path(args.bag)
    output = Path(args.output) if args.output else (bag if bag.is_dir() else bag.parent) / \
        'report'
    try:
        session = _load_session(args.bag, True)
        phases = read_phases(bag if bag.is_dir() else bag.parent)
        result = write_report(session, output, phases, plots=not args.no_plots)
    except BagError as error:
        _fail(str(error), EXIT_FAILED)
    except OSError as error:
        _fail(f'{output}: cannot write the report ({error.strerror})', EXIT_FAILED)
    print(f'wrote {output / "report.md"}, {output / "report.json"}'
          + ''.join(f', {p}' for p in result.plots))
