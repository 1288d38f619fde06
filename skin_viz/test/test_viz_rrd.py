from pathlib import Path
import subprocess

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from skin_model.kinematics import stack_transforms
from skin_testing.session_bag import bend, DURATION, LENGTH, SEGMENTS, START_NS, write_bag
from skin_viz.rrd import BagError, convert

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'session'
    counts = write_bag(path)
    return path, counts


def read_rrd(path: Path):
    """Entities, the 'time' range (s) and the last line strips per entity, by Rerun's reader."""
    from rerun.chunk import RrdReader

    entities: set[str] = set()
    times: list[float] = []
    strips: dict[str, tuple[float, np.ndarray]] = {}
    for chunk in RrdReader(path).stream():
        entities.add(chunk.entity_path)
        if chunk.is_static or 'time' not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        column = batch.column('time').to_numpy().astype('datetime64[ns]').astype(np.int64)
        times.extend(column * 1e-9)
        names = [n for n in batch.schema.names if n.endswith('LineStrips3D:strips')]
        if names:
            values = batch.column(names[0]).to_pylist()
            last = int(np.argmax(column))
            if values[last]:
                strips[chunk.entity_path] = (column[last] * 1e-9, np.array(values[last][0]))
    return entities, (min(times), max(times)), strips


def test_a_bag_converts_to_an_rrd_with_the_stack_series_and_time_range(bag, tmp_path):
    path, counts = bag
    output = tmp_path / 'session.rrd'
    result = convert(path, output)
    assert result.robot == 'skin' and result.segments == SEGMENTS
    assert result.messages == sum(counts.values())
    entities, (first, last), strips = read_rrd(output)
    expected = {f'/skin/stack/{kind}/{s}' for kind in ('estimated', 'true') for s in SEGMENTS}
    expected |= {'/skin/stack/tips/estimated', '/skin/stack/tips/true'}
    expected |= {f'/skin/curvature/{s}/{axis}/{series}' for s in SEGMENTS for axis in 'xy'
                 for series in ('estimated', 'reference', 'true')}
    expected |= {f'/skin/pressure/{s}/p{k}' for s in SEGMENTS for k in range(1, 5)}
    assert expected <= entities, sorted(expected - entities)
    # The recording spans the bag: its first message (the geometry) to its last.
    assert first == pytest.approx(START_NS * 1e-9, abs=1e-6)
    assert last == pytest.approx(START_NS * 1e-9 + 0.005 + DURATION + 3e-6, abs=1e-5)
    # The last 3D frame is the forward kinematics of the last curvatures on the bag's geometry.
    t = DURATION + 0.005
    tips = stack_transforms([bend(s, t) for s in SEGMENTS], [LENGTH, LENGTH])
    for index, s in enumerate(SEGMENTS):
        _, points = strips[f'/skin/stack/estimated/{s}']
        np.testing.assert_allclose(points[-1], tips[index][:3, 3], atol=1e-6)
    # How fast it converts is bench_viz's figure (make bench), not a timed assertion here.


def test_the_installed_rrd_executable_converts_and_refuses_a_non_bag(bag, tmp_path):
    from skin_testing.graph import executable_path

    path, _ = bag
    rrd = executable_path('skin_viz', 'rrd')
    output = tmp_path / 'out.rrd'
    done = subprocess.run([str(rrd), str(path), '-o', str(output)], capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert 'skin seg0, seg1' in done.stdout and 'x real time' in done.stdout
    assert output.stat().st_size > 0
    missing = subprocess.run([str(rrd), str(tmp_path / 'nothing')], capture_output=True,
                             text=True, timeout=60, check=False)
    assert missing.returncode == 2
    assert 'no such bag' in missing.stderr
    assert 'Traceback' not in missing.stderr


def test_a_bag_without_stack_topics_is_refused(tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    path = tmp_path / 'other'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=typestore)
        msg = typestore.types['std_msgs/msg/String'](data='hello')
        writer.write(conn, 1, typestore.serialize_cdr(msg, conn.msgtype))
    with pytest.raises(BagError, match='no stack topics'):
        convert(path, tmp_path / 'other.rrd')


def test_the_reference_stack_bag_converts_with_its_entities_and_time_range(tmp_path):
    """bags/stack, recorded by skin_bag from the simulator, read back with Rerun's reader."""
    import yaml

    path = REPO / 'bags' / 'stack'
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    start = metadata['starting_time']['nanoseconds_since_epoch'] * 1e-9
    duration = metadata['duration']['nanoseconds'] * 1e-9
    output = tmp_path / 'stack.rrd'
    result = convert(path, output)
    assert result.robot == 'stack' and result.segments == SEGMENTS
    entities, (first, last), _ = read_rrd(output)
    expected = {f'/stack/stack/{kind}/{s}' for kind in ('estimated', 'true') for s in SEGMENTS}
    expected |= {f'/stack/curvature/{s}/{axis}/{series}' for s in SEGMENTS for axis in 'xy'
                 for series in ('estimated', 'reference', 'true')}
    assert expected <= entities, sorted(expected - entities)
    # Within the bag's span (what the view times by: the samples' stamps, on the sim's clock,
    # or receipt), and covering most of it.
    assert start - 1.0 <= first and last <= start + duration + 1.0
    assert last - first > 0.8 * duration
