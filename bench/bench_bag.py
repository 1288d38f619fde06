"""
skin_bag costs (issue 11, Performance): replay speed, recorder throughput, play timing, record CPU.

1. ``replay`` speed as a multiple of real time on bags/dragon (a 100 Hz one-segment session:
   learning, then ff_fb tracking): the seconds of session sampled (its first raw sample to its
   last, not the bag's duration, which counts a recorder started early) per second of this
   process's CPU, best of 10 runs; target >= 1000x. Reading the bag (Session.load) is reported
   apart. Then the ``replay bags/dragon`` command end to end (process start to exit, wall time),
   interleaved with a Python process that only iterates the same file with ``mcap``'s reader
   (issue 26): the median of 15 runs of each, their ratio (target <= 2x) and the command's speed
   (target >= 100x real time).
2. Recorder throughput: ``record`` as a process takes small messages (Float64MultiArray of 4
   values, 52 bytes of CDR) from a reliable publisher in this process; a run counts only with
   zero drops (every message sent is in the bag, no sequence gap, none lost). Target >= 5,000/s
   sustained. Beside it, the raw write speed of the ``mcap`` library's Writer (zstd chunks) on
   the same messages, in this process, in the same run, and the ratio. Paced at 5,000, 10,000
   and 20,000/s for 4 s each (this process's publisher tops out near 20,000/s on this machine).
3. ``play`` timing error: p50/p99/max of actual minus scheduled publish time over bags/dragon
   played at rate 1 (15.8 k messages on 15 topics, 34.5 s), as the player logs it.
4. The recorder's CPU while that playback goes on (the stack's normal load: every stream of one
   segment, ~460 messages/s), against an idle rclpy node in the same run, and against a bare
   rclpy node that subscribes to the same topics raw and does nothing (rclpy's own share).
"""

from __future__ import annotations

import math
from pathlib import Path
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from figures import exit_status, report

from skin_testing.graph import bench_graph, cpu_seconds

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

BAG = REPO / 'bags' / 'dragon'
REPLAY_TARGET = 1000.0
THROUGHPUT_TARGET = 5000.0
#: A bare rclpy node taking the same topics raw and doing nothing with them: what rclpy's executor
#: costs for the traffic alone, whatever a recorder does on top.
SUBSCRIBER_NODE = (
    'import sys\nimport rclpy\nfrom rclpy.qos import QoSProfile, ReliabilityPolicy\n'
    'from skin_ros.definitions import message_class\n'
    'from skin_bag.reader import open_bag\n'
    'rclpy.init()\nnode = rclpy.create_node("subscriber_baseline")\n'
    'qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)\n'
    'subs = [node.create_subscription(message_class(t.msgtype), t.name, lambda m: None, qos,\n'
    '                                 raw=True) for t in open_bag(sys.argv[1]).topics.values()]\n'
    'try:\n    rclpy.spin(node)\nexcept BaseException:\n    pass\n')
IDLE_NODE = ('import rclpy\nrclpy.init()\nnode = rclpy.create_node("idle_baseline")\n'
             'try:\n    rclpy.spin(node)\nexcept BaseException:\n    pass\n')


def bench_replay() -> None:
    from skin_bag.recording import Session
    from skin_bag.replay import replay

    started = time.process_time()
    session = Session.load(BAG)
    load = time.process_time() - started
    results = [replay(session) for _ in range(10)]
    best = min(results, key=lambda r: r.elapsed)
    duration = best.duration
    report('bag.replay.speed', best.speed, 'x real time', REPLAY_TARGET, 'higher',
           detail=f'{duration:.1f} s of samples in {best.elapsed * 1e3:.1f} ms CPU, best of 10')
    report('bag.replay.with_reading', duration / (best.elapsed + load), 'x real time',
           detail=f'reading the bag: {load * 1e3:.0f} ms CPU')
    failures = best.failures()
    report('bag.replay.outside_tolerances', len(failures), 'comparisons', 0,
           detail='; '.join(failures) or 'every replayed stream within its tolerances')


#: The baseline of the replay command: a Python process that iterates every message of the file
#: with mcap's reader (decompressed, not decoded) and does nothing with them.
MCAP_ITERATION = ('import sys\nfrom mcap.reader import make_reader\n'
                  'with open(sys.argv[1], "rb") as stream:\n'
                  '    count = sum(1 for _ in make_reader(stream).iter_messages())\n')
PROCESS_RUNS = 15


def bench_replay_process() -> None:
    from ament_index_python.packages import get_package_prefix

    from skin_bag.recording import Session
    from skin_bag.replay import replay

    command = [str(Path(get_package_prefix('skin_bag')) / 'lib' / 'skin_bag' / 'replay'),
               str(BAG)]
    baseline = [sys.executable, '-c', MCAP_ITERATION, str(next(BAG.glob('*.mcap')))]
    times: dict[str, list[float]] = {'replay': [], 'mcap': []}
    for _ in range(PROCESS_RUNS):  # interleaved: both meet the same machine
        for name, argv in (('replay', command), ('mcap', baseline)):
            started = time.perf_counter()
            done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  check=False)
            times[name].append(time.perf_counter() - started)
            if done.returncode != 0:
                raise RuntimeError(f'{argv[0]} exited {done.returncode}: {done.stderr[-500:]!r}')
    replayed, iterated = statistics.median(times['replay']), statistics.median(times['mcap'])
    duration = replay(Session.load(BAG)).duration
    report('bag.replay.process', replayed * 1e3, 'ms',
           detail=f'`replay bags/dragon` start to exit, median of {PROCESS_RUNS} '
                  f'(min {min(times["replay"]) * 1e3:.0f} ms)')
    report('bag.replay.process_vs_mcap_iteration', replayed / iterated, 'x', 2.0, 'lower',
           detail=f'a process iterating the file with mcap: {iterated * 1e3:.0f} ms median '
                  f'(min {min(times["mcap"]) * 1e3:.0f} ms), same run, interleaved')
    report('bag.replay.process_speed', duration / replayed, 'x real time', 100.0, 'higher',
           detail=f'{duration:.1f} s of samples')


def _small_message() -> tuple[object, bytes]:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    msg = Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0])
    return msg, serialize_message(msg)


def raw_write_speed(count: int = 100_000) -> float:
    """Messages/s the mcap Writer takes into a zstd-chunked file, in this process."""
    from mcap.writer import CompressionType, Writer

    _, data = _small_message()
    with tempfile.TemporaryDirectory() as tmp, open(Path(tmp) / 'raw.mcap', 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='bench')
        schema = writer.register_schema('std_msgs/msg/Float64MultiArray', 'ros2msg', b'')
        channel = writer.register_channel('/bench/data', 'cdr', schema)
        started = time.perf_counter()
        for i in range(count):
            writer.add_message(channel, i, data, i, i)
        writer.finish()
        return count / (time.perf_counter() - started)


def recorder_run(rate: float | None, count: int) -> dict[str, float]:
    """Record ``count`` small messages published at ``rate``/s (None: flat out)."""
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from skin_bag.reader import open_bag

    with bench_graph() as graph:
        bag = graph.directory / 'bench'
        recorder = graph.start('skin_bag', 'record', '/bench/data', '-o', str(bag),
                               name='record')
        publisher = graph.probe.node.create_publisher(
            Float64MultiArray, '/bench/data',
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        if not graph.probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0):
            raise RuntimeError('the recorder never subscribed')
        graph.probe.spin_for(0.5)
        msg = Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0])
        started = time.perf_counter()
        for i in range(count):
            if rate is not None:
                due = started + i / rate
                while time.perf_counter() < due:
                    pass  # pacing by the clock: a sleep is far coarser than 200 us
            publisher.publish(msg)
        sent_in = time.perf_counter() - started
        publisher.wait_for_all_acked(Duration(seconds=30.0))
        if recorder.stop(signal.SIGINT) != 0:
            raise RuntimeError(recorder.stderr())
        opened = open_bag(bag)
        times = [m.log_time for m in opened.messages(['/bench/data'])]
        recorded = len(times)
        span = (times[-1] - times[0]) / 1e9 if recorded > 1 else float('nan')
        drops = int(opened.custom_data.get('skin_bag.drops', '0')) + (count - recorded)
        return {'sent_rate': count / sent_in, 'recorded': recorded,
                'rate': (recorded - 1) / span if recorded > 1 else 0.0, 'drops': drops}


def bench_recorder() -> None:
    raw = raw_write_speed()
    report('bag.mcap_raw_write', raw, 'msg/s', detail="the mcap library's Writer, zstd chunks, "
           'in this process: the baseline')
    # Sustained: every message of each run paced up to that rate is in the bag.
    sustained, dropped = 0.0, False
    for rate in (5000.0, 10000.0, 20000.0):
        count = int(4 * rate)
        run = recorder_run(rate, count)
        report(f'bag.record.drops[paced {rate:.0f}/s for 4 s]', run['drops'],
               f'of {count} messages',
               detail=f'recorded at {run["rate"]:.0f} msg/s, published at '
                      f'{run["sent_rate"]:.0f}/s; recorder/raw write '
                      f'{run["rate"] / raw:.3f}')
        dropped = dropped or run['drops'] > 0
        if not dropped:
            sustained = rate
    report('bag.record.sustained', sustained, 'msg/s', THROUGHPUT_TARGET, 'higher',
           detail='the highest paced rate with zero drops in its run and every slower one')


def bench_play_and_recorder_cpu() -> None:
    with bench_graph() as graph:
        idle = graph.start_python('idle', '-c', IDLE_NODE)
        bare = graph.start_python('bare', '-c', SUBSCRIBER_NODE, str(BAG))
        recorder = graph.start('skin_bag', 'record', '-o', str(graph.directory / 'copy'),
                               name='record', params={'robot': 'dragon'})
        deadline = time.monotonic() + 20.0
        while 'recording' not in recorder.stderr() and time.monotonic() < deadline:
            time.sleep(0.05)  # polling a log file: there is no event to wait on
        # Both processes past their start-up work (imports, discovery) when the window opens.
        time.sleep(2.0)
        idle0, rec0, t0 = cpu_seconds(idle.pid), cpu_seconds(recorder.pid), time.monotonic()
        bare0 = cpu_seconds(bare.pid)
        player = graph.start('skin_bag', 'play', str(BAG), name='play')
        code = player.popen.wait(120.0)
        idle1, rec1, t1 = cpu_seconds(idle.pid), cpu_seconds(recorder.pid), time.monotonic()
        bare1 = cpu_seconds(bare.pid)
        if code != 0:
            raise RuntimeError(player.stderr())
        recorder.stop(signal.SIGINT)
        log = player.stderr()
    match = re.search(r'played (\d+) messages: .*p50 (\d+) us, p99 (\d+) us, max (\d+) us', log)
    if match is None:
        raise RuntimeError(f'no timing summary in the player log:\n{log}')
    count, p50, p99, worst = (int(g) for g in match.groups())
    played = (f'actual minus scheduled publish time over {count} messages of bags/dragon played '
              'at rate 1')
    report('bag.play.timing_error.p50', p50, 'us', detail=played)
    report('bag.play.timing_error.p99', p99, 'us')
    report('bag.play.timing_error.max', worst, 'us')
    window = t1 - t0
    recorder_cpu = 100.0 * (rec1 - rec0) / window
    idle_cpu = 100.0 * (idle1 - idle0) / window
    bare_cpu = 100.0 * (bare1 - bare0) / window
    report('bag.record.cpu', recorder_cpu, '% of a core',
           detail=f'at {count / window:.0f} msg/s, the dragon session played at rate 1')
    report('bag.record.cpu_vs_idle_node', recorder_cpu / idle_cpu if idle_cpu > 0 else math.inf,
           'x', detail=f'an idle rclpy node: {idle_cpu:.1f} % of a core')
    report('bag.record.cpu_vs_bare_subscriber',
           recorder_cpu / bare_cpu if bare_cpu > 0 else math.inf, 'x',
           detail=f'a bare rclpy node subscribed to the same topics: {bare_cpu:.1f} % of a core')


def main() -> int:
    bench_replay()
    bench_replay_process()
    bench_recorder()
    bench_play_and_recorder_cpu()
    return exit_status()


if __name__ == '__main__':
    sys.exit(main())
