"""
Reliability, soak (``make soak``, not ``make test``): a long two-segment session at 100 Hz.

The demo's stack on the simulator, every node its own process as the session command starts them,
tracks a sine on both segments with ff_fb at 100 Hz for SKIN_SOAK_MINUTES (default 30) after
learning its geometry, its control path (driver, estimators, controllers) at SCHED_FIFO priority 10
as ``session.realtime`` sets it on the robot's computer. Each node's resident memory (VmRSS in
/proc) may grow by at most 10 MB from the end of the warm-up (a third of the run, at most 5
minutes) to the end; the loop latency (a curvature sample's publication to that of the controller's
error computed from it, paired by the sample's stamp, as the bag records both) may not grow, and
its 99th percentile may not exceed the control period (10 ms); the controllers must still control
at the end; and the bag, checked by each publisher's sequence numbers, may have lost no message.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import statistics
import time

import pytest
import yaml

from skin_model import metrics
from skin_ros.arrays import nanoseconds_of
from skin_ros.names import (
    CONTROLLER_ERROR,
    CONTROLLER_FEEDBACK,
    CONTROLLER_FEEDFORWARD,
    controller_name,
    CURVATURE,
    CURVATURE_REFERENCE,
    GROUND_TRUTH_CURVATURE,
    PRESSURE_APPLIED,
    PRESSURE_COMMAND,
    PRESSURE_MEASURED,
    RobotNames,
    SENSORS_LENGTH,
    SENSORS_RAW,
    split_segment_name,
)
from skin_testing.graph import cpu_seconds
from skin_testing.workspace import REPO

MINUTES = float(os.environ.get('SKIN_SOAK_MINUTES', '30'))
RATE = 100.0  # Hz: the driver's cycle and the controllers' rate
MEMORY_GROWTH = 10.0  # MB
LATENCY_GROWTH = 2.0  # ms: median of the last tenth of the run over the first after warm-up
PERIOD = 1e3 / RATE  # ms: a command later than this after its sample is late
SEGMENTS = ('seg0', 'seg1')
#: session.realtime: the SCHED_FIFO priority of the driver, estimators and controllers.
REALTIME = 10
ROBOT = RobotNames('skin')  # the demo's robot
#: The session's controller's error: the end of the loop whose latency is measured.
ERROR = controller_name('ff_fb', CONTROLLER_ERROR)
#: Topics with one publisher each (the learners publish no command while nothing is learned).
SEQUENCED = (SENSORS_RAW, SENSORS_LENGTH, PRESSURE_MEASURED, PRESSURE_APPLIED,
             PRESSURE_COMMAND, CURVATURE, GROUND_TRUTH_CURVATURE, CURVATURE_REFERENCE,
             ERROR, controller_name('ff_fb', CONTROLLER_FEEDFORWARD),
             controller_name('ff_fb', CONTROLLER_FEEDBACK))


def experiment(tmp_path: Path) -> Path:
    data = yaml.safe_load((REPO / 'skin_bringup' / 'config' / 'demo.yaml').read_text())
    data['session'].update({
        'name': 'soak',
        'learn': {'geometry': True, 'stiffness': []},
        'driver': {'rate': RATE},
        'control': [{'name': 'ff_fb', 'mode': 'ff_fb', 'parameters': {'rate': RATE}}],
        'reference': {'profile': 'sine', 'amplitude_x': 0.75, 'amplitude_y': 0.5,
                      'period': 20.0, 'duration': MINUTES * 60.0, 'scales': [1.0]},
        'record': True,
        # As on the robot's computer: the control path ahead of the recorder and the session
        # (docs/decisions.md#real-time-control-path).
        'realtime': REALTIME,
    })
    path = tmp_path / 'soak.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def children(pid: int) -> dict[int, str]:
    """The node processes the session started: pid -> 'executable namespace'."""
    out = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            if ppid != pid:
                continue
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except (OSError, IndexError, ValueError):
            continue  # gone meanwhile
        words = [a.decode(errors='replace') for a in argv if a]
        executable = next((Path(w).name for w in words if '/lib/skin_' in w), Path(words[0]).name
                          if words else '?')
        namespace = next((w.split(':=', 1)[1] for w in words if w.startswith('__ns:=')), '')
        out[int(entry.name)] = f'{executable} {namespace}'.strip()
    return out


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def read_mcap(bag: Path, topics: list[str] | None = None):
    """(topic, sequence, publish ns, log ns, decoded message) of the recorded messages."""
    from skin_bag.reader import open_bag

    opened = open_bag(bag)
    store = opened.typestore()
    wanted = None if topics is None else [t for t in topics if t in opened.topics]
    for message in opened.messages(wanted):
        decoded = store.deserialize_cdr(message.data, opened.topics[message.topic].msgtype)
        yield message.topic, message.sequence, message.publish_time, message.log_time, decoded


def stamp_of(msg) -> int:
    return nanoseconds_of(msg.header.stamp)


def sequence_gaps(sequences: list[int]) -> int:
    """Messages missing between consecutive sequence numbers of one publisher."""
    gaps = 0
    for previous, current in zip(sequences, sequences[1:], strict=False):
        if current > previous + 1:
            gaps += current - previous - 1
    return gaps


@pytest.mark.soak
@pytest.mark.timeout(MINUTES * 60.0 + 900.0)
def test_a_long_two_segment_session_keeps_its_memory_latency_and_messages(graph, tmp_path,
                                                                         reliability):
    output = tmp_path / 'sessions'
    session = graph.start('skin_bringup', 'session', str(experiment(tmp_path)), '--output',
                          str(output), name='session')
    session.wait_for_output('tracking', timeout=180.0)
    started = time.monotonic()
    length = MINUTES * 60.0
    warm_up = min(length / 3.0, 300.0)
    nodes = children(session.pid)
    assert len(nodes) >= 7, nodes  # recorder, driver, 2 estimators, 2 learners, 2 controllers
    samples: dict[int, list[tuple[float, float]]] = {pid: [] for pid in nodes}
    cpu: dict[int, list[tuple[float, float]]] = {pid: [] for pid in nodes}
    period = min(10.0, length / 60.0)
    while session.alive():
        now = time.monotonic() - started
        for pid in nodes:
            value, seconds = rss_mb(pid), cpu_seconds(pid)
            if value is not None and seconds is not None:
                samples[pid].append((now, value))
                cpu[pid].append((now, seconds))
        graph.probe.spin_for(period)  # keeps the probe's graph alive between samples
    assert session.popen.wait(60.0) == 0, session.stderr()[-2000:]
    graph.processes.remove(session)
    print(f'soak: {MINUTES:g} min of tracking, warm-up {warm_up:.0f} s')
    missed: list[str] = []

    def row(*args, **kwargs):
        # Every figure is recorded before the test fails on the first one missed.
        try:
            reliability.row(*args, **kwargs)
        except AssertionError as error:
            missed.append(str(error))

    # --- memory --------------------------------------------------------------------------------
    for pid, name in sorted(nodes.items(), key=lambda item: item[1]):
        series = samples[pid]
        warm = [v for t, v in series if warm_up <= t <= warm_up + max(60.0, 3 * period)]
        end = [v for t, v in series if t >= length - max(60.0, 3 * period)]
        assert warm and end, (name, series[:3], series[-3:])
        growth = max(end) - max(warm)
        used = [(t, c) for t, c in cpu[pid] if t >= warm_up]
        load = (used[-1][1] - used[0][1]) / (used[-1][0] - used[0][0]) if len(used) > 1 else 0.0
        print(f'{name}: RSS {max(warm):.1f} MB after warm-up, {max(end):.1f} MB at the end; '
              f'{100 * load:.0f} % of a core')
        row('soak', f'{name}: resident memory over {MINUTES:g} min of a two-segment '
            f'session at {RATE:g} Hz', f'{max(warm):.1f} MB after {warm_up:.0f} s of '
            f'warm-up, {max(end):.1f} MB at the end ({100 * load:.0f} % of a core)',
            growth, 'MB', MEMORY_GROWTH)

    # --- the bag: lost messages and latency ------------------------------------------------------
    (folder,) = [p for p in output.iterdir() if p.is_dir()]
    by_topic: dict[str, list[int]] = {}
    latencies: dict[str, list[tuple[int, float]]] = {}
    where: list[tuple[float, str, int]] = []  # (s into the bag, topic, messages missing)
    sample_published: dict[tuple[str, int], int] = {}  # (segment, stamp ns) -> publish ns
    first_log = None
    for topic, sequence, published, logged, msg in read_mcap(folder / 'bag'):
        first_log = logged if first_log is None else first_log
        if any(topic == ROBOT.segment(s)(name) for s in SEGMENTS for name in SEQUENCED):
            known = by_topic.setdefault(topic, [])
            if known and sequence > known[-1] + 1:
                where.append(((logged - first_log) * 1e-9, topic, sequence - known[-1] - 1))
            known.append(sequence)
        # Loop latency in one clock, the publishers' (DDS source timestamps): from a curvature
        # sample's publication to that of the controller's error computed from it, which
        # carries the sample's stamp (the nodes may run on the plant's /clock).
        parts = split_segment_name(topic, (CURVATURE, ERROR))
        if parts is not None and parts[2] == CURVATURE:
            sample_published[(parts[1], stamp_of(msg))] = published
        elif parts is not None:
            sample = sample_published.get((parts[1], stamp_of(msg)))
            if sample is not None:
                latencies.setdefault(topic, []).append((published, (published - sample) * 1e-6))
    interleaved = [t for t, s in by_topic.items() if any(b < a for a, b in zip(s, s[1:],
                                                                             strict=False))]
    assert not interleaved, f'more than one publisher on {interleaved}'
    lost = {topic: sequence_gaps(s) for topic, s in by_topic.items()}
    for seconds, topic, missing in where[:20]:
        print(f'lost: {missing} on {topic} at {seconds:.1f} s into the bag')
    total = sum(len(s) for s in by_topic.values())
    assert len(by_topic) == len(SEGMENTS) * len(SEQUENCED), sorted(by_topic)
    row('soak', f'messages of {len(by_topic)} single-publisher topics in the bag of the '
        f'{MINUTES:g} min session, by sequence number',
        f'{total} messages; lost per topic: '
        f'{ {t.removeprefix(f"{ROBOT.namespace}/"): n for t, n in lost.items() if n} or "none"}',
        float(sum(lost.values())), 'messages lost', 0.0)
    assert len(latencies) == len(SEGMENTS), sorted(latencies)
    for topic, series in sorted(latencies.items()):
        series.sort()
        segment = split_segment_name(topic, (ERROR,))[1]
        begin = series[0][0]
        after = [(t, v) for t, v in series if (t - begin) * 1e-9 >= warm_up]
        # The controller still controls at the end: a lapsed claim (its process starved past
        # command_timeout) disables it for good, and the session does not enable it again.
        last_tenth = [t for t, _ in series if (t - begin) * 1e-9 >= 0.9 * length]
        span = (series[-1][0] - begin) * 1e-9
        row('soak', f'{segment}: the controller controlling to the end of the {MINUTES:g} min '
            'session', f'{len(series)} periods over {span:.0f} s of {length:.0f} s; '
            f'{len(last_tenth)} in the last tenth', float(len(last_tenth)), 'periods',
            math.nan, ok=len(last_tenth) >= 0.25 * RATE * 0.1 * length)
        if not after:
            row('soak', f'{segment}: loop latency over {MINUTES:g} min at {RATE:g} Hz',
                'no control period after the warm-up to measure', math.nan, 'ms',
                LATENCY_GROWTH, ok=False)
            continue
        tenth = max(1, len(after) // 10)
        first = statistics.median(v for _, v in after[:tenth])
        last = statistics.median(v for _, v in after[-tenth:])
        p99 = metrics.percentile([v for _, v in after], 0.99)
        worst = max(v for _, v in after)
        late = sum(1 for _, v in after if v > PERIOD)
        print(f'{segment}: loop latency median {first:.2f} ms after warm-up, {last:.2f} ms at '
              f'the end, p99 {p99:.2f} ms, max {worst:.2f} ms over {len(after)} periods')
        row('soak', f'{segment}: loop latency (curvature sample to the controller '
            f'output, as recorded) over {MINUTES:g} min at {RATE:g} Hz',
            f'median {first:.2f} ms after warm-up, {last:.2f} ms in the last tenth, '
            f'p99 {p99:.2f} ms', last - first, 'ms', LATENCY_GROWTH)
        # A command later than the control period is a fault you can see (issue 27).
        row('soak', f'{segment}: p99 loop latency after the warm-up, bound the control period '
            f'({PERIOD:g} ms; control path at SCHED_FIFO {REALTIME})',
            f'p99 {p99:.2f} ms, max {worst:.2f} ms; {late} of {len(after)} '
            'periods later than the period', p99, 'ms', PERIOD)
    assert not missed, missed
